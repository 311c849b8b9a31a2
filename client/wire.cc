#include "client/wire.h"

#include <cstdint>
#include <cstring>
#include <string>

#include "absl/strings/str_cat.h"
#include "client/client.h"
#include "core/base/status_macros.h"
#include "core/geometry/correspondence.h"
#include "core/io/draco_codec.h"

namespace nfdt::client {

absl::Status FromGrpcStatus(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                      status.error_message());
}

absl::StatusOr<Positions> DecodeDisplacements(const v1::Displacements& d,
                                              int expected_vertices) {
  const int vertices = d.vertices();
  if (vertices < 0 ||
      (expected_vertices >= 0 && vertices != expected_vertices)) {
    return absl::InvalidArgumentError(
        absl::StrCat("displacements for ", vertices,
                     " vertices, the target has ", expected_vertices));
  }
  const std::string& data = d.data();
  const int64_t n = int64_t{vertices} * 3;
  Positions out(vertices, 3);
  double* values = out.data();
  const auto* bytes = reinterpret_cast<const unsigned char*>(data.data());
  switch (d.encoding()) {
    case v1::DISPLACEMENT_ENCODING_UNSPECIFIED:
    case v1::DISPLACEMENT_ENCODING_FLOAT32: {
      if (static_cast<int64_t>(data.size()) != n * 4) {
        return absl::InvalidArgumentError(
            absl::StrCat("float32 displacements: ", data.size(),
                         " bytes, expected ", n * 4));
      }
      for (int64_t i = 0; i < n; ++i) {
        const uint32_t bits =
            uint32_t{bytes[4 * i]} | uint32_t{bytes[4 * i + 1]} << 8 |
            uint32_t{bytes[4 * i + 2]} << 16 | uint32_t{bytes[4 * i + 3]} << 24;
        float f;
        std::memcpy(&f, &bits, 4);
        values[i] = f;
      }
      return out;
    }
    case v1::DISPLACEMENT_ENCODING_INT16: {
      if (static_cast<int64_t>(data.size()) != n * 2) {
        return absl::InvalidArgumentError(absl::StrCat(
            "int16 displacements: ", data.size(), " bytes, expected ", n * 2));
      }
      const double scale = d.scale_mm();
      for (int64_t i = 0; i < n; ++i) {
        const auto q = static_cast<int16_t>(uint16_t{bytes[2 * i]} |
                                            uint16_t{bytes[2 * i + 1]} << 8);
        values[i] = q * scale;
      }
      return out;
    }
    default:
      return absl::InvalidArgumentError(
          absl::StrCat("unknown displacement encoding ", d.encoding()));
  }
}

absl::Status FillServerInfo(const v1::GetInfoResponse& r, ServerInfo* info) {
  info->model_id = r.model_id();
  info->template_vertices = r.template_vertices();
  info->template_topology = r.template_topology();
  info->shape_names.assign(r.shape_names().begin(), r.shape_names().end());
  info->server_version = r.server_version();
  info->model_version = r.model_version();
  info->device = r.device();
  info->attention = r.attention();
  info->max_message_bytes = r.limits().max_message_bytes();
  info->max_vertices = r.limits().max_vertices();
  info->max_streams = r.limits().max_streams();
  info->max_batch = r.limits().max_batch();
  info->max_in_flight = r.limits().max_in_flight();
  info->target_cache_bytes = r.limits().target_cache_bytes();
  info->active_streams = r.active_streams();
  if (!r.template_neutral_draco().empty()) {
    NFDT_ASSIGN_OR_RETURN(info->template_neutral,
                          DecodeMeshDraco(r.template_neutral_draco()));
  }
  return absl::OkStatus();
}

absl::StatusOr<v1::LengthUnit> EncodeTargetUnits(double unit_mm) {
  if (unit_mm == 0) return v1::LENGTH_UNIT_AUTO;
  if (unit_mm == kMillimetre) return v1::LENGTH_UNIT_MILLIMETRE;
  if (unit_mm == kCentimetre) return v1::LENGTH_UNIT_CENTIMETRE;
  if (unit_mm == kInch) return v1::LENGTH_UNIT_INCH;
  if (unit_mm == kMetre) return v1::LENGTH_UNIT_METRE;
  if (unit_mm == kDecimetre) return v1::LENGTH_UNIT_DECIMETRE;
  return absl::InvalidArgumentError(absl::StrCat(
      "target units: ", unit_mm,
      " mm per unit is not one the service takes (mm, cm, dm, in, m)"));
}

namespace {

absl::StatusOr<v1::Axis> EncodeAxis(const Eigen::RowVector3d& d,
                                    const char* what) {
  if (d.isZero()) return v1::AXIS_AUTO;
  for (int k = 0; k < 3; ++k) {
    for (int sign : {1, -1}) {
      Eigen::RowVector3d axis = Eigen::RowVector3d::Zero();
      axis[k] = sign;
      if (d == axis)
        return static_cast<v1::Axis>(1 + 2 * k + (sign > 0 ? 0 : 1));
    }
  }
  return absl::InvalidArgumentError(
      absl::StrCat("target ", what, ": (", d[0], ", ", d[1], ", ", d[2],
                   ") is not a coordinate axis (+x, -x, +y, -y, +z, -z)"));
}

}  // namespace

absl::StatusOr<EncodedReading> EncodeTargetReading(
    const TargetReading& reading) {
  EncodedReading out;
  NFDT_ASSIGN_OR_RETURN(out.units, EncodeTargetUnits(reading.unit_mm));
  NFDT_ASSIGN_OR_RETURN(out.up, EncodeAxis(reading.up, "up"));
  NFDT_ASSIGN_OR_RETURN(out.front, EncodeAxis(reading.front, "front"));
  if (out.up != v1::AXIS_AUTO && out.front != v1::AXIS_AUTO &&
      (out.up - 1) / 2 == (out.front - 1) / 2) {
    return absl::InvalidArgumentError(
        "target front: must not lie along the up axis");
  }
  return out;
}

absl::StatusOr<EncodedNeutral> EncodeNeutral(const Mesh& neutral) {
  EncodedNeutral out;
  NFDT_ASSIGN_OR_RETURN(out.draco,
                        EncodeMeshDraco(neutral, DracoOptions{0, 5}));
  bool triangles = true;
  for (int f = 0; f < neutral.faces.num_faces(); ++f) {
    triangles = triangles && neutral.faces.arity(f) == 3;
  }
  if (!triangles) {
    out.face_sizes.reserve(neutral.faces.num_faces());
    for (int f = 0; f < neutral.faces.num_faces(); ++f) {
      out.face_sizes.push_back(static_cast<uint32_t>(neutral.faces.arity(f)));
    }
  }
  return out;
}

}  // namespace nfdt::client
