// nfdt-client: the command-line client of nfdt-server (see --help and
// client/README.md for the exit codes farm managers retry on).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "client/client.h"
#include "core/base/credentials.h"
#include "core/base/files.h"
#include "core/base/flags.h"
#include "core/base/progress.h"
#include "core/geometry/correspondence.h"
#include "core/geometry/head_region.h"
#include "core/geometry/template_match.h"
#include "core/io/mesh_io.h"

namespace {

using nfdt::client::Client;
using nfdt::client::ClientOptions;

constexpr int kExitOk = 0;
constexpr int kExitFailed = 1;      // permanent: bad input, rejected data
constexpr int kExitUsage = 2;       // bad flags
constexpr int kExitRetry = 3;       // servers unavailable: retry the task
constexpr int kExitAuth = 4;        // token or certificate refused
constexpr int kExitNotServing = 5;  // health: reachable, not serving

constexpr char kExitCodes[] =
    "Exit codes: 0 done; 1 failed (bad input or data the server rejected: do "
    "not retry); 2 bad flags; 3 servers unavailable or too slow after retries "
    "(retry the task later); 4 authentication refused; 5 (health) reachable "
    "but not serving.";

int ExitCodeFor(const absl::Status& s) {
  if (s.ok()) return kExitOk;
  if (s.code() == absl::StatusCode::kUnauthenticated ||
      s.code() == absl::StatusCode::kPermissionDenied) {
    return kExitAuth;
  }
  if (nfdt::client::IsRetryable(s) ||
      s.code() == absl::StatusCode::kCancelled) {
    return kExitRetry;
  }
  return kExitFailed;
}

int Fail(const absl::Status& s) {
  std::cerr << "nfdt-client: " << s.ToString() << "\n";
  return ExitCodeFor(s);
}

struct Common {
  std::vector<std::string> servers;
  std::string token_file, tls_ca, tls_cert, tls_key, tls_server_name;
  bool tls = false, int16 = false;
  double timeout = 60, frame_timeout = 60;
  int attempts = 8, bits = 14;

  void Declare(nfdt::FlagSet& flags) {
    flags.StringList("server", &servers,
                     "server as a gRPC target (host:port, ipv4:a,b, "
                     "dns:///name:port); repeat for several (round_robin, "
                     "failover). Default 127.0.0.1:50051");
    flags.String("token-file", &token_file,
                 "file holding the bearer token (default: env NFDT_TOKEN)");
    flags.Bool("tls", &tls, "connect with TLS");
    flags.String("tls-ca", &tls_ca, "PEM CA to verify the server (with --tls)");
    flags.String("tls-cert", &tls_cert, "PEM client certificate (mTLS)");
    flags.String("tls-key", &tls_key, "PEM key of --tls-cert");
    flags.String("tls-server-name", &tls_server_name,
                 "name to expect in the server certificate");
    flags.Double("timeout", &timeout, "deadline of each unary call (s)");
    flags.Double("frame-timeout", &frame_timeout,
                 "a stream without an answer this long is retried (s)");
    flags.Int("max-attempts", &attempts,
              "tries without progress before giving up (exit 3)");
    flags.Int("position-bits", &bits, "Draco quantisation bits of frames");
    flags.Bool("int16", &int16, "ask for int16-quantised displacements");
  }

