// LibTorch helpers shared by the learner and the engine (core/nn internal).
#ifndef NFDT_CORE_NN_TORCH_SUPPORT_H_
#define NFDT_CORE_NN_TORCH_SUPPORT_H_

#include <torch/torch.h>

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/nn/model_file.h"

namespace nfdt::nn {

// "cpu", "cuda", "cuda:1" -> a device that exists here; UNAVAILABLE for CUDA
// without a GPU, INVALID_ARGUMENT for anything else.
absl::StatusOr<torch::Device> ParseDevice(const std::string& device);

// Sets LibTorch's intra-op CPU threads: `threads`, or the process's thread
// budget (core/base/parallel.h; every hardware thread unless a command's
// --threads set it) for 0 (LibTorch's own default may be 1: Debian's build
// starts with one thread whatever the machine has). Process-wide.
void SetTorchThreads(int threads);

std::vector<WeightTensor> ModuleWeights(const torch::nn::Module& module);
// Copies every named parameter; refuses missing, extra or mis-shaped tensors.
absl::Status SetModuleWeights(torch::nn::Module& module,
                              const std::vector<WeightTensor>& weights);

// Runs `body`, turning a LibTorch exception into INTERNAL with `what` prefixed.
template <typename Fn>
absl::Status CatchTorch(const std::string& what, Fn&& body) {
  try {
    body();
  } catch (const std::exception& e) {
    return absl::InternalError(what + ": " + e.what());
  }
  return absl::OkStatus();
}

}  // namespace nfdt::nn

#endif  // NFDT_CORE_NN_TORCH_SUPPORT_H_
