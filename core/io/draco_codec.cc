#include "core/io/draco_codec.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "draco/compression/config/compression_shared.h"
#include "draco/compression/decode.h"
#include "draco/compression/encode.h"
#include "draco/compression/point_cloud/point_cloud_decoder.h"
#include "draco/core/decoder_buffer.h"
#include "draco/core/encoder_buffer.h"
#include "draco/core/varint_decoding.h"
#include "draco/mesh/mesh.h"
#include "draco/metadata/geometry_metadata.h"
#include "draco/metadata/metadata_decoder.h"
#include "draco/point_cloud/point_cloud.h"

namespace nfdt {
namespace {

absl::Status CheckOptions(const DracoOptions& options) {
  if (options.position_bits < 0 || options.position_bits > 30) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco: position_bits is ", options.position_bits,
                     ", expected 0 (lossless) or 1..30"));
  }
  if (options.speed < 0 || options.speed > 10) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco: speed is ", options.speed, ", expected 0..10"));
  }
  return absl::OkStatus();
}

absl::Status CheckPositions(const Positions& positions) {
  if (positions.rows() == 0) {
    return absl::InvalidArgumentError("Draco: no vertices to encode");
  }
  auto [v, a] = FindNonFinite(positions);
  if (v >= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco: vertex ", v, " has a non-finite coordinate"));
  }
  return absl::OkStatus();
}

// Adds a float32 POSITION attribute holding `positions` to `pc`, one value
// per point in order (identity mapping).
void AddPositions(const Positions& positions, draco::PointCloud* pc) {
  const int n = static_cast<int>(positions.rows());
  pc->set_num_points(n);
  draco::GeometryAttribute ga;
  ga.Init(draco::GeometryAttribute::POSITION, nullptr, 3, draco::DT_FLOAT32,
          false, sizeof(float) * 3, 0);
  const int id = pc->AddAttribute(ga, /*identity_mapping=*/true, n);
  draco::PointAttribute* att = pc->attribute(id);
  for (int i = 0; i < n; ++i) {
    const float xyz[3] = {static_cast<float>(positions(i, 0)),
                          static_cast<float>(positions(i, 1)),
                          static_cast<float>(positions(i, 2))};
    att->SetAttributeValue(draco::AttributeValueIndex(i), xyz);
  }
}

void Configure(const DracoOptions& options, int method,
               draco::Encoder* encoder) {
  encoder->SetSpeedOptions(options.speed, options.speed);
  encoder->SetEncodingMethod(method);
  if (options.position_bits > 0) {
    encoder->SetAttributeQuantization(draco::GeometryAttribute::POSITION,
                                      options.position_bits);
  }
}

absl::Status FromDraco(const draco::Status& s, const char* what) {
  if (s.ok()) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("Draco: ", what, ": ", s.error_msg_string()));
}

// What a Draco buffer declares ahead of its payload, read without decoding
// it. `faces` is -1 for a point cloud.
struct DeclaredCounts {
  draco::EncodedGeometryType type = draco::INVALID_GEOMETRY_TYPE;
  int64_t points = 0;
  int64_t faces = -1;
};

// Reads a count stored as uint32 (older bitstreams) or as a varint.
bool ReadCount(bool fixed_width, draco::DecoderBuffer* buffer,
               uint32_t* value) {
  if (fixed_width) return buffer->Decode(value);
  return draco::DecodeVarint(value, buffer);
}