  absl::StatusOr<std::unique_ptr<Client>> Connect() const {
    ClientOptions o;
    if (!servers.empty()) o.servers = servers;
    for (auto [path, out] : {std::pair{tls_ca, &o.tls_root_ca_pem},
                             std::pair{tls_cert, &o.tls_client_cert_pem},
                             std::pair{tls_key, &o.tls_client_key_pem}}) {
      absl::StatusOr<std::string> text = nfdt::ReadOptionalFile(path);
      if (!text.ok()) return text.status();
      *out = *std::move(text);
    }
    absl::StatusOr<std::string> token = nfdt::ReadBearerToken(token_file);
    if (!token.ok()) return token.status();
    o.token = *std::move(token);
    o.tls = tls || !tls_ca.empty();
    o.tls_server_name = tls_server_name;
    o.call_timeout_s = timeout;
    o.frame_timeout_s = frame_timeout;
    o.max_attempts = attempts;
    o.frame_position_bits = bits;
    o.int16_displacements = int16;
    return Client::Create(std::move(o));
  }
};

// Parses; returns -1 to continue, else the exit code.
int ParseFlags(nfdt::FlagSet& flags, const std::vector<std::string>& args) {
  absl::Status s = flags.Parse(args);
  if (flags.help_requested()) {
    std::cout << flags.Usage() << kExitCodes << "\n";
    return kExitOk;
  }
  if (!s.ok()) {
    std::cerr << "nfdt-client: " << s.message() << "\n" << flags.Usage();
    return kExitUsage;
  }
  return -1;
}

int Info(const std::vector<std::string>& args) {
  nfdt::FlagSet flags("nfdt-client info", "Shows what the server runs.");
  Common common;
  common.Declare(flags);
  if (int rc = ParseFlags(flags, args); rc >= 0) return rc;
  auto client = common.Connect();
  if (!client.ok()) return Fail(client.status());
  auto info = (*client)->GetInfo();
  if (!info.ok()) return Fail(info.status());
  std::cout << "server:            " << info->address << "\n"
            << "server version:    " << info->server_version << "\n"
            << "model id:          " << info->model_id << "\n"
            << "model version:     " << info->model_version << "\n"
            << "device:            " << info->device << "\n"
            << "attention:         " << info->attention << "\n"
            << "template vertices: " << info->template_vertices << "\n"
            << "template topology: "
            << absl::StrFormat("%016x", info->template_topology) << "\n"
            << "shapes:            " << info->shape_names.size() << "\n"
            << "active streams:    " << info->active_streams << " of "
            << info->max_streams << "\n"
            << "max batch:         " << info->max_batch << "\n"
            << "max vertices:      " << info->max_vertices << "\n";
  return kExitOk;
}

int HealthCmd(const std::vector<std::string>& args) {
  nfdt::FlagSet flags("nfdt-client health",
                      "grpc.health.v1 check of every --server: exit 0 when "
                      "all serve, 5 when one is up but not serving, 3 when "
                      "one cannot be reached.");
  Common common;
  common.timeout = 5;
  common.Declare(flags);
  double wait = 0;
  flags.Double("wait", &wait,
               "ask again until every server is SERVING, for up to this many "
               "seconds (0: ask once); the exit code is the last answer's");
  if (int rc = ParseFlags(flags, args); rc >= 0) return rc;
  auto client = common.Connect();
  if (!client.ok()) return Fail(client.status());
  const auto deadline =
      std::chrono::steady_clock::now() +
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(std::max(0.0, wait)));
  while (true) {
    auto health = (*client)->CheckHealth();
    if (health.ok() && *health == nfdt::client::Health::kServing) {
      std::cout << "SERVING\n";
      return kExitOk;
    }
    if (std::chrono::steady_clock::now() >= deadline) {
      if (!health.ok()) return Fail(health.status());
      std::cout << "NOT_SERVING\n";
      return kExitNotServing;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
}

// --target-units, --target-up, --target-front: how the server reads the
// target mesh's coordinates.
struct TargetUnits {
  std::string name = "auto", up = "auto", front = "auto";
  void Declare(nfdt::FlagSet& flags) {
    flags.String("target-units", &name,
                 "units of the target mesh (another topology than the "
                 "template's): auto (from the head's height when it has a "
                 "neck, else mm, cm or m from its size), mm, cm, dm, in or "
                 "m; the output keeps them");
    flags.String("target-up", &up,
                 "the target's up axis (+x, -x, +y, -y, +z, -z; +z for a "
                 "Blender export that kept Blender's axes) or auto (found "
                 "from its neck; +y when it has none)");
    flags.String("target-front", &front,
                 "the axis the target's face looks along, or auto (found "
                 "from the face's side; +z when it has no neck)");
  }
  // The reading into `reading`; -1, or kExitUsage (said on stderr) for a
  // name the parsers do not know.
  int Resolve(nfdt::client::TargetReading* reading) const {
    absl::StatusOr<double> unit = nfdt::ParseUnits(name);
    if (!unit.ok()) {
      std::cerr << "nfdt-client: --target-units: " << unit.status().message()
                << "\n";
      return kExitUsage;
    }
    reading->unit_mm = *unit;
    for (auto [flag, value, out] :
         {std::tuple{"--target-up", &up, &reading->up},
          std::tuple{"--target-front", &front, &reading->front}}) {
      absl::StatusOr<Eigen::RowVector3d> d = nfdt::ParseDirection(*value);
      if (!d.ok()) {
        std::cerr << "nfdt-client: " << flag << ": " << d.status().message()
                  << "\n";
        return kExitUsage;
      }
      *out = *d;
    }
    return -1;
  }
};

int Register(const std::vector<std::string>& args) {
  nfdt::FlagSet flags("nfdt-client register",
                      "Registers a target neutral; prints its id.");
  Common common;
  TargetUnits units;
  std::string target;
  common.Declare(flags);
  flags.String("target", &target, "target neutral mesh", true);
  units.Declare(flags);
  if (int rc = ParseFlags(flags, args); rc >= 0) return rc;
  nfdt::client::TargetReading reading;
  if (int rc = units.Resolve(&reading); rc >= 0) return rc;
  auto neutral = nfdt::ReadMesh(target);
  if (!neutral.ok()) return Fail(neutral.status());
  auto client = common.Connect();
  if (!client.ok()) return Fail(client.status());
  std::string registration;
  auto id = (*client)->RegisterTarget(*neutral, reading, &registration);
  if (!id.ok()) return Fail(id.status());
  std::cout << *id << "\n";
  if (!registration.empty())
    std::cerr << target << ": " << registration << "\n";
  return kExitOk;
}

absl::Status ParseRange(const std::string& text, int64_t* a, int64_t* b) {
  std::vector<std::string> parts = absl::StrSplit(text, '-');
  if (parts.size() != 2 || !absl::SimpleAtoi(parts[0], a) ||
      !absl::SimpleAtoi(parts[1], b) || *a < 0 || *b < *a) {
    return absl::InvalidArgumentError(
        absl::StrCat("--range '", text, "': expected A-B with 0 <= A <= B"));
  }
  return absl::OkStatus();
}

int RetargetCmd(const std::vector<std::string>& args) {
  nfdt::FlagSet flags(
      "nfdt-client retarget",
      "Retargets a template animation onto a target: frame i of --frames "
      "(0-based) is written to OUT/frame_<i, 6 digits>.<format>, atomically.");
  Common common;
  TargetUnits units;
  std::string target, frames_input, out, range, format = "obj", label,
                                                template_path;
  bool resume = false, quiet = false, map_template = false;
  int streams = 1;
  common.Declare(flags);
  flags.String("target", &target, "target neutral mesh", true);
  flags.String("template", &template_path,
               "the template neutral (rig or mesh) the frames were authored "
               "against, checked against the server model's (default: a "
               ".glb frames file's own neutral)");
  flags.Bool("map-template", &map_template,
             "frames authored against another neutral of the model's "
             "topology: move them onto the model's template (frame - given "
             "neutral + model neutral) instead of refusing");
  units.Declare(flags);
  flags.String("frames", &frames_input,
               "template frames: folder of OBJ/PLY, printf pattern, .pc2 or "
               "a GLB rig with animation",
               true);
  flags.String("out", &out, "output folder", true);
  flags.String("range", &range, "frames A-B only (inclusive, 0-based)");
  flags.Bool("resume", &resume, "skip frames already written in --out");
  flags.String("format", &format, "output mesh format: obj or ply");
  flags.Int("streams", &streams,
            "contiguous chunks sent concurrently (spread over --server)");
  flags.String("label", &label, "job label shown in the server log");
  flags.Bool("quiet", &quiet, "no progress line");
  if (int rc = ParseFlags(flags, args); rc >= 0) return rc;
  int64_t first = 0, last = -1;
  if (!range.empty()) {
    absl::Status s = ParseRange(range, &first, &last);
    if (!s.ok()) {
      std::cerr << "nfdt-client: " << s.message() << "\n";
      return kExitUsage;
    }
  }
  nfdt::client::TargetReading reading;
  if (int rc = units.Resolve(&reading); rc >= 0) return rc;
  auto neutral = nfdt::ReadMesh(target);
  if (!neutral.ok()) return Fail(neutral.status());
  auto frames = nfdt::ReadFrames(frames_input);
  if (!frames.ok()) return Fail(frames.status());
  if (absl::Status s = nfdt::MakeDirectories(out); !s.ok()) return Fail(s);
  const int64_t count = static_cast<int64_t>(frames->size());
  if (range.empty()) last = count - 1;
  if (last >= count) {
    return Fail(absl::InvalidArgumentError(absl::StrCat(
        "--range ", range, ": ", frames_input, " has ", count, " frames")));
  }
  auto output_path = [&](int64_t i) {
    return absl::StrFormat("%s/frame_%06d.%s", out, i, format);
  };
  nfdt::client::RetargetJob job;
  job.target_neutral = *neutral;
  job.target_reading = reading;
  int64_t skipped = 0;
  for (int64_t i = first; i <= last; ++i) {
    if (resume && nfdt::FileExists(output_path(i))) {
      ++skipped;
      continue;
    }
    job.indices.push_back(i);
  }
  job.frame = [&](int64_t i) -> absl::StatusOr<nfdt::Positions> {
    return (*frames)[i];
  };
  job.sink = [&](int64_t i, const nfdt::Positions& d) -> absl::Status {
    nfdt::Mesh mesh = *neutral;
    mesh.positions += d;
    return nfdt::WriteMesh(output_path(i), mesh);
  };
  job.streams = streams;
  job.label = label.empty() ? absl::StrCat(nfdt::FileStem(frames_input), " ",
                                           first, "-", last)
                            : label;
  if (!quiet) {
    // A terminal gets one rewritten line; a log (farm, CI) a line per 10%.
    const bool tty = isatty(fileno(stderr));
    auto last_percent = std::make_shared<long long>(-100);
    job.progress = [tty, last_percent](const nfdt::Progress& p) {
      const double fps = p.elapsed_s > 0 ? p.done / p.elapsed_s : 0;
      const std::string line =
          nfdt::FormatProgress(p) + absl::StrFormat("  %.1f fps", fps);
      if (tty) {
        std::cerr << "\r" << line << std::flush;
        return;
      }
      const long long percent = p.total > 0 ? 100 * p.done / p.total : 0;
      if (percent < *last_percent + 10 && p.done < p.total) return;
      *last_percent = percent;
      std::cerr << line << "\n" << std::flush;
    };
  }
  if (job.indices.empty()) {
    std::cout << "nothing to do: " << skipped << " frames already in " << out
              << "\n";
    return kExitOk;
  }
  auto client = common.Connect();
  if (!client.ok()) return Fail(client.status());
  if (template_path.empty() && nfdt::FileExtension(frames_input) == "glb")
    template_path = frames_input;
  if (!template_path.empty()) {
    absl::StatusOr<nfdt::Mesh> given = nfdt::ReadTemplateNeutral(template_path);
    if (!given.ok()) return Fail(given.status());
    auto info = (*client)->GetInfo(/*include_template_neutral=*/true);
    if (!info.ok()) return Fail(info.status());
    // The neutral comes back triangulated by Draco: the topology is the
    // hash GetInfo names, the positions are compared vertex by vertex.
    nfdt::Mesh own = info->template_neutral;
    absl::Status match;
    if (nfdt::TopologyHash(given->num_vertices(), given->faces) !=
        info->template_topology) {
      match = absl::FailedPreconditionError(
          absl::StrCat(template_path,
                       ": template neutral is not the topology of the "
                       "server's model's template (",
                       given->num_vertices(), " vertices, ",
                       info->template_vertices, " in the model's)"));
    } else {
      own.faces = given->faces;
      match = nfdt::CheckTemplateMatches(own, "the server's model", *given,
                                         template_path);
    }
    if (!match.ok()) {
      if (!map_template || own.num_vertices() != given->num_vertices())
        return Fail(match);
      auto mapped =
          nfdt::MapFramesToTemplate(*frames, given->positions, own.positions);
      if (!mapped.ok()) return Fail(mapped.status());
      *frames = *std::move(mapped);
    }
  }
  auto summary = (*client)->Retarget(job);
  if (!quiet && isatty(fileno(stderr))) std::cerr << "\n";
  if (!summary.ok()) return Fail(summary.status());
  std::string servers;
  for (const auto& [server, n] : summary->streams_per_server) {
    absl::StrAppend(&servers, " ", server, "=", n);
  }
  std::cout << absl::StrFormat(
                   "retargeted %d frames (%d skipped) in %.2fs, %.1f fps, "
                   "%d retries, %.0f B/frame sent, %.0f B/frame received, "
                   "streams:%s",
                   summary->frames, skipped, summary->seconds, summary->fps,
                   summary->retries,
                   summary->frames ? 1.0 * summary->bytes_sent / summary->frames
                                   : 0.0,
                   summary->frames
                       ? 1.0 * summary->bytes_received / summary->frames
                       : 0.0,
                   servers)
            << "\n";
  return kExitOk;
}

int TransferRigCmd(const std::vector<std::string>& args) {
  nfdt::FlagSet flags("nfdt-client transfer-rig",
                      "Transfers the model's template rig onto a target and "
                      "writes it (GLB with morph targets, or an OBJ folder).");
  Common common;
  TargetUnits units;
  std::string target, out;
  common.Declare(flags);
  flags.String("target", &target, "target neutral mesh", true);
  units.Declare(flags);
  flags.String("out", &out, "output rig (.glb, or a folder)", true);
  if (int rc = ParseFlags(flags, args); rc >= 0) return rc;
  nfdt::client::TargetReading reading;
  if (int rc = units.Resolve(&reading); rc >= 0) return rc;
  auto neutral = nfdt::ReadMesh(target);
  if (!neutral.ok()) return Fail(neutral.status());
  auto client = common.Connect();
  if (!client.ok()) return Fail(client.status());
  auto rig = (*client)->TransferRig(*neutral, reading);
  if (!rig.ok()) return Fail(rig.status());
  if (absl::Status s = nfdt::WriteRig(out, *rig); !s.ok()) return Fail(s);
  std::cout << "wrote " << rig->num_shapes() << " shapes to " << out << "\n";
  return kExitOk;
}

void Usage() {
  std::cout << "nfdt-client COMMAND [flags]   (COMMAND --help for its flags)\n"
               "  info          what the server runs\n"
               "  health        grpc.health.v1 check (for probes)\n"
               "  register      register a target neutral, print its id\n"
               "  retarget      retarget template frames onto a target\n"
               "  transfer-rig  transfer the template rig onto a target\n"
            << kExitCodes << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    Usage();
    return kExitUsage;
  }
  const std::string command = argv[1];
  std::vector<std::string> args(argv + 2, argv + argc);
  if (command == "info") return Info(args);
  if (command == "health") return HealthCmd(args);
  if (command == "register") return Register(args);
  if (command == "retarget") return RetargetCmd(args);
  if (command == "transfer-rig") return TransferRigCmd(args);
  if (command == "--help" || command == "help" || command == "-h") {
    Usage();
    return kExitOk;
  }
  std::cerr << "nfdt-client: unknown command '" << command << "'\n";
  Usage();
  return kExitUsage;
}
