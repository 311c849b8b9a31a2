#include "core/nn/learner.h"

#include <sstream>

#include "absl/strings/str_cat.h"
#include "core/base/host_memory.h"
#include "core/base/status_macros.h"
#include "core/nn/features.h"
#include "core/nn/shape_transformer.h"
#include "core/nn/torch_support.h"

namespace nfdt::nn {

absl::Status Batch::Validate() const {
  const size_t n = static_cast<size_t>(samples) * vertices;
  if (samples < 1 || vertices < 1)
    return absl::InvalidArgumentError(
        "batch: needs at least one sample and vertex");
  if (template_features.size() != n * kFeatureChannels ||
      target_features.size() != n * kFeatureChannels ||
      target_displacement.size() != n * 3)
    return absl::InvalidArgumentError(
        absl::StrCat("batch: arrays do not match ", samples, " samples of ",
                     vertices, " vertices"));
  if (!prior_displacement.empty() && prior_displacement.size() != n * 3)
    return absl::InvalidArgumentError(absl::StrCat(
        "batch: prior_displacement has ", prior_displacement.size(),
        " values for ", samples, " samples of ", vertices, " vertices"));
  if (!template_vertex.empty() && template_vertex.size() != n)
    return absl::InvalidArgumentError(absl::StrCat(
        "batch: template_vertex has ", template_vertex.size(), " entries for ",
        samples, " samples of ", vertices, " vertices"));
  return absl::OkStatus();
}

absl::Status LearnerOptions::Validate() const {
  NFDT_RETURN_IF_ERROR(config.Validate());
  if (threads < 0)
    return absl::InvalidArgumentError("learner: threads must be >= 0");
  if (weight_decay < 0)
    return absl::InvalidArgumentError("learner: weight_decay must be >= 0");
  if (!(weight_average_decay >= 0 && weight_average_decay < 1))
    return absl::InvalidArgumentError(
        "learner: weight_average_decay must be in [0, 1)");
  return absl::OkStatus();
}

namespace {

class TorchLearner : public Learner {
 public:
  TorchLearner(const LearnerOptions& options, torch::Device device)
      : options_(options),
        device_(device),
        net_((torch::manual_seed(options.seed),
              ShapeTransformer(options.config))) {
    net_->to(device_);
    if (options.weight_average_decay > 0) {
      average_ = ShapeTransformer(options.config);
      average_->to(device_);
      AverageInto(*net_, *average_, 0.0);
    }
    optimizer_ = std::make_unique<torch::optim::Adam>(
        net_->parameters(),
        torch::optim::AdamOptions(1e-3).weight_decay(options.weight_decay));
  }

  absl::StatusOr<double> Step(const Batch& batch,
                              double learning_rate) override {
    NFDT_RETURN_IF_ERROR(CheckBatch(batch));
    double loss_value = 0;
    NFDT_RETURN_IF_ERROR(CatchTorch("training step", [&] {
      for (auto& group : optimizer_->param_groups()) {
        static_cast<torch::optim::AdamOptions&>(group.options())
            .lr(learning_rate);
      }
      net_->train();
      auto [tmpl, tgt, truth] = ToTensors(batch);
      optimizer_->zero_grad();
      torch::Tensor loss = torch::mse_loss(
          net_->forward(tmpl, tgt, VertexCodes(net_, batch), Prior(batch)),
          truth);
      loss.backward();
      optimizer_->step();
      loss_value = loss.item<double>();
      if (average_) {
        const double t = static_cast<double>(average_steps_++);
        AverageInto(
            *net_, *average_,
            std::min(options_.weight_average_decay, (1 + t) / (10 + t)));
      }
    }));
    if (!std::isfinite(loss_value))
      return absl::InternalError("training diverged: the loss is not finite");
    return loss_value;
  }

  absl::StatusOr<double> MeanErrorMm(const Batch& batch) override {
    NFDT_RETURN_IF_ERROR(CheckBatch(batch));
    double error = 0;
    NFDT_RETURN_IF_ERROR(CatchTorch("validation", [&] {
      torch::NoGradGuard no_grad;
      ShapeTransformer& net = average_ ? average_ : net_;
      net->eval();
      auto [tmpl, tgt, truth] = ToTensors(batch);
      torch::Tensor diff =
          net->forward(tmpl, tgt, VertexCodes(net, batch), Prior(batch)) -
          truth;
      error = diff.norm(2, {-1}).mean().item<double>() *
              options_.config.displacement_scale_mm;
    }));
    return error;
  }

  std::vector<WeightTensor> Weights() const override {
    return ModuleWeights(*net_);
  }

  absl::Status SetWeights(const std::vector<WeightTensor>& weights) override {
    return SetModuleWeights(*net_, weights);
  }

  absl::StatusOr<std::string> OptimizerState() const override {
    std::ostringstream out;
    NFDT_RETURN_IF_ERROR(CatchTorch("saving optimizer state", [&] {
      torch::serialize::OutputArchive archive;
      optimizer_->save(archive);
      archive.save_to(out);
    }));
    return out.str();
  }

  absl::Status SetOptimizerState(const std::string& state) override {
    return CatchTorch("loading optimizer state", [&] {
      std::istringstream in(state);
      torch::serialize::InputArchive archive;
      archive.load_from(in, device_);
      optimizer_->load(archive);
    });
  }

