// .nfdt model files from memory (nn::ParseModelFile, what the server and the
// tools load). The first byte picks the input: even, the rest is a whole
// file; odd, the rest is a payload, given the header and checksum a writer
// would put around it, so mutations reach the entries behind the checksum.
// Properties of a parsed model: its rig validates and matches its topology
// hash, every weight holds its shape, a prior validates, and writing it out
// reads back to the same bytes.
#include <cstring>
#include <string>

#include "core/base/hash.h"
#include "core/nn/model_file.h"
#include "fuzz/fuzz_target.h"

namespace {

std::string WithHeader(const std::string& payload) {
  std::string file = "NFDTMODL";
  const uint32_t version = nfdt::nn::kModelFormatVersion;
  const uint64_t bytes = payload.size();
  file.append(reinterpret_cast<const char*>(&version), sizeof(version));
  file.append(reinterpret_cast<const char*>(&bytes), sizeof(bytes));
  file += payload;
  nfdt::Hasher h;
  h.Add(payload);
  const uint64_t digest = h.digest();
  file.append(reinterpret_cast<const char*>(&digest), sizeof(digest));
  return file;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string rest(reinterpret_cast<const char*>(data + 1), size - 1);
  const std::string file = data[0] % 2 == 0 ? rest : WithHeader(rest);
  absl::StatusOr<nfdt::nn::ModelFile> model =
      nfdt::nn::ParseModelFile(file, "fuzz.nfdt");
  if (!model.ok()) return 0;
  const nfdt::Mesh& neutral = model->template_rig.neutral;
  NFDT_FUZZ_CHECK(model->template_rig.Validate().ok());
  NFDT_FUZZ_CHECK(model->config.Validate().ok());
  NFDT_FUZZ_CHECK(nfdt::TopologyHash(neutral.num_vertices(), neutral.faces) ==
                  model->template_topology);
  for (const nfdt::nn::WeightTensor& w : model->weights) {
    size_t count = 1;
    for (int64_t d : w.shape) count *= static_cast<size_t>(d);
    NFDT_FUZZ_CHECK(count == w.values.size());
  }
  if (model->config.identity_prior > 0) {
    NFDT_FUZZ_CHECK(
        model->prior
            .Validate(neutral.num_vertices(), model->config.identity_prior)
            .ok());
  }
  const std::string written = nfdt::nn::SerializeModelFile(*model);
  absl::StatusOr<nfdt::nn::ModelFile> back =
      nfdt::nn::ParseModelFile(written, "written.nfdt");
  NFDT_FUZZ_CHECK(back.ok());
  NFDT_FUZZ_CHECK(nfdt::nn::SerializeModelFile(*back) == written);
  return 0;
}
