// Readers and decoders bounded by ReadLimits: inputs of a few bytes that
// declare billions of elements are refused (RESOURCE_EXHAUSTED, naming the
// count) before anything is allocated for them, and inputs at a limit pass.
#include "core/io/read_limits.h"

#include <sys/stat.h>

#include <cstring>
#include <fstream>
#include <limits>

#include "absl/strings/str_cat.h"
#include "core/base/files.h"
#include "core/io/draco_codec.h"
#include "core/io/mesh_io.h"
#include "core/io/obj_format.h"
#include "tests/io/test_meshes.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::nfdt::testing::QuadTestMesh;
using ::nfdt::testing::StatusIs;
using ::nfdt::testing::TempDir;
using ::testing::HasSubstr;

constexpr auto kExhausted = absl::StatusCode::kResourceExhausted;

// A Draco header: "DRACO", version, geometry type, method, no flags.
std::string DracoHeader(int major, int minor, int type, int method) {
  std::string h = "DRACO";
  for (int b : {major, minor, type, method, 0, 0}) h.push_back(char(b));
  return h;
}

std::string Varint(uint32_t v) {
  std::string out;
  do {
    uint8_t b = v & 0x7f;
    v >>= 7;
    if (v) b |= 0x80;
    out.push_back(char(b));
  } while (v);
  return out;
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

TEST(ReadLimitsTest, ValidateNamesTheLimit) {
  ReadLimits limits;
  EXPECT_OK(limits.Validate());
  limits.max_faces = 0;
  EXPECT_THAT(limits.Validate(), StatusIs(absl::StatusCode::kInvalidArgument,
                                          HasSubstr("max_faces")));
  EXPECT_THAT(ReadMesh("any.obj", limits),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

TEST(ReadLimitsTest, DracoCountsAreCheckedBeforeDecoding) {
  // A point cloud of 2^31 - 1 float32 x 3 positions in 22 bytes.
  std::string cloud = DracoHeader(2, 3, /*POINT_CLOUD*/ 0, 0);
  const int32_t points = 0x7fffffff;
  cloud.append(reinterpret_cast<const char*>(&points), 4);
  // One attribute decoder of one attribute: POSITION, DT_FLOAT32, 3, not
  // normalised, id 0.
  const std::string positions("\x01\x01\x00\x09\x03\x00\x00", 7);
  EXPECT_THAT(DecodePositionsDraco(cloud + positions),
              StatusIs(kExhausted, HasSubstr("2147483647 points")));
  // Points of 255 float64 components (2 KB each) are not frames.
  std::string wide = DracoHeader(2, 3, 0, 0);
  const int32_t few = 1000;
  wide.append(reinterpret_cast<const char*>(&few), 4);
  wide += std::string("\x01\x01\x00\x0a\xff\x00\x00", 7);
  EXPECT_THAT(DecodePositionsDraco(wide),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("255 components")));
  // A kd-tree cloud of bitstream 2.2 whose data declares 2^31 points after a
  // header of 3 (the old kd-tree decoder sized its attribute by the second:
  // 25 GB; found by fuzzing). Then: method, compression level, the count.
  std::string kd_tree = DracoHeader(2, 2, 0, /*KD_TREE*/ 1);
  const int32_t three = 3;
  const uint32_t data_points = 0x80000000u;
  kd_tree.append(reinterpret_cast<const char*>(&three), 4);
  kd_tree += positions + std::string("", 2);
  kd_tree.append(reinterpret_cast<const char*>(&data_points), 4);
  EXPECT_THAT(DecodePositionsDraco(kd_tree),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("3 points in its header and 2147483648")));
  // A sequential mesh of one face and 2^32 - 1 points.
  const std::string sequential = DracoHeader(2, 2, /*TRIANGULAR_MESH*/ 1, 0) +
                                 Varint(1) + Varint(0xffffffffu) + '\1';
  EXPECT_THAT(DecodeMeshDraco(sequential),
              StatusIs(kExhausted, HasSubstr("4294967295 points")));
  // An edgebreaker mesh of 3 vertices and 10^9 faces.
  const std::string edgebreaker = DracoHeader(2, 2, 1, /*EDGEBREAKER*/ 1) +
                                  '\0' + Varint(3) + Varint(1'000'000'000);
  EXPECT_THAT(DecodeMeshDraco(edgebreaker),
              StatusIs(kExhausted, HasSubstr("1000000000 faces")));
  // Cut inside the counts: a clear error, not a limit.
  EXPECT_THAT(DecodeMeshDraco(sequential.substr(0, 12)),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

TEST(ReadLimitsTest, DracoAtTheLimitDecodesAndOneOverIsRefused) {
  const Mesh mesh = QuadTestMesh();
  absl::StatusOr<std::string> bytes = EncodeMeshDraco(mesh, {0, 5});
  ASSERT_OK(bytes.status());
  ReadLimits limits;
  limits.max_vertices = mesh.num_vertices();
  absl::StatusOr<Mesh> back = DecodeMeshDraco(*bytes, limits);
  ASSERT_OK(back.status());
  EXPECT_EQ(back->num_vertices(), mesh.num_vertices());
  limits.max_vertices = mesh.num_vertices() - 1;
  EXPECT_THAT(DecodeMeshDraco(*bytes, limits), StatusIs(kExhausted));

  absl::StatusOr<std::string> frame = EncodePositionsDraco(mesh.positions);
  ASSERT_OK(frame.status());
  EXPECT_OK(DecodePositionsDraco(*frame, mesh.num_vertices()).status());
  // A wrong count stays a wrong count, whatever the limits.
  EXPECT_THAT(
      DecodePositionsDraco(*frame, 3, limits),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("expected 3")));
  EXPECT_THAT(DecodePositionsDraco(*frame, -1, limits), StatusIs(kExhausted));
}

TEST(ReadLimitsTest, PlyAndOffHeadersAreCheckedBeforeOpenMeshReads) {
  const std::string dir = TempDir("headers");
  const std::string ply = dir + "/bomb.ply";
  WriteBytes(ply,
             "ply\nformat binary_little_endian 1.0\n"
             "comment element vertex 3 (a comment is not an element)\n"
             "element vertex 2000000000\nproperty float x\nproperty float y\n"
             "property float z\nelement face 0\n"
             "property list uchar int vertex_indices\nend_header\n");
  EXPECT_THAT(ReadMesh(ply), StatusIs(kExhausted, HasSubstr(ply)));
  EXPECT_THAT(ReadMesh(ply),
              StatusIs(kExhausted, HasSubstr("2000000000 vertices")));
  const std::string off = dir + "/bomb.off";
  WriteBytes(off, "OFF\n3 2000000000 0\n0 0 0\n1 0 0\n0 1 0\n");
  EXPECT_THAT(ReadMesh(off),
              StatusIs(kExhausted, HasSubstr("2000000000 faces")));
  // OpenMesh reads no counts past a comment (nor a PLY count from the next
  // line): such headers are refused rather than guessed at.
  WriteBytes(off,
             "OFF\n# counts follow\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_THAT(ReadMesh(off), StatusIs(absl::StatusCode::kInvalidArgument,
                                      HasSubstr("OFF counts")));
  WriteBytes(ply, "ply\nformat ascii 1.0\nelement vertex\n3\nend_header\n");
  EXPECT_THAT(ReadMesh(ply), StatusIs(absl::StatusCode::kInvalidArgument,
                                      HasSubstr("line 3")));
  // The same files with honest counts read.
  const std::string good = dir + "/good.off";
  WriteBytes(good, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_OK(ReadMesh(good).status());
}

// OpenMesh reads an OFF body word by word into unsigned ints and goes on
// after a failed read: a negative face size ("-11") or a face short of its
// indices made it push corners until memory ran out (the fuzzer's
// off_face_section_* inputs). The body is walked its way first.
TEST(ReadLimitsTest, OffBodiesAreWalkedAsOpenMeshReadsThem) {
  const std::string dir = TempDir("off_body");
  const std::string off = dir + "/body.off";
  const std::string vertices = "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n";
  const auto invalid = [&](const std::string& text) {
    WriteBytes(off, text);
    return ReadMesh(off);
  };
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  EXPECT_THAT(invalid(vertices + "3 0 1 2\n-11 1 3 2\n"),
              StatusIs(kInvalid, HasSubstr(off + ":8: face 1: size '-11'")));
  EXPECT_THAT(invalid(vertices + "3 0 1 2\n3 1 -1 2\n"),
              StatusIs(kInvalid, HasSubstr("face 1: index '-1'")));
  EXPECT_THAT(invalid(vertices + "3 0 1 2\n3 1 4 2\n"),
              StatusIs(kInvalid, HasSubstr("below 4")));
  EXPECT_THAT(invalid(vertices + "3 0 1 2\n4 1 3\n"),
              StatusIs(kInvalid, HasSubstr("ends inside face 1 of the 2")));
  EXPECT_THAT(invalid("OFF\n4 1 0\n0.00 0 0\n1.00 0 0\n0.00 1 0\n"),
              StatusIs(kInvalid, HasSubstr("ends inside vertex 3")));
  // Words a stream cannot read as a float stop OpenMesh mid-body.
  for (const std::string word : {"nan", "inf", "0x1p3", "1e", "1e39", "--1"}) {
    EXPECT_THAT(invalid("OFF\n4 2 0\n0 0 0\n1 0 " + word +
                        "\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n"),
                StatusIs(kInvalid, HasSubstr(":4: vertex 1: '" + word)))
        << word;
  }
  // The words may run over lines as OpenMesh reads them; the rest of a
  // vertex's line (a colour) is skipped, and nothing after the last face is
  // read.
  WriteBytes(off,
             "COFF\n4 2 0\n0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0 0 0 255\n"
             "1 1 0 9 9 9\n3 0 1 2 1 2 3\n3\n1 3 2\n# end\n");
  absl::StatusOr<Mesh> mesh = ReadMesh(off);
  ASSERT_OK(mesh.status());
  EXPECT_EQ(mesh->num_faces(), 2);
  EXPECT_EQ(mesh->faces.corners, (std::vector<int32_t>{0, 1, 2, 1, 3, 2}));
}

// The same walk for PLY bodies, text and binary: a list count OpenMesh
// would read as 2^32 - 1 or 2^31 (pushing corners until memory ran out, the
// fuzzer's ply_face_list_unreadable_oom input), values it cannot read, and
// layouts it misreads are refused naming the element and where.
TEST(ReadLimitsTest, PlyBodiesAreWalkedAsOpenMeshReadsThem) {
  const std::string dir = TempDir("ply_body");
  const std::string ply = dir + "/body.ply";
  const auto read = [&](const std::string& text) {
    WriteBytes(ply, text);
    return ReadMesh(ply);
  };
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  const std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n"
      "property float y\nproperty float z\nelement face 2\n"
      "property list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n1 1 0\n";
  ASSERT_OK(read(ascii + "3 0 1 2\n3 1 3 2\n").status());
  EXPECT_THAT(read(ascii + "3 0 1 2\n-1 1 3 2\n"),
              StatusIs(kInvalid, HasSubstr("PLY face 1 (line 15): corner "
                                           "count -1 is not from 3")));
  EXPECT_THAT(read(ascii + "3 0 1 2\n3 1 4 2\n"),
              StatusIs(kInvalid, HasSubstr("index 4 is not a vertex number "
                                           "below 4")));
  EXPECT_THAT(read(ascii + "3 0 1 2\n3 1 3\n"),
              StatusIs(kInvalid, HasSubstr("ends inside its vertex_indices")));
  EXPECT_THAT(read(ascii + "3 0 1 2\n3 1 \xdf 2\n"),
              StatusIs(kInvalid, HasSubstr("is not a int OpenMesh reads")));
  // Binary: little-endian floats, an int count of 2^31 - 1.
  std::string vertices =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
      "property float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list int int vertex_indices\nend_header\n";
  vertices.append(36, '\0');
  const auto with_face = [&](std::initializer_list<int32_t> ints) {
    std::string bytes = vertices;
    for (int32_t v : ints) bytes.append(reinterpret_cast<const char*>(&v), 4);
    return bytes;
  };
  const std::string good = with_face({3, 0, 1, 2});
  EXPECT_OK(read(good).status());
  EXPECT_THAT(read(with_face({std::numeric_limits<int32_t>::max(), 0, 1, 2})),
              StatusIs(kInvalid, HasSubstr("corner count 2147483647")));
  // A comment right before end_header moves OpenMesh's binary body by a
  // byte; integer coordinates are read as no bytes; lists elsewhere as one
  // value.
  std::string shifted = good;
  shifted.replace(shifted.find("end_header"), 0, "comment shifted\n");
  EXPECT_THAT(read(shifted), StatusIs(kInvalid, HasSubstr("end_header")));
  std::string int_x = good;
  int_x.replace(int_x.find("float x"), 7, "int x");
  EXPECT_THAT(read(int_x),
              StatusIs(kInvalid, HasSubstr("x: must be float or double")));
  std::string vertex_list = ascii;
  vertex_list.replace(vertex_list.find("property float z\n") + 17, 0,
                      "property list uchar float weights\n");
  EXPECT_THAT(read(vertex_list + "3 0 1 2\n3 1 3 2\n"),
              StatusIs(kInvalid, HasSubstr("weights: list properties")));
  // obj_info words are keywords to OpenMesh.
  std::string info = ascii;
  info.replace(info.find("element vertex"), 0,
               "obj_info element face 999999999\n");
  EXPECT_THAT(read(info + "3 0 1 2\n3 1 3 2\n"),
              StatusIs(kInvalid, HasSubstr("obj_info line holding a PLY")));
}

TEST(ReadLimitsTest, ObjCountsStopTheParse) {
  const std::string text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\n";
  ReadLimits limits;
  limits.max_vertices = 3;
  EXPECT_THAT(ParseObj(text, "x.obj", limits),
              StatusIs(kExhausted, HasSubstr("x.obj:4: more than 3 vertices")));
  limits.max_vertices = 4;
  EXPECT_OK(ParseObj(text, "x.obj", limits).status());
  limits.max_face_corners = 2;
  EXPECT_THAT(ParseObj(text, "x.obj", limits),
              StatusIs(kExhausted, HasSubstr("x.obj:5: face 0")));
}

// A .gltf whose one accessor (3 zero vertices, no buffer view) is the neutral
// and every one of `targets` morph targets; `count` overrides its count.
std::string SharedAccessorGltf(int targets, const std::string& count) {
  std::string list;
  for (int t = 0; t < targets; ++t) {
    absl::StrAppend(&list, t ? "," : "", R"({"POSITION": 0})");
  }
  return absl::StrCat(
      R"({"asset": {"version": "2.0"},
 "accessors": [{"componentType": 5126, "count": )",
      count, R"(, "type": "VEC3"}],
 "meshes": [{"primitives": [{"attributes": {"POSITION": 0},
                             "targets": [)",
      list, R"(]}]}]})");
}

TEST(ReadLimitsTest, GltfAccessorCountsAndSharedTargetsAreBounded) {
  const std::string dir = TempDir("gltf");
  // An accessor without a buffer view is zeros of any declared count.
  const std::string bomb = dir + "/bomb.gltf";
  WriteBytes(bomb, SharedAccessorGltf(0, "1099511627776"));
  EXPECT_THAT(ReadMesh(bomb),
              StatusIs(kExhausted, HasSubstr("1099511627776 elements")));
  // 1000 targets sharing one accessor of 3 vertices: 3003 vertices in all.
  const std::string shared = dir + "/shared.gltf";
  WriteBytes(shared, SharedAccessorGltf(1000, "3"));
  ReadLimits limits;
  limits.max_total_vertices = 3003;
  absl::StatusOr<Rig> rig = ReadRig(shared, limits);
  ASSERT_OK(rig.status());
  EXPECT_EQ(rig->num_shapes(), 1000);
  limits.max_total_vertices = 3002;
  EXPECT_THAT(ReadRig(shared, limits),
              StatusIs(kExhausted, HasSubstr("3003 vertices")));
  limits.max_shapes = 999;
  EXPECT_THAT(ReadRig(shared, limits),
              StatusIs(kExhausted, HasSubstr("1000 morph targets")));
}

// A .gltf of one triangle whose positions (36 bytes) are in `bin`, named by
// `buffers` buffers (each a copy of the first's reference).
std::string ExternalBufferGltf(const std::string& bin, int buffers) {
  std::string list;
  for (int b = 0; b < buffers; ++b) {
    absl::StrAppend(&list, b ? "," : "", R"({"uri": ")", bin,
                    R"(", "byteLength": 36})");
  }
  return absl::StrCat(R"({"asset": {"version": "2.0"}, "buffers": [)", list,
                      R"(],
 "bufferViews": [{"buffer": 0, "byteLength": 36}],
 "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3,
                "type": "VEC3"}],
 "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}]})");
}

TEST(ReadLimitsTest, GltfExternalBuffersCountTowardsTheFileLimit) {
  const std::string dir = TempDir("gltf_external");
  const float triangle[9] = {0, 0, 0, 10, 0, 0, 0, 10, 0};
  WriteBytes(dir + "/tri.bin",
             std::string(reinterpret_cast<const char*>(triangle), 36));
  const std::string one = ExternalBufferGltf("tri.bin", 1);
  WriteBytes(dir + "/one.gltf", one);
  ASSERT_OK_AND_ASSIGN(Rig rig, ReadRig(dir + "/one.gltf"));
  EXPECT_EQ(rig.neutral.num_vertices(), 3);
  // The glTF and its buffer: one byte over.
  ReadLimits limits;
  limits.max_file_bytes = static_cast<int64_t>(one.size()) + 35;
  EXPECT_THAT(ReadRig(dir + "/one.gltf", limits),
              StatusIs(kExhausted, HasSubstr("tri.bin")));
  limits.max_file_bytes += 1;
  EXPECT_OK(ReadRig(dir + "/one.gltf", limits).status());
  // A file named by 100 buffers is read 100 times: each read counts.
  const std::string hundred = ExternalBufferGltf("tri.bin", 100);
  WriteBytes(dir + "/hundred.gltf", hundred);
  limits.max_file_bytes = static_cast<int64_t>(hundred.size()) + 36 * 99;
  EXPECT_THAT(ReadRig(dir + "/hundred.gltf", limits),
              StatusIs(kExhausted, HasSubstr("over the limit")));
  limits.max_file_bytes += 36;
  EXPECT_OK(ReadRig(dir + "/hundred.gltf", limits).status());
  // A FIFO is not read (tinygltf's own reader blocked on it for ever).
  ASSERT_EQ(mkfifo((dir + "/fifo.bin").c_str(), 0600), 0);
  WriteBytes(dir + "/fifo.gltf", ExternalBufferGltf("fifo.bin", 1));
  EXPECT_THAT(ReadRig(dir + "/fifo.gltf"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("not a regular file")));
}

TEST(ReadLimitsTest, PointCacheHeaderAndFrameSequencesAreBounded) {
  const std::string dir = TempDir("pc2");
  // A header of 4,000,001 points and no frames: 32 bytes, consistent.
  std::string header("POINTCACHE2", 12);
  for (int32_t v : {1, 4'000'001}) {
    header.append(reinterpret_cast<const char*>(&v), 4);
  }
  const float start = 0, rate = 1;
  header.append(reinterpret_cast<const char*>(&start), 4);
  header.append(reinterpret_cast<const char*>(&rate), 4);
  const int32_t frames = 0;
  header.append(reinterpret_cast<const char*>(&frames), 4);
  WriteBytes(dir + "/wide.pc2", header);
  EXPECT_THAT(ReadPointCache(dir + "/wide.pc2"),
              StatusIs(kExhausted, HasSubstr("4000001 points")));

  const Mesh mesh = QuadTestMesh();
  for (int i = 0; i < 3; ++i) {
    ASSERT_OK(WriteMesh(absl::StrCat(dir, "/seq/f", i, ".obj"), mesh));
  }
  ReadLimits limits;
  limits.max_frames = 2;
  EXPECT_THAT(ReadFrames(dir + "/seq", -1, limits),
              StatusIs(kExhausted, HasSubstr("3 frame files")));
  EXPECT_THAT(ReadFrames(dir + "/seq/f%d.obj", -1, limits),
              StatusIs(kExhausted));
  limits.max_frames = 3;
  limits.max_total_vertices = 3 * mesh.num_vertices() - 1;
  EXPECT_THAT(ReadFrames(dir + "/seq", -1, limits), StatusIs(kExhausted));
  limits.max_total_vertices = 3 * mesh.num_vertices();
  EXPECT_OK(ReadFrames(dir + "/seq/f%d.obj", -1, limits).status());
  // Widths of more than 2 digits are refused (a %999999999d would format
  // a gigabyte per frame index).
  EXPECT_THAT(ReadFrames(dir + "/seq/f%999d.obj"),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

TEST(ReadLimitsTest, FilesOverTheSizeLimitAreNotRead) {
  const std::string dir = TempDir("size");
  ASSERT_OK(WriteMesh(dir + "/m.obj", QuadTestMesh()));
  ReadLimits limits;
  limits.max_file_bytes = 16;
  EXPECT_THAT(ReadMesh(dir + "/m.obj", limits),
              StatusIs(kExhausted, HasSubstr("bytes, over the limit of 16")));
}

}  // namespace
}  // namespace nfdt
