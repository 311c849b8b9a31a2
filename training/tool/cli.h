// Shared helpers for the nfdt subcommands: flag parsing with the standard
// exit codes, and printing a failed Status.
#ifndef NFDT_TRAINING_TOOL_CLI_H_
#define NFDT_TRAINING_TOOL_CLI_H_

#include <unistd.h>

#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/base/flags.h"
#include "core/base/parallel.h"
#include "core/base/progress.h"
#include "training/tool/command.h"

namespace nfdt::tool {

// Parses args into `flags`. Returns -1 to continue, or the exit code to return
// right away (0 after --help, kExitUsage after an error, printed to stderr).
inline int ParseOrExit(FlagSet& flags, const std::vector<std::string>& args) {
  absl::Status s = flags.Parse(args);
  if (!s.ok()) {
    std::fprintf(stderr, "error: %s\n", std::string(s.message()).c_str());
    return kExitUsage;
  }
  if (flags.help_requested()) {
    std::fputs(flags.Usage().c_str(), stdout);
    return kExitOk;
  }
  return -1;
}

// Prints "error: <message>" and returns the exit code for a failed status.
inline int Fail(const absl::Status& s) {
  std::fprintf(stderr, "error: %s\n", std::string(s.message()).c_str());
  return s.code() == absl::StatusCode::kInvalidArgument &&
                 std::string(s.message()).rfind("--", 0) == 0
             ? kExitUsage
             : kExitFailure;
}

// Options built from the flags that fail their own Validate(): a flag's value
// is wrong, so the usage exit code, and a pointer to the flags (the message
// names the option field, e.g. "batch_size" for --batch).
inline int FailFlags(const absl::Status& s, const std::string& command) {
  std::fprintf(stderr, "error: %s (see nfdt %s --help)\n",
               std::string(s.message()).c_str(), command.c_str());
  return kExitUsage;
}

// The --threads flag of the commands that run the methods (eval, render):
// the process's thread budget (core/base/parallel.h), so a job beside a
// training on a shared machine takes only its share. 0: all cores.
inline void AddThreadsFlag(FlagSet& flags, int* threads) {
  flags.Int("threads", threads,
            "CPU threads for every method (0: all cores); keeps a job "
            "beside a training from slowing both");
}
inline absl::Status ApplyThreadsFlag(int threads) {
  if (threads < 0 || threads > 1024)
    return absl::InvalidArgumentError("--threads: must be in [0, 1024]");
  SetThreadBudget(threads);
  return absl::OkStatus();
}

// A progress callback for stderr. On a terminal it rewrites one line; in a
// log (farm job, CI) it prints a plain line at most every 10% or 30 s, so logs
// stay readable.
inline ProgressCallback TerminalProgress() {
  const bool tty = isatty(fileno(stderr));
  auto last_time = std::make_shared<double>(-1e9);
  auto last_percent = std::make_shared<long long>(-100);
  return [tty, last_time, last_percent](const Progress& p) {
    const bool finished = p.total > 0 && p.done >= p.total;
    if (tty) {
      std::fprintf(stderr, "\r%s\033[K", FormatProgress(p).c_str());
      if (finished) std::fputc('\n', stderr);
    } else {
      const long long percent = p.total > 0 ? 100 * p.done / p.total : 0;
      if (!finished && percent < *last_percent + 10 &&
          p.elapsed_s < *last_time + 30) {
        return;
      }
      *last_percent = percent;
      *last_time = p.elapsed_s;
      std::fprintf(stderr, "%s\n", FormatProgress(p).c_str());
    }
    std::fflush(stderr);
  };
}

}  // namespace nfdt::tool

#endif  // NFDT_TRAINING_TOOL_CLI_H_