// Walks the header, the optional metadata and the first fields of the
// geometry data as Draco's decoders do (point_cloud_decoder.cc,
// mesh_sequential_decoder.cc, mesh_edgebreaker_decoder_impl.cc), stopping at
// the counts. Bitstreams 1.0 to 2.2 (mesh) and 2.3 (point cloud).
absl::StatusOr<DeclaredCounts> PeekCounts(const std::string& bytes) {
  draco::DecoderBuffer buffer;
  buffer.Init(bytes.data(), bytes.size());
  draco::DracoHeader header;
  const draco::Status hs =
      draco::PointCloudDecoder::DecodeHeader(&buffer, &header);
  if (!hs.ok()) return FromDraco(hs, "not a Draco buffer");
  if (header.version_major < 1 || header.version_major > 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco: unknown bitstream version ", header.version_major,
                     ".", header.version_minor));
  }
  const uint16_t version =
      DRACO_BITSTREAM_VERSION(header.version_major, header.version_minor);
  buffer.set_bitstream_version(version);
  if (version >= DRACO_BITSTREAM_VERSION(1, 3) &&
      (header.flags & METADATA_FLAG_MASK)) {
    draco::GeometryMetadata metadata;
    draco::MetadataDecoder metadata_decoder;
    if (!metadata_decoder.DecodeGeometryMetadata(&buffer, &metadata)) {
      return absl::InvalidArgumentError("Draco: corrupt metadata");
    }
  }
  const absl::Status truncated =
      absl::InvalidArgumentError("Draco: buffer ends inside its header");
  DeclaredCounts counts;
  // The byte is compared before it becomes an enum: a value outside the
  // enum's range would be undefined behaviour.
  if (header.encoder_type == draco::POINT_CLOUD) {
    counts.type = draco::POINT_CLOUD;
    // Sequential and kd-tree point clouds both start with an int32 count.
    int32_t points = 0;
    if (!buffer.Decode(&points)) return truncated;
    if (points < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("Draco: buffer declares ", points, " points"));
    }
    counts.points = points;
    // Then the attribute descriptors, which fix the bytes per point Draco
    // allocates (up to 255 components of 8 bytes): a frame holds exactly one
    // attribute, POSITION, float32 x 3. Neither point cloud decoder reads
    // anything before them.
    uint8_t decoders = 0, att_type = 0, data_type = 0, components = 0;
    uint32_t attributes = 0;
    if (!buffer.Decode(&decoders) ||
        !ReadCount(version < DRACO_BITSTREAM_VERSION(2, 0), &buffer,
                   &attributes) ||
        !buffer.Decode(&att_type) || !buffer.Decode(&data_type) ||
        !buffer.Decode(&components)) {
      return truncated;
    }
    if (decoders != 1 || attributes != 1 ||
        att_type != draco::GeometryAttribute::POSITION ||
        data_type != draco::DT_FLOAT32 || components != 3) {
      return absl::InvalidArgumentError(absl::StrCat(
          "Draco: a point cloud of positions holds one float32 x 3 POSITION "
          "attribute; this one declares ",
          decoders, " attribute decoders, ", attributes,
          " attributes, the first of type ", att_type, ", data type ",
          data_type, ", ", components, " components"));
    }
    // A kd-tree cloud of bitstream < 2.3 sizes its attribute by a second
    // count further on (kd_tree_attributes_decoder.cc, the old-bitstream
    // path), which the first does not bound: it must be the same.
    if (header.encoder_method == draco::POINT_CLOUD_KD_TREE_ENCODING &&
        version < DRACO_BITSTREAM_VERSION(2, 3)) {
      uint8_t normalized = 0, method = 0, level = 0;
      uint16_t old_id = 0;
      uint32_t unique_id = 0, data_points = 0;
      if (!buffer.Decode(&normalized)) return truncated;
      const bool id_read = version < DRACO_BITSTREAM_VERSION(1, 3)
                               ? buffer.Decode(&old_id)
                               : draco::DecodeVarint(&unique_id, &buffer);
      if (!id_read || !buffer.Decode(&method) || !buffer.Decode(&level) ||
          !buffer.Decode(&data_points)) {
        return truncated;
      }
      if (data_points != counts.points) {
        return absl::InvalidArgumentError(absl::StrCat(
            "Draco: kd-tree point cloud (bitstream ", header.version_major, ".",
            header.version_minor, ") declares ", counts.points,
            " points in its header and ", data_points, " in its data"));
      }
    }
    return counts;
  }
  if (header.encoder_type != draco::TRIANGULAR_MESH) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco: unknown geometry type ",
                     static_cast<int>(header.encoder_type)));
  }
  counts.type = draco::TRIANGULAR_MESH;
  uint32_t faces = 0, points = 0;
  if (header.encoder_method == draco::MESH_SEQUENTIAL_ENCODING) {
    const bool fixed = version < DRACO_BITSTREAM_VERSION(2, 2);
    if (!ReadCount(fixed, &buffer, &faces) ||
        !ReadCount(fixed, &buffer, &points)) {
      return truncated;
    }
  } else if (header.encoder_method == draco::MESH_EDGEBREAKER_ENCODING) {
    uint8_t traversal_type = 0;
    if (!buffer.Decode(&traversal_type)) return truncated;
    const bool fixed = version < DRACO_BITSTREAM_VERSION(2, 0);
    if (version < DRACO_BITSTREAM_VERSION(2, 2)) {
      uint32_t new_vertices = 0;
      if (!ReadCount(fixed, &buffer, &new_vertices)) return truncated;
    }
    // Corners, hence points, of an edgebreaker mesh are at most 3 per face;
    // its encoded vertices are checked as points.
    if (!ReadCount(fixed, &buffer, &points) ||
        !ReadCount(fixed, &buffer, &faces)) {
      return truncated;
    }
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco: unknown mesh encoding method ",
                     static_cast<int>(header.encoder_method)));
  }
  counts.points = points;
  counts.faces = faces;
  return counts;
}

