#include "core/nn/model_file.h"

#include <cstring>
#include <filesystem>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "core/base/files.h"
#include "core/base/hash.h"
#include "core/base/status_macros.h"

namespace nfdt::nn {
namespace {

constexpr char kMagic[8] = {'N', 'F', 'D', 'T', 'M', 'O', 'D', 'L'};
constexpr size_t kHeaderBytes = 8 + 4 + 8;

enum Kind : uint8_t {
  kText = 0,
  kFloat32 = 1,
  kFloat64 = 2,
  kInt32 = 3,
  kBytes = 4
};

struct Entry {
  Kind kind = kBytes;
  std::vector<int64_t> dims;
  std::string data;
};

template <typename T>
void Put(std::string* out, T v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof(T));
}

void PutEntry(std::string* out, const std::string& name, Kind kind,
              const std::vector<int64_t>& dims, const void* data,
              size_t bytes) {
  Put<uint8_t>(out, kind);
  Put<uint32_t>(out, static_cast<uint32_t>(name.size()));
  out->append(name);
  Put<uint32_t>(out, static_cast<uint32_t>(dims.size()));
  for (int64_t d : dims) Put<int64_t>(out, d);
  Put<uint64_t>(out, bytes);
  out->append(static_cast<const char*>(data), bytes);
}

void PutText(std::string* out, const std::string& name,
             const std::string& text) {
  PutEntry(out, name, kText, {}, text.data(), text.size());
}

void PutPositions(std::string* out, const std::string& name,
                  const Positions& p) {
  PutEntry(out, name, kFloat64, {p.rows(), 3}, p.data(),
           p.size() * sizeof(double));
}

void PutInts(std::string* out, const std::string& name,
             const std::vector<int32_t>& v) {
  PutEntry(out, name, kInt32, {static_cast<int64_t>(v.size())}, v.data(),
           v.size() * sizeof(int32_t));
}

class Reader {
 public:
  Reader(const std::string& bytes, size_t begin, size_t end)
      : bytes_(bytes), pos_(begin), end_(end) {}
  bool done() const { return pos_ >= end_; }
  template <typename T>
  bool Get(T* v) {
    if (end_ - pos_ < sizeof(T)) return false;
    std::memcpy(v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool GetBytes(size_t n, std::string* out) {
    if (end_ - pos_ < n) return false;
    out->assign(bytes_.data() + pos_, n);
    pos_ += n;
    return true;
  }

 private:
  const std::string& bytes_;
  size_t pos_, end_;
};

// Copies an entry's bytes to `out`, which holds as many; nothing for an
// empty entry, whose destination may be null (memcpy from or to null is
// undefined even for 0 bytes: UBSan, an empty face list).
void CopyData(const Entry& e, void* out) {
  if (!e.data.empty()) std::memcpy(out, e.data.data(), e.data.size());
}

std::string ProvenanceText(const Provenance& p) {
  return absl::StrFormat(
      "build=%s\ndataset_hash=%s\nepochs=%d\ntrain_samples=%d\n"
      "validation_error_mm=%.17g\nnotes=%s\n",
      p.build, p.dataset_hash, p.epochs, p.train_samples, p.validation_error_mm,
      absl::StrReplaceAll(p.notes, {{"\n", " "}}));
}

absl::Status ParseProvenance(const std::string& text, const std::string& source,
                             Provenance* p) {
  for (absl::string_view line : absl::StrSplit(text, '\n', absl::SkipEmpty())) {
    std::vector<std::string> kv = absl::StrSplit(line, absl::MaxSplits('=', 1));
    if (kv.size() != 2) continue;
    bool ok = true;
    if (kv[0] == "build")
      p->build = kv[1];
    else if (kv[0] == "dataset_hash")
      p->dataset_hash = kv[1];
    else if (kv[0] == "epochs")
      ok = absl::SimpleAtoi(kv[1], &p->epochs);
    else if (kv[0] == "train_samples")
      ok = absl::SimpleAtoi(kv[1], &p->train_samples);
    else if (kv[0] == "validation_error_mm")
      ok = absl::SimpleAtod(kv[1], &p->validation_error_mm);
    else if (kv[0] == "notes")
      p->notes = kv[1];
    if (!ok)
      return absl::DataLossError(
          absl::StrCat(source, ": provenance field ", kv[0], " is malformed"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Positions> GetPositions(
    const std::map<std::string, Entry>& entries, const std::string& name,
    const std::string& source) {
  auto it = entries.find(name);
  if (it == entries.end())
    return absl::DataLossError(
        absl::StrCat(source, ": missing entry '", name, "'"));
  const Entry& e = it->second;
  if (e.kind != kFloat64 || e.dims.size() != 2 || e.dims[1] != 3)
    return absl::DataLossError(absl::StrCat(
        source, ": entry '", name, "' is not a #V by 3 float64 array"));
  Positions p(e.dims[0], 3);
  CopyData(e, p.data());
  return p;
}

absl::StatusOr<std::vector<int32_t>> GetInts(
    const std::map<std::string, Entry>& entries, const std::string& name,
    const std::string& source) {
  auto it = entries.find(name);
  if (it == entries.end())
    return absl::DataLossError(
        absl::StrCat(source, ": missing entry '", name, "'"));
  if (it->second.kind != kInt32 || it->second.dims.size() != 1)
    return absl::DataLossError(
        absl::StrCat(source, ": entry '", name, "' is not an int32 list"));
  std::vector<int32_t> v(it->second.dims[0]);
  CopyData(it->second, v.data());
  return v;
}

// The identity prior's entries (ModelFile::prior), shapes checked against
// the template's vertex count and the config's rank before anything is
// allocated for them (the config allows rank 1024: maps of 37 KB a vertex).
absl::Status GetPrior(const std::map<std::string, Entry>& entries,
                      const std::string& source, int vertices, int rank,
                      IdentityPrior* prior) {
  auto floats = [&](const std::string& name, int64_t rows,
                    int64_t cols) -> absl::StatusOr<const Entry*> {
    auto it = entries.find(name);
    if (it == entries.end())
      return absl::DataLossError(absl::StrCat(source, ": missing entry '", name,
                                              "' (the config has an identity "
                                              "prior)"));
    const Entry& e = it->second;
    const std::vector<int64_t> want = cols > 0
                                          ? std::vector<int64_t>{rows, cols}
                                          : std::vector<int64_t>{rows};
    if (e.kind != kFloat32 || e.dims != want)
      return absl::DataLossError(absl::StrCat(
          source, ": entry '", name, "' is not a float32 array of shape ", rows,
          cols > 0 ? absl::StrCat(" by ", cols) : std::string()));
    return &e;
  };
  const int64_t v = vertices, k = rank;
  NFDT_ASSIGN_OR_RETURN(const Entry* mean, floats("prior/mean", 3 * v, 0));
  NFDT_ASSIGN_OR_RETURN(const Entry* directions,
                        floats("prior/directions", k, 3 * v));
  NFDT_ASSIGN_OR_RETURN(const Entry* sd, floats("prior/sd", k, 0));
  NFDT_ASSIGN_OR_RETURN(const Entry* maps,
                        floats("prior/maps", v, (k + 1) * 9));
  NFDT_ASSIGN_OR_RETURN(const Entry* residual,
                        floats("prior/residual_mm2", 1, 0));
  prior->mean.resize(3 * v);
  prior->directions.resize(k, 3 * v);
  prior->sd.resize(k);
  prior->maps.resize(v, (k + 1) * 9);
  CopyData(*mean, prior->mean.data());
  CopyData(*directions, prior->directions.data());
  CopyData(*sd, prior->sd.data());
  CopyData(*maps, prior->maps.data());
  CopyData(*residual, &prior->residual_mm2);
  absl::Status valid = prior->Validate(vertices, rank);
  if (!valid.ok())
    return absl::DataLossError(absl::StrCat(source, ": ", valid.message()));
  return absl::OkStatus();
}

// The bytes an array of `dims` elements of `element` bytes holds; false
// when the product overflows (dims come from the file: 2^61 by 3 float64s
// would wrap to 0 bytes and then be allocated).
bool ArrayBytes(const std::vector<int64_t>& dims, uint64_t element,
                uint64_t* bytes) {
  uint64_t total = element;
  for (int64_t d : dims) {
    if (__builtin_mul_overflow(total, static_cast<uint64_t>(d), &total))
      return false;
  }
  *bytes = total;
  return true;
}

}  // namespace

std::string WeightsId(const std::vector<WeightTensor>& weights) {
  Hasher h;
  for (const WeightTensor& w : weights) {
    h.Add(w.name);
    for (int64_t d : w.shape) h.AddValue(d);
    h.Add(w.values.data(), w.values.size() * sizeof(float));
  }
  return HashToHex(h.digest());
}

std::string ModelId(const ModelFile& model) {
  const std::string weights = WeightsId(model.weights);
  if (model.config.identity_prior == 0) return weights;
  const IdentityPrior& p = model.prior;
  Hasher h;
  h.Add(weights);
  h.Add(p.maps.data(), p.maps.size() * sizeof(float));
  h.Add(p.directions.data(), p.directions.size() * sizeof(float));
  return HashToHex(h.digest());
}

std::string SerializeModelFile(const ModelFile& model) {
  std::string payload;
  PutText(&payload, "config", model.config.Serialize());
  PutText(&payload, "provenance", ProvenanceText(model.provenance));
  PutText(&payload, "template/topology", HashToHex(model.template_topology));
  const Mesh& neutral = model.template_rig.neutral;
  PutPositions(&payload, "template/neutral", neutral.positions);
  PutInts(&payload, "template/faces/offsets", neutral.faces.offsets);
  PutInts(&payload, "template/faces/corners", neutral.faces.corners);
  if (neutral.has_uvs()) {
    PutEntry(&payload, "template/uvs", kFloat64, {neutral.uvs.rows(), 2},
             neutral.uvs.data(), neutral.uvs.size() * sizeof(double));
    PutInts(&payload, "template/uv_corners", neutral.uv_corners);
  }
  std::vector<std::string> names;
  for (const Blendshape& s : model.template_rig.shapes) names.push_back(s.name);
  PutText(&payload, "template/shape_names", absl::StrJoin(names, "\n"));
  for (size_t i = 0; i < model.template_rig.shapes.size(); ++i) {
    PutPositions(&payload, absl::StrCat("template/shape/", i),
                 model.template_rig.shapes[i].positions);
  }
  for (const WeightTensor& w : model.weights) {
    PutEntry(&payload, "weight/" + w.name, kFloat32, w.shape, w.values.data(),
             w.values.size() * sizeof(float));
  }
  if (model.config.identity_prior > 0) {
    const IdentityPrior& p = model.prior;
    PutEntry(&payload, "prior/mean", kFloat32, {p.mean.size()}, p.mean.data(),
             p.mean.size() * sizeof(float));
    PutEntry(&payload, "prior/directions", kFloat32,
             {p.directions.rows(), p.directions.cols()}, p.directions.data(),
             p.directions.size() * sizeof(float));
    PutEntry(&payload, "prior/sd", kFloat32, {p.sd.size()}, p.sd.data(),
             p.sd.size() * sizeof(float));
    PutEntry(&payload, "prior/maps", kFloat32, {p.maps.rows(), p.maps.cols()},
             p.maps.data(), p.maps.size() * sizeof(float));
    PutEntry(&payload, "prior/residual_mm2", kFloat32, {1}, &p.residual_mm2,
             sizeof(float));
  }
  for (const auto& [name, blob] : model.extra) {
    PutEntry(&payload, "extra/" + name, kBytes, {}, blob.data(), blob.size());
  }
  std::string out(kMagic, sizeof(kMagic));
  Put<uint32_t>(&out, kModelFormatVersion);
  Put<uint64_t>(&out, payload.size());
  out += payload;
  Hasher h;
  h.Add(payload);
  Put<uint64_t>(&out, h.digest());
  return out;
}

absl::StatusOr<ModelFile> ParseModelFile(const std::string& bytes,
                                         const std::string& source) {
  if (bytes.size() < kHeaderBytes || std::memcmp(bytes.data(), kMagic, 8) != 0)
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": not an NFDT model file (bad magic)"));
  uint32_t version = 0;
  uint64_t payload_bytes = 0;
  std::memcpy(&version, bytes.data() + 8, 4);
  std::memcpy(&payload_bytes, bytes.data() + 12, 8);
  if (version != kModelFormatVersion)
    return absl::FailedPreconditionError(
        absl::StrCat(source, ": model format version ", version,
                     ", this build reads version ", kModelFormatVersion));
  // Compared without adding to payload_bytes, which the file sets to any
  // value: 2^64 - 8 would wrap the sum to a 20-byte file's size.
  if (bytes.size() < kHeaderBytes + 8 ||
      payload_bytes != bytes.size() - kHeaderBytes - 8)
    return absl::DataLossError(absl::StrCat(
        source, ": truncated or padded model file (", bytes.size(),
        " bytes, header says a payload of ", payload_bytes, " bytes)"));
  uint64_t stored_hash = 0;
  std::memcpy(&stored_hash, bytes.data() + kHeaderBytes + payload_bytes, 8);
  Hasher h;
  h.Add(bytes.data() + kHeaderBytes, payload_bytes);
  if (h.digest() != stored_hash)
    return absl::DataLossError(
        absl::StrCat(source, ": checksum mismatch (the file is corrupt)"));

  std::map<std::string, Entry> entries;
  std::vector<std::string> weight_order;
  Reader r(bytes, kHeaderBytes, kHeaderBytes + payload_bytes);
  while (!r.done()) {
    uint8_t kind = 0;
    uint32_t name_len = 0, rank = 0;
    std::string name;
    Entry e;
    uint64_t data_bytes = 0;
    bool ok = r.Get(&kind) && kind <= kBytes && r.Get(&name_len) &&
              r.GetBytes(name_len, &name) && r.Get(&rank) && rank <= 8;
    // Sized only once the rank is known to be at most 8: a rank of 2^32 - 1
    // was 32 GB of dims before the entry was refused.
    if (ok) e.dims.resize(rank);
    for (uint32_t i = 0; ok && i < rank; ++i)
      ok = r.Get(&e.dims[i]) && e.dims[i] >= 0;
    ok = ok && r.Get(&data_bytes) && r.GetBytes(data_bytes, &e.data);
    if (!ok)
      return absl::DataLossError(
          absl::StrCat(source, ": malformed entry after '", name, "'"));
    e.kind = static_cast<Kind>(kind);
    if (kind != kText && kind != kBytes) {
      uint64_t shape_bytes = 0;
      if (!ArrayBytes(e.dims, kind == kFloat64 ? 8 : 4, &shape_bytes) ||
          shape_bytes != data_bytes)
        return absl::DataLossError(
            absl::StrCat(source, ": entry '", name, "' has ", data_bytes,
                         " bytes, which its shape (",
                         absl::StrJoin(e.dims, " by "), ") does not hold"));
    }
    if (entries.count(name))
      return absl::DataLossError(
          absl::StrCat(source, ": entry '", name, "' appears twice"));
    if (name.rfind("weight/", 0) == 0) weight_order.push_back(name);
    entries[name] = std::move(e);
  }

  ModelFile model;
  auto text = [&](const std::string& name) -> absl::StatusOr<std::string> {
    auto it = entries.find(name);
    if (it == entries.end() || it->second.kind != kText)
      return absl::DataLossError(
          absl::StrCat(source, ": missing text entry '", name, "'"));
    return it->second.data;
  };
  NFDT_ASSIGN_OR_RETURN(std::string config_text, text("config"));
  absl::StatusOr<ModelConfig> config = ModelConfig::Parse(config_text);
  if (!config.ok())
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": ", config.status().message()));
  model.config = *config;
  NFDT_ASSIGN_OR_RETURN(std::string provenance, text("provenance"));
  NFDT_RETURN_IF_ERROR(ParseProvenance(provenance, source, &model.provenance));
  NFDT_ASSIGN_OR_RETURN(std::string topology_hex, text("template/topology"));
  if (!absl::SimpleHexAtoi(topology_hex, &model.template_topology))
    return absl::DataLossError(absl::StrCat(source, ": bad template topology"));

  Mesh& neutral = model.template_rig.neutral;
  NFDT_ASSIGN_OR_RETURN(neutral.positions,
                        GetPositions(entries, "template/neutral", source));
  NFDT_ASSIGN_OR_RETURN(neutral.faces.offsets,
                        GetInts(entries, "template/faces/offsets", source));
  NFDT_ASSIGN_OR_RETURN(neutral.faces.corners,
                        GetInts(entries, "template/faces/corners", source));
  if (entries.count("template/uvs")) {
    const Entry& e = entries["template/uvs"];
    if (e.kind != kFloat64 || e.dims.size() != 2 || e.dims[1] != 2)
      return absl::DataLossError(absl::StrCat(source, ": bad template/uvs"));
    neutral.uvs.resize(e.dims[0], 2);
    CopyData(e, neutral.uvs.data());
    NFDT_ASSIGN_OR_RETURN(neutral.uv_corners,
                          GetInts(entries, "template/uv_corners", source));
  }
  NFDT_ASSIGN_OR_RETURN(std::string names, text("template/shape_names"));
  int index = 0;
  for (absl::string_view name :
       absl::StrSplit(names, '\n', absl::SkipEmpty())) {
    Blendshape shape;
    shape.name = std::string(name);
    NFDT_ASSIGN_OR_RETURN(
        shape.positions,
        GetPositions(entries, absl::StrCat("template/shape/", index++),
                     source));
    model.template_rig.shapes.push_back(std::move(shape));
  }
  absl::Status rig = model.template_rig.Validate();
  if (!rig.ok())
    return absl::DataLossError(
        absl::StrCat(source, ": template rig: ", rig.message()));
  const uint64_t topology = TopologyHash(neutral.num_vertices(), neutral.faces);
  if (topology != model.template_topology)
    return absl::DataLossError(absl::StrCat(
        source, ": template topology hash ", HashToHex(model.template_topology),
        " does not match its neutral (", HashToHex(topology), ")"));

  for (const std::string& key : weight_order) {
    Entry& e = entries[key];
    if (e.kind != kFloat32)
      return absl::DataLossError(
          absl::StrCat(source, ": ", key, " is not float32"));
    WeightTensor w;
    w.name = key.substr(7);
    w.shape = e.dims;
    w.values.resize(e.data.size() / sizeof(float));
    CopyData(e, w.values.data());
    model.weights.push_back(std::move(w));
  }
  if (model.config.identity_prior > 0) {
    NFDT_RETURN_IF_ERROR(GetPrior(entries, source, neutral.num_vertices(),
                                  model.config.identity_prior, &model.prior));
  }
  for (auto& [key, e] : entries) {
    if (key.rfind("extra/", 0) == 0)
      model.extra[key.substr(6)] = std::move(e.data);
  }
  return model;
}

absl::Status WriteModelFile(const std::string& path, const ModelFile& model) {
  NFDT_RETURN_IF_ERROR(model.config.Validate());
  absl::Status rig = model.template_rig.Validate();
  if (!rig.ok())
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": template rig: ", rig.message()));
  const Mesh& neutral = model.template_rig.neutral;
  if (TopologyHash(neutral.num_vertices(), neutral.faces) !=
      model.template_topology)
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": template_topology does not match the template neutral"));
  if (model.config.identity_prior > 0) {
    absl::Status prior = model.prior.Validate(neutral.num_vertices(),
                                              model.config.identity_prior);
    if (!prior.ok())
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": ", prior.message()));
  }
  return WriteFileAtomically(path, SerializeModelFile(model));
}

absl::StatusOr<ModelFile> ReadModelFile(const std::string& path,
                                        uint64_t expected_template_topology) {
  std::error_code ec;
  const uintmax_t size = std::filesystem::file_size(path, ec);
  if (!ec && size > static_cast<uintmax_t>(kMaxModelFileBytes))
    return absl::ResourceExhaustedError(
        absl::StrCat(path, ": ", size, " bytes, over the model file limit of ",
                     kMaxModelFileBytes));
  NFDT_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  NFDT_ASSIGN_OR_RETURN(ModelFile model, ParseModelFile(bytes, path));
  if (expected_template_topology != 0 &&
      model.template_topology != expected_template_topology)
    return absl::FailedPreconditionError(absl::StrCat(
        path, ": model was trained for template topology ",
        HashToHex(model.template_topology), ", expected ",
        HashToHex(expected_template_topology), " (another template)"));
  return model;
}

}  // namespace nfdt::nn
