// Child processes for the integration tests: the real nfdt-server and
// nfdt-client binaries, with stdout/stderr captured to files.
#ifndef NFDT_TESTS_SERVICE_PROCESS_H_
#define NFDT_TESTS_SERVICE_PROCESS_H_

#include <sys/types.h>

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace nfdt::testing {

std::string ServerBinary();  // build/server/nfdt-server
std::string ClientBinary();  // build/client/nfdt-client

class Process {
 public:
  // Starts argv[0] with argv; `env` entries are added to the environment
  // (an empty value removes the variable). `address_space_bytes` > 0 caps
  // the child's virtual memory (RLIMIT_AS), so an allocation beyond it fails
  // at once instead of paging the test machine (not in sanitized builds,
  // tests/testing/sanitizers.h).
  static absl::StatusOr<Process> Start(
      const std::vector<std::string>& argv, const std::string& stdout_path,
      const std::string& stderr_path,
      const std::map<std::string, std::string>& env = {},
      long long address_space_bytes = 0);
  Process() = default;

  void Signal(int signal) const;
  // Exit code, or 128 + signal when killed. Blocks.
  int Wait();
  bool Exited();  // non-blocking
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  int status_ = -1;
  bool done_ = false;
};

// Runs to completion; returns the exit code, fills stdout/stderr text.
int RunProcess(const std::vector<std::string>& argv, std::string* out,
               std::string* err,
               const std::map<std::string, std::string>& env = {});

// A running nfdt-server on 127.0.0.1: started with --listen 127.0.0.1:PORT
// (0: a free one, read back from its stdout) and waited on until healthy.
class ServerProcess {
 public:
  absl::Status Start(const std::string& model, const std::string& log_dir,
                     const std::vector<std::string>& extra_flags = {},
                     int port = 0,
                     const std::map<std::string, std::string>& env = {});
  ~ServerProcess();
  // RLIMIT_AS of the next Start (0: none).
  void set_address_space_limit(long long bytes) { address_space_ = bytes; }
  // Resident memory of the running server (VmRSS), bytes; -1 when unknown.
  long long ResidentBytes() const;
  // Its peak resident memory so far (VmHWM), bytes; -1 when unknown.
  long long PeakResidentBytes() const;
  pid_t pid() const { return process_.pid(); }
  bool Exited() { return process_.Exited(); }
  // Polls grpc.health.v1 through nfdt-client until SERVING.
  absl::Status WaitServing(const std::vector<std::string>& client_flags = {});
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  // The port of --metrics-listen 127.0.0.1:0, from its stdout; 0: none.
  int MetricsPort() const;
  int port() const { return port_; }
  void Kill(int signal);
  int Wait() { return process_.Wait(); }
  std::string Log() const;  // its stderr so far

 private:
  // A "Vm...:" field of /proc/PID/status, bytes; -1 when absent.
  long long StatusBytes(const std::string& field) const;

  Process process_;
  bool running_ = false;
  int port_ = 0;
  long long address_space_ = 0;
  std::string stdout_path_, stderr_path_;
};

}  // namespace nfdt::testing

#endif  // NFDT_TESTS_SERVICE_PROCESS_H_