// The counts of `bytes`, checked: the geometry type is `type`, the point
// count is `expected_points` (when >= 0) and every count is within `limits`.
absl::StatusOr<DeclaredCounts> CheckDeclaredCounts(
    const std::string& bytes, draco::EncodedGeometryType type,
    int64_t expected_points, const ReadLimits& limits) {
  if (bytes.empty()) return absl::InvalidArgumentError("Draco: empty buffer");
  NFDT_RETURN_IF_ERROR(limits.Validate());
  NFDT_ASSIGN_OR_RETURN(DeclaredCounts counts, PeekCounts(bytes));
  if (counts.type != type) {
    return absl::InvalidArgumentError(
        type == draco::TRIANGULAR_MESH
            ? "Draco: buffer holds a point cloud, not a mesh"
            : "Draco: buffer holds a mesh, expected a point cloud of "
              "positions");
  }
  if (expected_points >= 0 && counts.points != expected_points) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco: buffer holds ", counts.points,
                     " vertices, expected ", expected_points));
  }
  NFDT_RETURN_IF_ERROR(CheckLimit("Draco: buffer declares", counts.points,
                                  limits.max_vertices, "points"));
  NFDT_RETURN_IF_ERROR(CheckLimit("Draco: buffer declares", counts.faces,
                                  limits.max_faces, "faces"));
  return counts;
}

