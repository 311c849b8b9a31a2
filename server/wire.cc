#include "server/wire.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/geometry/correspondence.h"
#include "core/io/draco_codec.h"

namespace nfdt::service {
namespace {

absl::Status CheckFinite(const Positions& p, const std::string& what) {
  auto [vertex, axis] = FindNonFinite(p);
  if (vertex >= 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        what, ": vertex ", vertex, " coordinate ", std::string(1, "xyz"[axis]),
        " is not finite (", p(vertex, axis), ")"));
  }
  return absl::OkStatus();
}

// The first coordinate beyond `limit` in magnitude (a NaN counts as beyond).
absl::Status CheckRange(const Positions& p, double limit,
                        const std::string& what, const char* quantity) {
  const double* values = p.data();
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    if (!(std::abs(values[i]) <= limit)) {
      const Eigen::Index vertex = i / 3;
      return absl::InvalidArgumentError(absl::StrCat(
          what, ": vertex ", vertex, " ", quantity, " ",
          std::string(1, "xyz"[i % 3]), " = ", values[i],
          std::isfinite(values[i]) ? absl::StrCat(" is beyond +-", limit)
                                   : std::string(" is not finite")));
    }
  }
  return absl::OkStatus();
}

void AppendLittleEndian(uint32_t bits, std::string* out) {
  for (int b = 0; b < 4; ++b)
    out->push_back(static_cast<char>(bits >> (8 * b)));
}

}  // namespace

absl::StatusOr<Mesh> DecodeNeutral(const std::string& draco,
                                   const std::vector<uint32_t>& face_sizes,
                                   int max_vertices, const std::string& field) {
  if (draco.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(field, " is empty"));
  }
  // The vertex limit is checked on the header, before Draco allocates; its
  // attributes may still take up to 255 x 8 bytes per point each
  // (draco_codec.h), bounded by the message size limit the buffer passed.
  ReadLimits limits;
  limits.max_vertices = max_vertices;
  limits.max_faces =
      std::max<int64_t>(limits.max_faces, 4 * int64_t{max_vertices});
  absl::StatusOr<Mesh> mesh = DecodeMeshDraco(draco, limits);
  if (!mesh.ok()) {
    // A count over core/io's read limits stays RESOURCE_EXHAUSTED.
    return absl::Status(
        mesh.status().code() == absl::StatusCode::kResourceExhausted
            ? absl::StatusCode::kResourceExhausted
            : absl::StatusCode::kInvalidArgument,
        absl::StrCat(field, ": corrupt Draco mesh: ", mesh.status().message()));
  }
  if (mesh->num_vertices() > max_vertices) {
    return absl::ResourceExhaustedError(
        absl::StrCat(field, ": ", mesh->num_vertices(),
                     " vertices, over the server limit of ", max_vertices));
  }
  if (!face_sizes.empty()) {
    absl::StatusOr<PolygonFaces> polygons =
        RegroupFans(mesh->faces, face_sizes);
    if (!polygons.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("neutral_face_sizes: ", polygons.status().message(),
                       " (of ", field, ")"));
    }
    mesh->faces = *std::move(polygons);
  }
  NFDT_RETURN_IF_ERROR(CheckFinite(mesh->positions, field));
  NFDT_RETURN_IF_ERROR(
      CheckRange(mesh->positions, kMaxCoordinate, field, "coordinate"));
  absl::Status valid = mesh->Validate();
  if (!valid.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": ", valid.message()));
  }
  return mesh;
}

absl::StatusOr<Positions> DecodeTemplatePositions(
    const std::string& draco, v1::FrameEncoding encoding,
    const Positions& template_neutral, const std::string& what) {
  const int vertices = static_cast<int>(template_neutral.rows());
  absl::StatusOr<Positions> positions =
      DecodePositionsDraco(draco, /*expected_vertices=*/vertices);
  if (!positions.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(
        what, ": corrupt Draco point cloud: ", positions.status().message()));
  }
  if (positions->rows() != vertices) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": ", positions->rows(),
                     " vertices, the model's template has ", vertices));
  }
  NFDT_RETURN_IF_ERROR(CheckFinite(*positions, what));
  if (encoding == v1::FRAME_ENCODING_RELATIVE_TO_TEMPLATE) {
    *positions += template_neutral;
  }
  NFDT_RETURN_IF_ERROR(
      CheckRange(*positions, kMaxCoordinate, what, "coordinate"));
  return positions;
}

