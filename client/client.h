// C++ client of the NFDT retargeting service, for nfdt-client, farm jobs and
// DCC plugins. No gRPC or protobuf type appears here (pimpl).
//
// Several servers: `servers` lists gRPC targets ("host:port", "ipv4:a,b",
// "dns:///svc.ns:50051"); each gets a channel with round_robin over the
// addresses it resolves to. A frame range is one stream on one server; when
// that server goes away (UNAVAILABLE, or no answer within frame_timeout_s)
// the range continues on the next server, after the last frame received,
// with exponential backoff.
//
//   NFDT_ASSIGN_OR_RETURN(auto client, Client::Create(options));
//   RetargetJob job;  job.target_neutral = neutral;  job.indices = {0, 1, 2};
//   job.frame = [&](int64_t i) -> absl::StatusOr<Positions> { return f[i]; };
//   job.sink = [&](int64_t i, const Positions& d) { ...; return OkStatus(); };
//   NFDT_ASSIGN_OR_RETURN(RetargetSummary s, client->Retarget(job));
#ifndef NFDT_CLIENT_CLIENT_H_
#define NFDT_CLIENT_CLIENT_H_

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/base/progress.h"
#include "core/geometry/mesh.h"

namespace nfdt::client {

struct ClientOptions {
  std::vector<std::string> servers = {"127.0.0.1:50051"};
  std::string token;  // sent as `authorization: Bearer <token>` when set

  bool tls = false;
  std::string tls_root_ca_pem;      // empty: the system roots
  std::string tls_client_cert_pem;  // mTLS, with the key
  std::string tls_client_key_pem;
  std::string tls_server_name;  // override the name checked in the cert

  double call_timeout_s = 60;   // deadline of unary calls
  double frame_timeout_s = 60;  // a stream without an answer this long fails
  int max_attempts = 8;         // tries without progress before giving up
  double initial_backoff_s = 0.25;
  double max_backoff_s = 8;

  int frame_position_bits = 14;      // Draco quantisation of template frames
  bool int16_displacements = false;  // else float32 (exact)
  int window = 0;  // frames in flight per stream (0: the server's maximum)

  absl::Status Validate() const;
};

struct ServerInfo {
  std::string address;  // the target asked
  std::string model_id;
  int template_vertices = 0;
  uint64_t template_topology = 0;
  std::vector<std::string> shape_names;
  std::string server_version, model_version, device, attention;
  int64_t max_message_bytes = 0, target_cache_bytes = 0;
  int max_vertices = 0, max_streams = 0, max_batch = 0, max_in_flight = 0;
  int active_streams = 0;
  Mesh template_neutral;  // when asked for
};

enum class Health { kServing, kNotServing, kUnknown };

// How the server reads a target neutral of another topology than the
// template's.
struct TargetReading {
  // Millimetres per unit (kCentimetre, ...; 0: the server detects it from
  // the head's height when the mesh has a neck, else mm, cm or m from its
  // size). Displacements come back in the same units.
  double unit_mm = 0;
  // The target's up axis and the axis its face looks along, each a
  // coordinate axis (+/-x, y or z) in the target's own coordinates; zero:
  // the server finds them (up from the neck, else +y; front from the
  // face's side, else +z). A Blender object is +z up and faces -y.
  Eigen::RowVector3d up = Eigen::RowVector3d::Zero();
  Eigen::RowVector3d front = Eigen::RowVector3d::Zero();
};

struct RetargetJob {
  Mesh target_neutral;  // sent inline (lossless Draco) on each stream
  TargetReading target_reading;
  // Frame indices to retarget, strictly increasing.
  std::vector<int64_t> indices;
  // Template positions (#Vtemplate by 3, millimetres) of a frame; called
  // again for frames re-sent after a failover.
  std::function<absl::StatusOr<Positions>(int64_t index)> frame;
  // Receives each frame's target displacements (#Vtarget by 3, the target's
  // units, from target_neutral) exactly once, in order within a chunk. With
  // streams > 1 it is called from several threads.
  std::function<absl::Status(int64_t index, const Positions& displacements)>
      sink;
  int streams = 1;    // contiguous chunks run concurrently, one stream each
  std::string label;  // shown in the server's log
  ProgressCallback progress;
};

struct RetargetSummary {
  int64_t frames = 0;
  double seconds = 0;
  double fps = 0;
  int retries = 0;  // streams restarted after a failure
  int64_t bytes_sent = 0, bytes_received = 0;     // frame and result payloads
  std::map<std::string, int> streams_per_server;  // target -> streams opened
};

class Client {
 public:
  static absl::StatusOr<std::unique_ptr<Client>> Create(ClientOptions options);
  ~Client();

  // GetInfo of the first server that answers.
  absl::StatusOr<ServerInfo> GetInfo(bool include_template_neutral = false);
  // grpc.health.v1 of every server; kServing only when all serve.
  absl::StatusOr<Health> CheckHealth();
  // Registers a neutral read as `reading` says; returns its target id
  // (idempotent) and, when `registration` is given, how the server read it
  // (units, alignment, the parts that move).
  absl::StatusOr<std::string> RegisterTarget(
      const Mesh& neutral, const TargetReading& reading = {},
      std::string* registration = nullptr);
  absl::StatusOr<RetargetSummary> Retarget(const RetargetJob& job);
  // The model's template rig transferred onto `target_neutral`: a rig with
  // that neutral and one absolute shape per template shape.
  absl::StatusOr<Rig> TransferRig(const Mesh& target_neutral,
                                  const TargetReading& reading = {});

  class Impl;

 private:
  explicit Client(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Whether a failed call is worth retrying (on another server).
bool IsRetryable(const absl::Status& status);

}  // namespace nfdt::client

#endif  // NFDT_CLIENT_CLIENT_H_