// Positions of every point of a decoded point cloud, checking the attribute
// really covers them (a corrupt buffer may decode to something inconsistent).
absl::StatusOr<Positions> ExtractPositions(const draco::PointCloud& pc) {
  const draco::PointAttribute* att =
      pc.GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (att == nullptr || att->num_components() != 3 ||
      att->buffer() == nullptr) {
    return absl::InvalidArgumentError(
        "Draco: decoded geometry has no 3-component POSITION attribute");
  }
  // Draco decodes positions to float32, quantised or not.
  if (att->data_type() != draco::DT_FLOAT32 ||
      att->byte_stride() != 3 * sizeof(float)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "Draco: POSITION is of data type ", static_cast<int>(att->data_type()),
        " with stride ", att->byte_stride(), ", expected float32 x 3"));
  }
  const int n = static_cast<int>(pc.num_points());
  if (n <= 0) {
    return absl::InvalidArgumentError("Draco: decoded geometry has no points");
  }
  if (!att->is_mapping_identity() &&
      att->indices_map_size() < static_cast<size_t>(n)) {
    return absl::InvalidArgumentError(
        "Draco: decoded POSITION attribute maps fewer points than declared");
  }
  Positions positions(n, 3);
  for (int i = 0; i < n; ++i) {
    const draco::AttributeValueIndex vi =
        att->mapped_index(draco::PointIndex(i));
    if (vi.value() >= att->size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("Draco: point ", i, " refers to position value ",
                       vi.value(), " of ", att->size()));
    }
    // Read as stored, bounds-checked; ConvertValue would read the
    // attribute's `normalized` flag, a bool a corrupt buffer can leave
    // holding any byte (undefined behaviour, found by fuzzing).
    std::array<float, 3> xyz;
    if (!att->GetValue<float, 3>(vi, &xyz)) {
      return absl::InvalidArgumentError(
          absl::StrCat("Draco: position value ", vi.value(),
                       " lies past the end of its buffer"));
    }
    for (int a = 0; a < 3; ++a) {
      if (!std::isfinite(xyz[a])) {
        return absl::InvalidArgumentError(absl::StrCat(
            "Draco: decoded point ", i, " has a non-finite coordinate"));
      }
      positions(i, a) = xyz[a];
    }
  }
  return positions;
}

}  // namespace

absl::StatusOr<std::string> EncodeMeshDraco(const Mesh& mesh,
                                            const DracoOptions& options) {
  NFDT_RETURN_IF_ERROR(CheckOptions(options));
  NFDT_RETURN_IF_ERROR(CheckPositions(mesh.positions));
  draco::Mesh dmesh;
  AddPositions(mesh.positions, &dmesh);
  const Triangles tris = Triangulate(mesh.faces);
  for (Eigen::Index t = 0; t < tris.rows(); ++t) {
    for (int c = 0; c < 3; ++c) {
      if (tris(t, c) < 0 || tris(t, c) >= mesh.num_vertices()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "Draco: triangle ", t, " refers to vertex ", tris(t, c)));
      }
    }
    dmesh.AddFace({draco::PointIndex(tris(t, 0)), draco::PointIndex(tris(t, 1)),
                   draco::PointIndex(tris(t, 2))});
  }
  draco::Encoder encoder;
  // The sequential encoder writes points in their own order; the default
  // edgebreaker encoder would renumber them.
  Configure(options, draco::MESH_SEQUENTIAL_ENCODING, &encoder);
  draco::EncoderBuffer buffer;
  NFDT_RETURN_IF_ERROR(
      FromDraco(encoder.EncodeMeshToBuffer(dmesh, &buffer), "mesh encoding"));
  return std::string(buffer.data(), buffer.size());
}

absl::StatusOr<Mesh> DecodeMeshDraco(const std::string& bytes,
                                     const ReadLimits& limits) {
  NFDT_RETURN_IF_ERROR(
      CheckDeclaredCounts(bytes, draco::TRIANGULAR_MESH, -1, limits).status());
  draco::DecoderBuffer buffer;
  buffer.Init(bytes.data(), bytes.size());
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&buffer);
  if (!decoded.ok()) return FromDraco(decoded.status(), "mesh decoding");
  const draco::Mesh& dmesh = *decoded.value();
  // Points after decoding may outnumber the encoded vertices (attribute
  // seams split them), so the limits are checked again.
  NFDT_RETURN_IF_ERROR(CheckLimit("Draco: decoded mesh has", dmesh.num_points(),
                                  limits.max_vertices, "points"));
  NFDT_RETURN_IF_ERROR(CheckLimit("Draco: decoded mesh has", dmesh.num_faces(),
                                  limits.max_faces, "faces"));
  Mesh mesh;
  NFDT_ASSIGN_OR_RETURN(mesh.positions, ExtractPositions(dmesh));
  const uint32_t n = static_cast<uint32_t>(mesh.num_vertices());
  for (draco::FaceIndex f(0); f < dmesh.num_faces(); ++f) {
    const draco::Mesh::Face& face = dmesh.face(f);
    int32_t tri[3];
    for (int c = 0; c < 3; ++c) {
      if (face[c].value() >= n) {
        return absl::InvalidArgumentError(
            absl::StrCat("Draco: face ", f.value(), " refers to point ",
                         face[c].value(), " of ", n));
      }
      tri[c] = static_cast<int32_t>(face[c].value());
    }
    mesh.faces.Add(tri, 3);
  }
  return mesh;
}

