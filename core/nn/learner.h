// One network under training: the LibTorch side of the trainer (forward,
// L2 loss, Adam step, validation error, weights and optimizer state in and
// out), behind a LibTorch-free interface so training/ never includes LibTorch.
#ifndef NFDT_CORE_NN_LEARNER_H_
#define NFDT_CORE_NN_LEARNER_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/nn/model_config.h"
#include "core/nn/model_file.h"

namespace nfdt::nn {

// A batch of `samples` samples of `vertices` vertices each (the same vertex
// subset size for all), row-major float arrays built with features.h:
//   template_features  samples * vertices * 6
//   target_features    samples * vertices * 6
//   target_displacement samples * vertices * 3, (S_P - S0) / ds (normalised)
//   template_vertex    samples * vertices, each token's template vertex
//                      (needed with ModelConfig::vertex_codes, else empty)
//   prior_displacement samples * vertices * 3, the identity prior's
//                      displacement / ds (needed with ModelConfig::
//                      identity_prior, else empty)
struct Batch {
  int samples = 0;
  int vertices = 0;
  std::vector<float> template_features;
  std::vector<float> target_features;
  std::vector<float> target_displacement;
  std::vector<int64_t> template_vertex;
  std::vector<float> prior_displacement;

  absl::Status Validate() const;
};

struct LearnerOptions {
  ModelConfig config;
  std::string device = "cpu";  // "cpu", "cuda", "cuda:N"
  int threads = 0;             // CPU intra-op threads (0: LibTorch's default)
  uint64_t seed = 1;           // weight initialisation
  double weight_decay = 0;     // Adam's L2 penalty
  // > 0: an exponential moving average of the weights after every step
  // (Polyak averaging), with this decay per step (0.999: about the last 1000
  // steps; the first steps' decay is capped at (1 + t) / (10 + t) so the
  // average does not remember the initialisation). MeanErrorMm evaluates the
  // averaged network and AveragedWeights() returns it: what a model file
  // should hold. SGD with small batches leaves the last weights noisy (the
  // held-out error moves a few per cent from one epoch to the next at the
  // schedule's end); their average is not. 0: off.
  double weight_average_decay = 0;

  absl::Status Validate() const;
};

class Learner {
 public:
  // Builds a freshly initialised network (deterministic for the seed) and its
  // Adam optimizer. UNAVAILABLE when the device is not present.
  static absl::StatusOr<std::unique_ptr<Learner>> Create(
      const LearnerOptions& options);
  virtual ~Learner() = default;

  // One Adam step on the mean squared error of the normalised displacement
  // (the L2 loss on the predicted deformed target, S0 + displacement).
  // Returns the loss before the step.
  virtual absl::StatusOr<double> Step(const Batch& batch,
                                      double learning_rate) = 0;
  // Mean per-vertex Euclidean error of the prediction, millimetres (no step).
  virtual absl::StatusOr<double> MeanErrorMm(const Batch& batch) = 0;

  // The live parameters by name (checkpoints; the model file takes
  // AveragedWeights()) and back; SetWeights refuses a missing, unknown or
  // mis-shaped tensor, naming it.
  virtual std::vector<WeightTensor> Weights() const = 0;
  virtual absl::Status SetWeights(const std::vector<WeightTensor>& weights) = 0;
  // Adam's moments, serialised (for checkpoints).
  virtual absl::StatusOr<std::string> OptimizerState() const = 0;
  virtual absl::Status SetOptimizerState(const std::string& state) = 0;
  // The averaged weights (LearnerOptions::weight_average_decay; the live
  // weights when averaging is off), and the average with its step count
  // serialised for checkpoints (empty when off).
  virtual std::vector<WeightTensor> AveragedWeights() const = 0;
  virtual absl::StatusOr<std::string> AverageState() const = 0;
  virtual absl::Status SetAverageState(const std::string& state) = 0;

  virtual int64_t num_parameters() const = 0;
  virtual const ModelConfig& config() const = 0;
};

}  // namespace nfdt::nn

#endif  // NFDT_CORE_NN_LEARNER_H_
