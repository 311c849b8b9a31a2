// The model file: one self-checking binary container holding the network
// config, its weights, the template rig (neutral, faces and named shapes), the
// template's topology hash and provenance. Checkpoints use the same container
// with extra byte entries (optimizer state, epoch).
//
// Layout (little-endian): "NFDTMODL" | u32 format version | u64 payload bytes |
// payload | u64 FNV-1a hash of the payload. The payload is a sequence of
// entries: u8 kind (0 text, 1 float32, 2 float64, 3 int32, 4 bytes) | u32 name
// length | name | u32 rank | i64 dims[rank] | u64 data bytes | data. Reading
// checks the magic, the version, the payload size (a truncated file is
// refused), the checksum, every entry's size, and then the contents.
#ifndef NFDT_CORE_NN_MODEL_FILE_H_
#define NFDT_CORE_NN_MODEL_FILE_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"
#include "core/nn/identity_prior.h"
#include "core/nn/model_config.h"

namespace nfdt::nn {

inline constexpr uint32_t kModelFormatVersion = 1;
// ReadModelFile refuses a larger file before reading it (RESOURCE_EXHAUSTED).
// The default model is 5 MB; this holds a 1.7M-vertex template with 100
// shapes (24 bytes a vertex and shape).
inline constexpr int64_t kMaxModelFileBytes = int64_t{4} << 30;

// A named float32 tensor (a network parameter), values row-major.
struct WeightTensor {
  std::string name;
  std::vector<int64_t> shape;
  std::vector<float> values;
};

struct Provenance {
  std::string build;         // NFDT_BUILD_ID of the build that trained it
  std::string dataset_hash;  // hex content hash of the training dataset
  int epochs = 0;            // epochs trained
  long long train_samples = 0;
  double validation_error_mm = -1;  // mean per-vertex error, held-out subjects
  std::string notes;                // free text (recipe, command line)
};

struct ModelFile {
  ModelConfig config;
  Rig template_rig;                // neutral (with faces) + named shapes
  uint64_t template_topology = 0;  // TopologyHash of the template neutral
  Provenance provenance;
  std::vector<WeightTensor> weights;
  // config.identity_prior > 0 only: the closed-form part ahead of the
  // network, fitted for this template (entries "prior/...").
  IdentityPrior prior;
  std::map<std::string, std::string> extra;  // named byte blobs (checkpoints)
};

// Hex hash of the weights' names, shapes and values.
std::string WeightsId(const std::vector<WeightTensor>& weights);
// The model id: WeightsId, and with an identity prior its maps and
// components too (they are part of what the model computes).
std::string ModelId(const ModelFile& model);

std::string SerializeModelFile(const ModelFile& model);
// `source` names the file in error messages. Every size and count is checked
// against the bytes present before it is allocated for: a call allocates at
// most about three times bytes.size(), whatever the file declares.
absl::StatusOr<ModelFile> ParseModelFile(const std::string& bytes,
                                         const std::string& source);

// Writes atomically. INVALID_ARGUMENT when the rig or config is invalid or
// template_topology does not match the rig's neutral.
absl::Status WriteModelFile(const std::string& path, const ModelFile& model);
// Reads and checks a model file. expected_template_topology != 0 refuses a
// model trained for another template (FAILED_PRECONDITION, both hashes named).
// A truncated, corrupt or foreign file is DATA_LOSS / INVALID_ARGUMENT.
absl::StatusOr<ModelFile> ReadModelFile(
    const std::string& path, uint64_t expected_template_topology = 0);

}  // namespace nfdt::nn

#endif  // NFDT_CORE_NN_MODEL_FILE_H_