absl::StatusOr<std::string> EncodePositionsDraco(const Positions& positions,
                                                 const DracoOptions& options) {
  NFDT_RETURN_IF_ERROR(CheckOptions(options));
  NFDT_RETURN_IF_ERROR(CheckPositions(positions));
  draco::PointCloud pc;
  AddPositions(positions, &pc);
  draco::Encoder encoder;
  Configure(options, draco::POINT_CLOUD_SEQUENTIAL_ENCODING, &encoder);
  draco::EncoderBuffer buffer;
  NFDT_RETURN_IF_ERROR(FromDraco(encoder.EncodePointCloudToBuffer(pc, &buffer),
                                 "point cloud encoding"));
  return std::string(buffer.data(), buffer.size());
}

absl::StatusOr<Positions> DecodePositionsDraco(const std::string& bytes,
                                               int expected_vertices,
                                               const ReadLimits& limits) {
  NFDT_RETURN_IF_ERROR(
      CheckDeclaredCounts(bytes, draco::POINT_CLOUD, expected_vertices, limits)
          .status());
  draco::DecoderBuffer buffer;
  buffer.Init(bytes.data(), bytes.size());
  draco::Decoder decoder;
  auto decoded = decoder.DecodePointCloudFromBuffer(&buffer);
  if (!decoded.ok()) return FromDraco(decoded.status(), "point cloud decoding");
  NFDT_ASSIGN_OR_RETURN(Positions positions,
                        ExtractPositions(*decoded.value()));
  if (expected_vertices >= 0 && positions.rows() != expected_vertices) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco: buffer holds ", positions.rows(),
                     " vertices, expected ", expected_vertices));
  }
  return positions;
}

DracoFrameCodec::DracoFrameCodec(Positions reference, DracoOptions options)
    : reference_(std::move(reference)), options_(options) {}

absl::StatusOr<std::string> DracoFrameCodec::Encode(
    const Positions& frame) const {
  if (frame.rows() != reference_.rows()) {
    return absl::InvalidArgumentError(
        absl::StrCat("Draco frame: ", frame.rows(),
                     " vertices, the reference has ", reference_.rows()));
  }
  return EncodePositionsDraco(frame - reference_, options_);
}

absl::StatusOr<Positions> DracoFrameCodec::Decode(
    const std::string& bytes) const {
  // The count is fixed by the reference, so that is the only bound needed.
  ReadLimits limits;
  limits.max_vertices = std::max<int64_t>(1, reference_.rows());
  NFDT_ASSIGN_OR_RETURN(
      Positions delta,
      DecodePositionsDraco(bytes, static_cast<int>(reference_.rows()), limits));
  return Positions(delta + reference_);
}

double MaxQuantisationError(const Positions& positions, int bits) {
  if (positions.rows() == 0) return 0;
  const Eigen::RowVector3d lo = positions.colwise().minCoeff();
  const Eigen::RowVector3d hi = positions.colwise().maxCoeff();
  const double side = (hi - lo).maxCoeff();
  const double magnitude = positions.cwiseAbs().maxCoeff();
  // Values travel as float32: rounding to float, and Draco's own float
  // arithmetic on the range and the dequantised value, add a few ulps.
  const double float_rounding =
      4.0 * magnitude * std::numeric_limits<float>::epsilon();
  if (bits <= 0) return float_rounding;
  return side / (std::pow(2.0, bits) - 1.0) / 2.0 + float_rounding;
}

}  // namespace nfdt