  std::vector<WeightTensor> AveragedWeights() const override {
    return ModuleWeights(average_ ? *average_ : *net_);
  }

  absl::StatusOr<std::string> AverageState() const override {
    if (!average_) return std::string();
    std::ostringstream out;
    NFDT_RETURN_IF_ERROR(CatchTorch("saving the weight average", [&] {
      torch::serialize::OutputArchive archive;
      average_->save(archive);
      archive.write("average_steps",
                    torch::tensor(static_cast<int64_t>(average_steps_)));
      archive.save_to(out);
    }));
    return out.str();
  }

  absl::Status SetAverageState(const std::string& state) override {
    if (!average_) {
      if (state.empty()) return absl::OkStatus();
      return absl::FailedPreconditionError(
          "weight average: the state holds an average, this learner keeps "
          "none (weight_average_decay 0)");
    }
    if (state.empty())
      return absl::FailedPreconditionError(
          "weight average: no averaged weights in the state (written "
          "without weight averaging?)");
    return CatchTorch("loading the weight average", [&] {
      std::istringstream in(state);
      torch::serialize::InputArchive archive;
      archive.load_from(in, device_);
      average_->load(archive);
      torch::Tensor steps;
      archive.read("average_steps", steps);
      average_steps_ = steps.item<int64_t>();
    });
  }

  int64_t num_parameters() const override {
    int64_t n = 0;
    for (const auto& p : net_->parameters()) n += p.numel();
    return n;
  }
  const ModelConfig& config() const override { return options_.config; }

 private:
  absl::Status CheckBatch(const Batch& batch) const {
    NFDT_RETURN_IF_ERROR(batch.Validate());
    if (options_.config.identity_prior > 0 && batch.prior_displacement.empty())
      return absl::InvalidArgumentError(
          "batch: the model has an identity prior; prior_displacement is "
          "empty");
    const int64_t codes = options_.config.vertex_codes;
    if (codes == 0) return absl::OkStatus();
    if (batch.template_vertex.empty())
      return absl::InvalidArgumentError(
          "batch: the model has vertex codes; template_vertex is empty");
    for (int64_t v : batch.template_vertex)
      if (v < 0 || v >= codes)
        return absl::InvalidArgumentError(
            absl::StrCat("batch: template_vertex ", v, " is outside the ",
                         codes, " template vertices"));
    return absl::OkStatus();
  }

  // average <- decay * average + (1 - decay) * live, parameter by parameter
  // (decay 0 copies).
  static void AverageInto(ShapeTransformerImpl& live,
                          ShapeTransformerImpl& average, double decay) {
    torch::NoGradGuard no_grad;
    auto from = live.parameters(), to = average.parameters();
    for (size_t i = 0; i < from.size(); ++i)
      to[i].mul_(decay).add_(from[i], 1 - decay);
  }

  // [B, N, D] vertex codes of the batch's tokens (undefined without them).
  torch::Tensor VertexCodes(ShapeTransformer& net, const Batch& b) {
    if (options_.config.vertex_codes == 0) return {};
    torch::Tensor index =
        torch::from_blob(const_cast<int64_t*>(b.template_vertex.data()),
                         {b.samples, b.vertices, 1}, torch::kInt64)
            .to(device_);
    return net->VertexCodes(index, torch::ones({b.samples, b.vertices, 1},
                                               torch::TensorOptions(device_)));
  }

  // [B, N, 3] prior displacements (undefined without an identity prior).
  torch::Tensor Prior(const Batch& b) {
    if (options_.config.identity_prior == 0) return {};
    return torch::from_blob(const_cast<float*>(b.prior_displacement.data()),
                            {b.samples, b.vertices, 3}, torch::kFloat32)
        .to(device_);
  }

  std::tuple<torch::Tensor, torch::Tensor, torch::Tensor> ToTensors(
      const Batch& b) const {
    auto make = [&](const std::vector<float>& v, int64_t channels) {
      return torch::from_blob(const_cast<float*>(v.data()),
                              {b.samples, b.vertices, channels},
                              torch::kFloat32)
          .to(device_);
    };
    torch::Tensor t = make(b.template_features, kFeatureChannels);
    torch::Tensor s = make(b.target_features, kFeatureChannels);
    torch::Tensor d = make(b.target_displacement, 3);
    return {t, s, d};
  }

  LearnerOptions options_;
  torch::Device device_;
  ShapeTransformer net_;
  ShapeTransformer average_{nullptr};  // weight_average_decay > 0 only
  int64_t average_steps_ = 0;
  std::unique_ptr<torch::optim::Adam> optimizer_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<Learner>> Learner::Create(
    const LearnerOptions& options) {
  NFDT_RETURN_IF_ERROR(options.Validate());
  NFDT_ASSIGN_OR_RETURN(torch::Device device, ParseDevice(options.device));
  SetTorchThreads(options.threads);
  KeepFreedMemoryInProcess();
  std::unique_ptr<Learner> learner;
  NFDT_RETURN_IF_ERROR(CatchTorch("creating the network", [&] {
    learner = std::make_unique<TorchLearner>(options, device);
  }));
  return learner;
}

}  // namespace nfdt::nn