absl::Status CheckDisplacements(const Positions& displacements,
                                const std::string& what) {
  return CheckRange(displacements, kMaxDisplacement, what, "displacement");
}

void EncodeDisplacements(const Positions& d, v1::DisplacementEncoding encoding,
                         v1::Displacements* out) {
  const int64_t n = d.size();
  out->set_vertices(static_cast<int>(d.rows()));
  std::string* data = out->mutable_data();
  data->clear();
  const double* values = d.data();  // row-major: x0 y0 z0 x1 ...
  if (encoding == v1::DISPLACEMENT_ENCODING_INT16) {
    out->set_encoding(v1::DISPLACEMENT_ENCODING_INT16);
    double max_abs = 0;
    for (int64_t i = 0; i < n; ++i)
      max_abs = std::max(max_abs, std::abs(values[i]));
    const double scale = max_abs > 0 ? max_abs / 32767.0 : 1.0;
    out->set_scale_mm(scale);
    data->resize(n * 2);
    for (int64_t i = 0; i < n; ++i) {
      const long q = std::lround(values[i] / scale);
      const uint16_t bits = static_cast<uint16_t>(
          static_cast<int16_t>(std::clamp<long>(q, -32767, 32767)));
      (*data)[2 * i] = static_cast<char>(bits & 0xff);
      (*data)[2 * i + 1] = static_cast<char>(bits >> 8);
    }
    return;
  }
  out->set_encoding(v1::DISPLACEMENT_ENCODING_FLOAT32);
  out->clear_scale_mm();
  data->reserve(n * 4);
  for (int64_t i = 0; i < n; ++i) {
    const float f = static_cast<float>(values[i]);
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    AppendLittleEndian(bits, data);
  }
}

void FillInfo(const ModelInfo& info, v1::GetInfoResponse* out) {
  out->set_model_id(info.model_id);
  out->set_template_vertices(info.template_vertices);
  out->set_template_topology(info.template_topology);
  for (const std::string& name : info.shape_names) out->add_shape_names(name);
  out->set_model_version(info.model_version);
  out->set_device(info.device);
  out->set_attention(info.attention);
}

namespace {

// An Axis value as a unit vector (zero for AUTO); INVALID_ARGUMENT naming
// `field` for a value this build does not know.
absl::StatusOr<Eigen::RowVector3d> DecodeAxis(int axis,
                                              const std::string& field) {
  if (axis < v1::AXIS_AUTO || axis > v1::AXIS_NEGATIVE_Z) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": unknown Axis ", axis));
  }
  Eigen::RowVector3d out = Eigen::RowVector3d::Zero();
  if (axis != v1::AXIS_AUTO) {
    const int k = (axis - 1) / 2;  // x, y, z
    out[k] = (axis - 1) % 2 == 0 ? 1.0 : -1.0;
  }
  return out;
}

}  // namespace

absl::StatusOr<TargetOptions> DecodeTargetReading(
    const TargetReadingFields& fields) {
  TargetOptions out;
  NFDT_ASSIGN_OR_RETURN(out.up, DecodeAxis(fields.up, "target_up"));
  NFDT_ASSIGN_OR_RETURN(out.front, DecodeAxis(fields.front, "target_front"));
  if (!out.up.isZero() && out.up.cwiseAbs() == out.front.cwiseAbs()) {
    return absl::InvalidArgumentError(
        "target_front: must not lie along target_up");
  }
  const std::string field = "target_units";
  switch (fields.units) {
    case v1::LENGTH_UNIT_AUTO:
      out.unit_mm = 0;
      break;
    case v1::LENGTH_UNIT_MILLIMETRE:
      out.unit_mm = kMillimetre;
      break;
    case v1::LENGTH_UNIT_CENTIMETRE:
      out.unit_mm = kCentimetre;
      break;
    case v1::LENGTH_UNIT_INCH:
      out.unit_mm = kInch;
      break;
    case v1::LENGTH_UNIT_METRE:
      out.unit_mm = kMetre;
      break;
    case v1::LENGTH_UNIT_DECIMETRE:
      out.unit_mm = kDecimetre;
      break;
    default:
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": unknown LengthUnit ", fields.units));
  }
  return out;
}

}  // namespace nfdt::service
