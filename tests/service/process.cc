#include "tests/service/process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/base/files.h"
#include "tests/testing/sanitizers.h"

namespace nfdt::testing {

std::string ServerBinary() {
  return std::string(NFDT_BINARY_DIR) + "/server/nfdt-server";
}
std::string ClientBinary() {
  return std::string(NFDT_BINARY_DIR) + "/client/nfdt-client";
}

absl::StatusOr<Process> Process::Start(
    const std::vector<std::string>& argv, const std::string& stdout_path,
    const std::string& stderr_path,
    const std::map<std::string, std::string>& env,
    long long address_space_bytes) {
  const pid_t pid = fork();
  if (pid < 0) return absl::InternalError("fork failed");
  if (pid == 0) {
    const int out =
        open(stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int err =
        open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    // A sanitized process reserves terabytes for its shadow: no cap there.
    if (address_space_bytes > 0 && !kSanitized) {
      const rlimit limit = {static_cast<rlim_t>(address_space_bytes),
                            static_cast<rlim_t>(address_space_bytes)};
      setrlimit(RLIMIT_AS, &limit);
    }
    if (out >= 0) dup2(out, 1);
    if (err >= 0) dup2(err, 2);
    for (const auto& [name, value] : env) {
      if (value.empty()) {
        unsetenv(name.c_str());
      } else {
        setenv(name.c_str(), value.c_str(), 1);
      }
    }
    std::vector<char*> args;
    for (const std::string& a : argv)
      args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  Process p;
  p.pid_ = pid;
  return p;
}

void Process::Signal(int signal) const {
  if (pid_ > 0 && !done_) kill(pid_, signal);
}

int Process::Wait() {
  if (!done_ && pid_ > 0) {
    waitpid(pid_, &status_, 0);
    done_ = true;
  }
  if (WIFEXITED(status_)) return WEXITSTATUS(status_);
  if (WIFSIGNALED(status_)) return 128 + WTERMSIG(status_);
  return -1;
}

bool Process::Exited() {
  if (done_) return true;
  if (pid_ > 0 && waitpid(pid_, &status_, WNOHANG) == pid_) done_ = true;
  return done_;
}

int RunProcess(const std::vector<std::string>& argv, std::string* out,
               std::string* err,
               const std::map<std::string, std::string>& env) {
  static int counter = 0;
  const char* tmp = std::getenv("TMPDIR");
  const std::string base = absl::StrCat(tmp != nullptr ? tmp : "/tmp",
                                        "/nfdt_run_", getpid(), "_", counter++);
  absl::StatusOr<Process> p =
      Process::Start(argv, base + ".out", base + ".err", env);
  if (!p.ok()) return -1;
  const int rc = p->Wait();
  if (out) *out = ReadFileToString(base + ".out").value_or("");
  if (err) *err = ReadFileToString(base + ".err").value_or("");
  return rc;
}

absl::Status ServerProcess::Start(
    const std::string& model, const std::string& log_dir,
    const std::vector<std::string>& extra_flags, int port,
    const std::map<std::string, std::string>& env) {
  static int counter = 0;
  const std::string base =
      absl::StrCat(log_dir, "/server_", getpid(), "_", counter++);
  stdout_path_ = base + ".out";
  stderr_path_ = base + ".err";
  std::vector<std::string> argv = {ServerBinary(),
                                   "--model",
                                   model,
                                   "--listen",
                                   absl::StrCat("127.0.0.1:", port),
                                   "--threads",
                                   "1"};
  argv.insert(argv.end(), extra_flags.begin(), extra_flags.end());
  absl::StatusOr<Process> p =
      Process::Start(argv, stdout_path_, stderr_path_, env, address_space_);
  if (!p.ok()) return p.status();
  process_ = *p;
  running_ = true;
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    const std::string out = ReadFileToString(stdout_path_).value_or("");
    const size_t at = out.find("listening on 127.0.0.1:");
    if (at != std::string::npos && out.find('\n', at) != std::string::npos) {
      port_ = std::atoi(out.c_str() + at + 23);
      return absl::OkStatus();
    }
    if (process_.Exited()) {
      running_ = false;
      return absl::InternalError(absl::StrCat("nfdt-server exited with ",
                                              process_.Wait(), ": ", Log()));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return absl::DeadlineExceededError("nfdt-server did not print its port");
}

absl::Status ServerProcess::WaitServing(
    const std::vector<std::string>& client_flags) {
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::seconds(60);
  std::vector<std::string> argv = {ClientBinary(), "health", "--server",
                                   address()};
  argv.insert(argv.end(), client_flags.begin(), client_flags.end());
  while (std::chrono::steady_clock::now() < deadline) {
    if (RunProcess(argv, nullptr, nullptr) == 0) return absl::OkStatus();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return absl::DeadlineExceededError(
      absl::StrCat("nfdt-server not serving: ", Log()));
}

void ServerProcess::Kill(int signal) {
  if (running_) process_.Signal(signal);
}

int ServerProcess::MetricsPort() const {
  const std::string out = ReadFileToString(stdout_path_).value_or("");
  const size_t at = out.find("metrics on 127.0.0.1:");
  return at == std::string::npos ? 0 : std::atoi(out.c_str() + at + 21);
}

long long ServerProcess::StatusBytes(const std::string& field) const {
  // procfs files report no size: read them as a stream.
  std::ifstream in(absl::StrCat("/proc/", process_.pid(), "/status"));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field, 0) == 0) {
      return std::atoll(line.c_str() + field.size()) * 1024;
    }
  }
  return -1;
}

long long ServerProcess::ResidentBytes() const { return StatusBytes("VmRSS:"); }

long long ServerProcess::PeakResidentBytes() const {
  return StatusBytes("VmHWM:");
}

std::string ServerProcess::Log() const {
  return ReadFileToString(stderr_path_).value_or("");
}

ServerProcess::~ServerProcess() {
  if (running_ && !process_.Exited()) {
    process_.Signal(SIGKILL);
    process_.Wait();
  }
}

}  // namespace nfdt::testing
