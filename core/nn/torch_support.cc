#include "core/nn/torch_support.h"

#include <cstring>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/base/parallel.h"

namespace nfdt::nn {

void SetTorchThreads(int threads) {
  torch::set_num_threads(threads > 0 ? threads : ThreadBudget());
}

absl::StatusOr<torch::Device> ParseDevice(const std::string& device) {
  if (device == "cpu") return torch::Device(torch::kCPU);
  if (device.rfind("cuda", 0) == 0) {
    if (!torch::cuda::is_available())
      return absl::UnavailableError(
          absl::StrCat("device '", device,
                       "': this LibTorch build has no CUDA or no GPU "
                       "is visible"));
    try {
      torch::Device d(device);
      if (d.has_index() &&
          d.index() >= static_cast<int>(torch::cuda::device_count()))
        return absl::UnavailableError(
            absl::StrCat("device '", device, "': only ",
                         torch::cuda::device_count(), " GPUs"));
      return d;
    } catch (const std::exception& e) {
      return absl::InvalidArgumentError(
          absl::StrCat("device '", device, "': ", e.what()));
    }
  }
  return absl::InvalidArgumentError(
      absl::StrCat("device '", device, "': expected cpu, cuda or cuda:N"));
}

std::vector<WeightTensor> ModuleWeights(const torch::nn::Module& module) {
  std::vector<WeightTensor> out;
  for (const auto& item : module.named_parameters(/*recurse=*/true)) {
    torch::Tensor t =
        item.value().detach().to(torch::kCPU, torch::kFloat32).contiguous();
    WeightTensor w;
    w.name = item.key();
    w.shape = t.sizes().vec();
    w.values.assign(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
    out.push_back(std::move(w));
  }
  return out;
}

absl::Status SetModuleWeights(torch::nn::Module& module,
                              const std::vector<WeightTensor>& weights) {
  std::map<std::string, const WeightTensor*> by_name;
  for (const WeightTensor& w : weights) by_name[w.name] = &w;
  auto params = module.named_parameters(/*recurse=*/true);
  std::vector<std::string> missing;
  for (const auto& item : params) {
    auto it = by_name.find(item.key());
    if (it == by_name.end()) {
      missing.push_back(item.key());
      continue;
    }
    const WeightTensor& w = *it->second;
    if (w.shape != item.value().sizes().vec())
      return absl::InvalidArgumentError(
          absl::StrCat("weight '", w.name, "' has shape [",
                       absl::StrJoin(w.shape, ","), "], the network needs [",
                       absl::StrJoin(item.value().sizes().vec(), ","), "]"));
    by_name.erase(it);
  }
  if (!missing.empty())
    return absl::InvalidArgumentError(
        absl::StrCat("weights missing: ", absl::StrJoin(missing, ", ")));
  if (!by_name.empty())
    return absl::InvalidArgumentError(
        absl::StrCat("unknown weight '", by_name.begin()->first, "'"));
  std::map<std::string, const WeightTensor*> all;
  for (const WeightTensor& w : weights) all[w.name] = &w;
  torch::NoGradGuard no_grad;
  for (auto& item : params) {
    const WeightTensor& w = *all[item.key()];
    torch::Tensor src = torch::from_blob(const_cast<float*>(w.values.data()),
                                         w.shape, torch::kFloat32);
    item.value().copy_(src);
  }
  return absl::OkStatus();
}

}  // namespace nfdt::nn
