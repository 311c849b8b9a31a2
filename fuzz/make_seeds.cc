// nfdt_fuzz_make_seeds OUT: writes the seed corpus of every fuzz target
// under OUT/<target>/ from small meshes, written by nfdt's own writers and
// Draco's encoders (sequential, edgebreaker, kd-tree, several bit counts).
// The committed fuzz/corpus was made this way.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "core/base/files.h"
#include "core/io/draco_codec.h"
#include "core/io/mesh_io.h"
#include "core/nn/model_file.h"
#include "draco/compression/encode.h"
#include "draco/core/encoder_buffer.h"
#include "draco/mesh/mesh.h"

namespace nfdt {
namespace {

namespace fs = std::filesystem;

// A unit cube in millimetres: 8 vertices, 6 quads, one UV per vertex.
Mesh Cube() {
  Mesh mesh;
  mesh.positions.resize(8, 3);
  for (int i = 0; i < 8; ++i) {
    mesh.positions.row(i) << (i & 1) * 10.0, (i & 2) * 5.0, (i & 4) * 2.5;
  }
  mesh.faces.Add({0, 2, 3, 1});
  mesh.faces.Add({4, 5, 7, 6});
  mesh.faces.Add({0, 1, 5, 4});
  mesh.faces.Add({2, 6, 7, 3});
  mesh.faces.Add({0, 4, 6, 2});
  mesh.faces.Add({1, 3, 7, 5});
  mesh.uvs = mesh.positions.leftCols(2) / 10.0;
  mesh.uv_corners = mesh.faces.corners;
  return mesh;
}

bool Check(const absl::Status& s) {
  if (!s.ok()) std::fprintf(stderr, "error: %s\n", s.ToString().c_str());
  return s.ok();
}

bool Write(const std::string& path, const std::string& bytes) {
  return Check(WriteFileAtomically(path, bytes));
}

// The file at `path` with one selector byte in front (targets that read
// several formats).
bool WithSelector(const std::string& from, char selector,
                  const std::string& to) {
  absl::StatusOr<std::string> bytes = ReadFileToString(from);
  if (!Check(bytes.status())) return false;
  return Write(to, std::string(1, selector) + *bytes);
}

// Model files of `rig` with two small weights: without and with an identity
// prior of rank 1 and a checkpoint entry. Each is written whole (selector 0)
// and as its payload alone (selector 1: the harness adds header and checksum).
bool WriteModelSeeds(const Rig& rig, const std::string& out) {
  nn::ModelFile model;
  model.template_rig = rig;
  model.template_topology =
      TopologyHash(rig.neutral.num_vertices(), rig.neutral.faces);
  model.provenance.build = "seed";
  model.provenance.epochs = 2;
  model.provenance.notes = "nfdt_fuzz_make_seeds";
  model.weights.push_back({"encoder.weight", {2, 3}, {1, 2, 3, 4, 5, 6}});
  model.weights.push_back({"encoder.bias", {2}, {0.5f, -0.5f}});
  nn::ModelFile with_prior = model;
  with_prior.config.delta_skip = true;
  with_prior.config.identity_prior = 1;
  const int v = rig.neutral.num_vertices();
  nn::IdentityPrior& prior = with_prior.prior;
  prior.mean = Eigen::VectorXf::Zero(3 * v);
  prior.directions = nn::RowMatrixF::Constant(1, 3 * v, 0.2f);
  prior.sd = Eigen::VectorXf::Ones(1);
  prior.maps = nn::RowMatrixF::Zero(v, 18);
  prior.residual_mm2 = 0.25f;
  with_prior.extra["epoch"] = "3";
  bool ok = true;
  for (const auto& [name, m] :
       {std::pair<std::string, const nn::ModelFile*>{"plain", &model},
        {"prior", &with_prior}}) {
    const std::string file = nn::SerializeModelFile(*m);
    ok &= Check(nn::ParseModelFile(file, name).status());
    // Header: magic, version, payload size (20 bytes); checksum: 8 bytes.
    const std::string payload = file.substr(20, file.size() - 28);
    ok &= Write(out + "/model/" + name + ".nfdt", std::string(1, '\0') + file);
    ok &= Write(out + "/model/" + name + "_payload.bin",
                std::string(1, '\1') + payload);
  }
  return ok;
}

// A Draco buffer of `mesh` from Draco's own encoder with `method`.
std::string DracoWith(const Mesh& mesh, int method, int bits) {
  draco::Mesh dmesh;
  const int n = mesh.num_vertices();
  dmesh.set_num_points(n);
  draco::GeometryAttribute ga;
  ga.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32,
          false, sizeof(float) * 3, 0);
  const int id = dmesh.AddAttribute(ga, true, n);
  for (int i = 0; i < n; ++i) {
    const float xyz[3] = {static_cast<float>(mesh.positions(i, 0)),
                          static_cast<float>(mesh.positions(i, 1)),
                          static_cast<float>(mesh.positions(i, 2))};
    dmesh.attribute(id)->SetAttributeValue(draco::AttributeValueIndex(i), xyz);
  }
  const Triangles tris = Triangulate(mesh.faces);
  for (Eigen::Index t = 0; t < tris.rows(); ++t) {
    dmesh.AddFace({draco::PointIndex(tris(t, 0)), draco::PointIndex(tris(t, 1)),
                   draco::PointIndex(tris(t, 2))});
  }
  draco::Encoder encoder;
  encoder.SetEncodingMethod(method);
  encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, bits);
  draco::EncoderBuffer buffer;
  if (!encoder.EncodeMeshToBuffer(dmesh, &buffer).ok()) return "";
  return std::string(buffer.data(), buffer.size());
}

