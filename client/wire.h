// The one place the client converts nfdt.v1 messages to core types and back.
#ifndef NFDT_CLIENT_WIRE_H_
#define NFDT_CLIENT_WIRE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/client.h"
#include "core/geometry/mesh.h"
#include "grpcpp/support/status.h"
#include "nfdt/v1/nfdt.pb.h"

namespace nfdt::client {

struct ServerInfo;

// The one place the client maps grpc::Status to absl::Status.
absl::Status FromGrpcStatus(const grpc::Status& status);

// Target displacements (#V by 3, millimetres) from a response; checks the
// vertex count against `expected_vertices` (>= 0) and the byte length.
absl::StatusOr<Positions> DecodeDisplacements(const v1::Displacements& d,
                                              int expected_vertices);

// The LengthUnit for millimetres per target unit (0: AUTO);
// INVALID_ARGUMENT for a unit the protocol does not name.
absl::StatusOr<v1::LengthUnit> EncodeTargetUnits(double unit_mm);

// A TargetReading as the protocol's target_units, target_up and
// target_front fields; INVALID_ARGUMENT for a unit the protocol does not
// name, a direction that is not a coordinate axis or zero, or a front along
// the up axis.
struct EncodedReading {
  v1::LengthUnit units = v1::LENGTH_UNIT_AUTO;
  v1::Axis up = v1::AXIS_AUTO;
  v1::Axis front = v1::AXIS_AUTO;
};
absl::StatusOr<EncodedReading> EncodeTargetReading(
    const TargetReading& reading);
template <typename Message>
void SetReading(const EncodedReading& r, Message* m) {
  m->set_target_units(r.units);
  m->set_target_up(r.up);
  m->set_target_front(r.front);
}

// A target neutral as requests carry it: a lossless Draco mesh (triangles,
// vertex order kept) and, when the mesh has faces other than triangles,
// each face's corner count (neutral_face_sizes), so the server registers
// the same polygons `nfdt transfer-rig` reads from the file.
struct EncodedNeutral {
  std::string draco;
  std::vector<uint32_t> face_sizes;  // empty for an all-triangle mesh
};
absl::StatusOr<EncodedNeutral> EncodeNeutral(const Mesh& neutral);
template <typename Message>
void SetNeutral(const EncodedNeutral& n, Message* m) {
  m->set_neutral_draco(n.draco);
  m->mutable_neutral_face_sizes()->Assign(n.face_sizes.begin(),
                                          n.face_sizes.end());
}

absl::Status FillServerInfo(const v1::GetInfoResponse& response,
                            ServerInfo* info);

}  // namespace nfdt::client

#endif  // NFDT_CLIENT_WIRE_H_
