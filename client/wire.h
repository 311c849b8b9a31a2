// The one place the client converts nfdt.v1 messages to core types and back.
#ifndef NFDT_CLIENT_WIRE_H_
#define NFDT_CLIENT_WIRE_H_

#include "absl/status/status.h"
#include "absl/status/statusor.h"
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

absl::Status FillServerInfo(const v1::GetInfoResponse& response,
                            ServerInfo* info);

}  // namespace nfdt::client

#endif  // NFDT_CLIENT_WIRE_H_