int Run(const std::string& out) {
  const Mesh cube = Cube();
  for (const char* t : {"draco", "obj", "openmesh", "gltf", "pc2", "model"}) {
    fs::create_directories(fs::path(out) / t);
  }
  const std::string tmp = (fs::path(out) / "tmp").string();
  fs::create_directories(tmp);
  bool ok = true;
  // OBJ.
  ok &= Check(WriteMesh(out + "/obj/cube.obj", cube));
  ok &= Write(out + "/obj/negative_indices.obj",
              "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf -3//-1 -2//-1 -1//-1\n");
  // PLY, OFF, STL (selector 0, 1, 2).
  const char* exts[] = {"ply", "off", "stl"};
  for (int i = 0; i < 3; ++i) {
    const std::string file = tmp + "/cube." + exts[i];
    ok &= Check(WriteMesh(file, cube));
    ok &= WithSelector(file, static_cast<char>(i),
                       out + "/openmesh/cube." + exts[i]);
  }
  ok &= Write(out + "/openmesh/ascii.ply",
              std::string(1, '\0') +
                  "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                  "property float y\nproperty float z\nelement face 1\n"
                  "property list uchar int vertex_indices\nend_header\n"
                  "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  ok &=
      Write(out + "/openmesh/ascii.stl",
            std::string(1, '\2') +
                "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n"
                "vertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n");
  // GLB and glTF rigs with two shapes (selector even: glb, odd: gltf).
  Rig rig;
  rig.neutral = cube;
  rig.shapes.push_back({"up", cube.positions.array() + 1.0});
  rig.shapes.push_back({"wide", cube.positions * 1.5});
  ok &= Check(WriteRig(tmp + "/rig.glb", rig));
  ok &= WithSelector(tmp + "/rig.glb", '\0', out + "/gltf/rig.glb");
  ok &= Check(WriteRig(tmp + "/rig.gltf", rig));
  ok &= WithSelector(tmp + "/rig.gltf", '\1', out + "/gltf/rig.gltf");
  // Draco: meshes (nfdt's sequential encoder, Draco's edgebreaker) and point
  // clouds (frames absolute and relative to the harness's reference, the
  // cube's positions).
  for (int bits : {0, 8, 14}) {
    absl::StatusOr<std::string> mesh = EncodeMeshDraco(cube, {bits, 5});
    ok &= Check(mesh.status()) &&
          Write(out + "/draco/mesh_" + std::to_string(bits) + ".drc", *mesh);
    absl::StatusOr<std::string> points =
        EncodePositionsDraco(cube.positions, {bits, 5});
    ok &=
        Check(points.status()) &&
        Write(out + "/draco/points_" + std::to_string(bits) + ".drc", *points);
  }
  const std::string edgebreaker =
      DracoWith(cube, draco::MESH_EDGEBREAKER_ENCODING, 11);
  ok &= !edgebreaker.empty() &&
        Write(out + "/draco/edgebreaker.drc", edgebreaker);
  DracoFrameCodec codec(cube.positions, DracoOptions{});
  absl::StatusOr<std::string> frame = codec.Encode(rig.shapes[0].positions);
  ok &= Check(frame.status()) && Write(out + "/draco/frame.drc", *frame);
  // Model files, of a rig small enough for the fuzzer's max_len.
  Rig small;
  small.neutral.positions.resize(4, 3);
  small.neutral.positions << 0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10;
  small.neutral.faces.Add({0, 2, 1});
  small.neutral.faces.Add({0, 1, 3});
  small.neutral.faces.Add({0, 3, 2});
  small.neutral.faces.Add({1, 2, 3});
  small.shapes.push_back({"up", small.neutral.positions.array() + 1.0});
  ok &= WriteModelSeeds(small, out);
  // PC2.
  ok &= Check(WritePointCache(out + "/pc2/two_frames.pc2",
                              {cube.positions, rig.shapes[1].positions}));
  std::error_code ec;
  fs::remove_all(tmp, ec);
  return ok ? 0 : 1;
}

}  // namespace
}  // namespace nfdt

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: nfdt_fuzz_make_seeds OUT\n");
    return 2;
  }
  return nfdt::Run(argv[1]);
}
