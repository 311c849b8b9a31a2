#include "core/datagen/dataset.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>

#include "absl/strings/str_cat.h"
#include "core/base/files.h"
#include "core/base/hash.h"
#include "core/base/status_macros.h"
#include "nlohmann/json.hpp"

namespace nfdt {
namespace {

constexpr char kShardMagic[8] = {'N', 'F', 'D', 'T', 'S', 'H', 'R', 'D'};
constexpr char kEndMagic[8] = {'N', 'F', 'D', 'T', 'E', 'N', 'D', '1'};
constexpr int kHeaderBytes = 64;
constexpr int kTrailerBytes = 16;
constexpr char kManifestName[] = "manifest.json";
constexpr char kManifestFormat[] = "nfdt-dataset";

// The format is little-endian; so are all machines this project targets.
static_assert(sizeof(float) == 4, "float32 expected");

uint64_t HashBytes(const void* data, size_t size) {
  Hasher h;
  h.Add(data, size);
  return h.digest();
}

template <typename T>
void Put(std::string& out, T value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}
void PutString(std::string& out, const std::string& s) {
  Put<uint32_t>(out, static_cast<uint32_t>(s.size()));
  out.append(s);
}

// Bounds-checked reading of a byte buffer.
class ByteReader {
 public:
  ByteReader(const char* data, size_t size) : data_(data), size_(size) {}
  template <typename T>
  bool Get(T* value) {
    if (pos_ + sizeof(T) > size_) return false;
    std::memcpy(value, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool GetString(std::string* s) {
    uint32_t n = 0;
    if (!Get(&n) || pos_ + n > size_) return false;
    s->assign(data_ + pos_, n);
    pos_ += n;
    return true;
  }
  // True when only zero padding (fewer than 8 bytes) is left.
  bool done() const {
    if (size_ - pos_ >= 8) return false;
    for (size_t i = pos_; i < size_; ++i)
      if (data_[i] != 0) return false;
    return true;
  }

 private:
  const char* data_;
  size_t size_;
  size_t pos_ = 0;
};

void AppendFloats(std::string& out, const Positions& p) {
  const size_t n = static_cast<size_t>(p.size());
  const size_t at = out.size();
  out.resize(at + n * sizeof(float));
  float* dst = reinterpret_cast<float*>(&out[at]);
  const double* src = p.data();
  for (size_t i = 0; i < n; ++i) dst[i] = static_cast<float>(src[i]);
}

int64_t ExpectedFileSize(const ShardInfo& info) {
  return info.data_offset +
         info.num_samples * info.record_floats *
             static_cast<int64_t>(sizeof(float)) +
         kTrailerBytes;
}

absl::Status DataLoss(const std::string& path, const std::string& what) {
  return absl::DataLossError(absl::StrCat(path, ": ", what));
}

// Parses header + metadata from the first bytes of a shard.
absl::StatusOr<ShardInfo> ParseShardHead(const std::string& path,
                                         std::ifstream& in, int64_t file_size) {
  if (file_size < kHeaderBytes + kTrailerBytes) {
    return DataLoss(path, absl::StrCat("truncated shard (", file_size,
                                       " bytes, not even a header)"));
  }
  char header[kHeaderBytes];
  in.read(header, kHeaderBytes);
  if (!in) return DataLoss(path, "cannot read the shard header");
  if (std::memcmp(header, kShardMagic, 8) != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not an NFDT shard (bad magic)"));
  }
  ByteReader r(header + 8, kHeaderBytes - 8);
  uint32_t version = 0, layout = 0, vt = 0, vs = 0;
  uint64_t count = 0, ttopo = 0, stopo = 0, meta_bytes = 0, head_hash = 0;
  r.Get(&version);
  r.Get(&layout);
  r.Get(&count);
  r.Get(&vt);
  r.Get(&vs);
  r.Get(&ttopo);
  r.Get(&stopo);
  r.Get(&meta_bytes);
  r.Get(&head_hash);
  if (version != kShardFormatVersion) {
    return absl::FailedPreconditionError(
        absl::StrCat(path, ": shard format version ", version,
                     ", this build reads version ", kShardFormatVersion));
  }
  if (layout != kSampleLayoutTSP) {
    return absl::FailedPreconditionError(
        absl::StrCat(path, ": unknown sample layout ", layout));
  }
  if (static_cast<int64_t>(kHeaderBytes + meta_bytes + kTrailerBytes) >
      file_size) {
    return DataLoss(path, "truncated shard (metadata block cut off)");
  }
  std::string meta(meta_bytes, '\0');
  in.read(meta.data(), static_cast<std::streamsize>(meta_bytes));
  if (!in) return DataLoss(path, "cannot read the shard metadata");
  Hasher h;
  h.Add(header, 56);
  h.Add(meta.data(), meta.size());
  if (h.digest() != head_hash) {
    return DataLoss(path, "corrupt shard header (hash mismatch)");
  }
  ShardInfo info;
  info.file = std::filesystem::path(path).filename().string();
  info.num_samples = static_cast<int64_t>(count);
  info.template_vertices = static_cast<int>(vt);
  info.subject_vertices = static_cast<int>(vs);
  info.template_topology = ttopo;
  info.subject_topology = stopo;
  info.data_offset = kHeaderBytes + static_cast<int64_t>(meta_bytes);
  info.record_floats = (static_cast<int64_t>(vt) + 2 * vs) * 3;
  ByteReader m(meta.data(), meta.size());
  bool ok = m.GetString(&info.subject) && m.GetString(&info.split);
  info.sample_names.resize(count);
  info.sample_hashes.resize(count);
  for (uint64_t i = 0; ok && i < count; ++i) {
    ok = m.GetString(&info.sample_names[i]) && m.Get(&info.sample_hashes[i]);
  }
  if (!ok || !m.done()) return DataLoss(path, "malformed shard metadata");
  const int64_t expected = ExpectedFileSize(info);
  if (file_size != expected) {
    return DataLoss(
        path,
        absl::StrCat(file_size < expected ? "truncated" : "oversized",
                     " shard: ", file_size, " bytes, header says ", expected));
  }
  return info;
}

absl::StatusOr<ShardInfo> OpenShard(const std::string& path,
                                    std::ifstream& in) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return absl::NotFoundError(absl::StrCat(path, ": cannot open shard"));
  in.open(path, std::ios::binary);
  if (!in)
    return absl::NotFoundError(absl::StrCat(path, ": cannot open shard"));
  return ParseShardHead(path, in, static_cast<int64_t>(size));
}

void FillSample(const ShardInfo& info, const float* rec, DatasetSample* s) {
  const int vt = info.template_vertices, vs = info.subject_vertices;
  s->subject = info.subject;
  s->split = info.split;
  s->template_expression = Eigen::Map<const PositionsF>(rec, vt, 3);
  s->subject_neutral = Eigen::Map<const PositionsF>(rec + 3 * vt, vs, 3);
  s->subject_expression =
      Eigen::Map<const PositionsF>(rec + 3 * vt + 3 * vs, vs, 3);
}

std::string Hex(uint64_t v) { return HashToHex(v); }
absl::StatusOr<uint64_t> ParseHex(const std::string& s,
                                  const std::string& where) {
  if (s.empty() || s.size() > 16) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": bad hash '", s, "'"));
  }
  uint64_t v = 0;
  for (char c : s) {
    int d = (c >= '0' && c <= '9')   ? c - '0'
            : (c >= 'a' && c <= 'f') ? c - 'a' + 10
            : (c >= 'A' && c <= 'F') ? c - 'A' + 10
                                     : -1;
    if (d < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": bad hash '", s, "'"));
    }
    v = (v << 4) | static_cast<uint64_t>(d);
  }
  return v;
}

uint64_t DatasetHash(uint64_t template_content,
                     const std::vector<ShardInfo>& shards) {
  Hasher h;
  h.AddValue(template_content);
  for (const ShardInfo& s : shards) {
    h.Add(s.subject);
    h.AddValue(s.checksum);
  }
  return h.digest();
}

}  // namespace

std::string ShardFileName(const std::string& subject) {
  return subject + kShardExtension;
}

absl::StatusOr<ShardInfo> ReadShardInfo(const std::string& path,
                                        bool verify_checksum) {
  std::ifstream in;
  NFDT_ASSIGN_OR_RETURN(ShardInfo info, OpenShard(path, in));
  const int64_t size = ExpectedFileSize(info);
  // The trailer holds the whole-file hash; read it either way.
  in.seekg(size - kTrailerBytes);
  char trailer[kTrailerBytes];
  in.read(trailer, kTrailerBytes);
  if (!in) return DataLoss(path, "cannot read the shard trailer");
  if (std::memcmp(trailer + 8, kEndMagic, 8) != 0) {
    return DataLoss(path, "corrupt shard trailer (bad end magic)");
  }
  std::memcpy(&info.checksum, trailer, 8);
  if (verify_checksum) {
    in.seekg(0);
    Hasher h;
    std::vector<char> buf(1 << 20);
    int64_t left = size - kTrailerBytes;
    while (left > 0) {
      const int64_t n = std::min<int64_t>(left, buf.size());
      in.read(buf.data(), n);
      if (!in) return DataLoss(path, "read error while verifying");
      h.Add(buf.data(), static_cast<size_t>(n));
      left -= n;
    }
    if (h.digest() != info.checksum) {
      return DataLoss(path, "corrupt shard (checksum mismatch)");
    }
  }
  return info;
}

// ---------------------------------------------------------------- writer

absl::Status DatasetWriter::Open(const std::string& folder,
                                 const Mesh& template_neutral) {
  NFDT_RETURN_IF_ERROR(template_neutral.Validate());
  if (template_neutral.num_vertices() == 0) {
    return absl::InvalidArgumentError("template neutral has no vertices");
  }
  NFDT_RETURN_IF_ERROR(MakeDirectories(folder));
  folder_ = folder;
  template_neutral_ = template_neutral;
  template_topology_ =
      TopologyHash(template_neutral.num_vertices(), template_neutral.faces);
  shards_.clear();
  return absl::OkStatus();
}

bool DatasetWriter::AdoptFinishedShard(
    const std::string& subject,
    const std::vector<std::string>* expected_samples,
    std::optional<uint64_t> expected_checksum) {
  const std::string path =
      (std::filesystem::path(folder_) / ShardFileName(subject)).string();
  if (!FileExists(path)) return false;
  absl::StatusOr<ShardInfo> info = ReadShardInfo(path, true);
  if (!info.ok() || info->subject != subject ||
      info->template_topology != template_topology_ ||
      info->template_vertices != template_neutral_.num_vertices() ||
      (expected_samples != nullptr &&
       info->sample_names != *expected_samples) ||
      (expected_checksum && info->checksum != *expected_checksum)) {
    return false;
  }
  std::lock_guard<std::mutex> lock(*mutex_);
  shards_.push_back(*std::move(info));
  return true;
}

absl::Status DatasetWriter::WriteShard(const ShardData& shard) {
  if (folder_.empty()) {
    return absl::FailedPreconditionError("DatasetWriter used before Open");
  }
  const int vt = template_neutral_.num_vertices();
  const int vs = shard.subject_neutral.num_vertices();
  if (shard.subject.empty() ||
      shard.subject.find_first_of("/\\") != std::string::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat("subject name '", shard.subject,
                     "' must be non-empty and hold no path separator"));
  }
  if (shard.split != "train" && shard.split != "heldout") {
    return absl::InvalidArgumentError(
        absl::StrCat("subject ", shard.subject, ": split '", shard.split,
                     "' must be train or heldout"));
  }
  for (const ShardSample& s : shard.samples) {
    if (s.template_expression.rows() != vt) {
      return absl::InvalidArgumentError(absl::StrCat(
          "subject ", shard.subject, " sample ", s.name, ": T* has ",
          s.template_expression.rows(), " vertices, the template ", vt));
    }
    if (s.subject_expression.rows() != vs) {
      return absl::InvalidArgumentError(absl::StrCat(
          "subject ", shard.subject, " sample ", s.name, ": S_P has ",
          s.subject_expression.rows(), " vertices, the neutral ", vs));
    }
  }
  const int64_t record_floats = (static_cast<int64_t>(vt) + 2 * vs) * 3;
  std::string records;
  records.reserve(shard.samples.size() * record_floats * sizeof(float));
  std::vector<uint64_t> record_hashes;
  for (const ShardSample& s : shard.samples) {
    const size_t at = records.size();
    AppendFloats(records, s.template_expression);
    AppendFloats(records, shard.subject_neutral.positions);
    AppendFloats(records, s.subject_expression);
    record_hashes.push_back(
        HashBytes(records.data() + at, records.size() - at));
  }
  std::string meta;
  PutString(meta, shard.subject);
  PutString(meta, shard.split);
  for (size_t i = 0; i < shard.samples.size(); ++i) {
    PutString(meta, shard.samples[i].name);
    Put<uint64_t>(meta, record_hashes[i]);
  }
  // Float records start 8-byte aligned in the file (and in a loaded buffer).
  meta.resize((meta.size() + 7) / 8 * 8, '\0');
  const uint64_t subject_topology =
      TopologyHash(vs, shard.subject_neutral.faces);
  std::string out;
  out.reserve(kHeaderBytes + meta.size() + records.size() + kTrailerBytes);
  out.append(kShardMagic, 8);
  Put<uint32_t>(out, kShardFormatVersion);
  Put<uint32_t>(out, kSampleLayoutTSP);
  Put<uint64_t>(out, shard.samples.size());
  Put<uint32_t>(out, static_cast<uint32_t>(vt));
  Put<uint32_t>(out, static_cast<uint32_t>(vs));
  Put<uint64_t>(out, template_topology_);
  Put<uint64_t>(out, subject_topology);
  Put<uint64_t>(out, meta.size());
  {
    Hasher h;
    h.Add(out.data(), out.size());
    h.Add(meta.data(), meta.size());
    Put<uint64_t>(out, h.digest());
  }
  out.append(meta);
  out.append(records);
  const uint64_t checksum = HashBytes(out.data(), out.size());
  Put<uint64_t>(out, checksum);
  out.append(kEndMagic, 8);

  const std::string file = ShardFileName(shard.subject);
  NFDT_RETURN_IF_ERROR(WriteFileAtomically(
      (std::filesystem::path(folder_) / file).string(), out));

  ShardInfo info;
  info.file = file;
  info.subject = shard.subject;
  info.split = shard.split;
  info.num_samples = static_cast<int64_t>(shard.samples.size());
  info.template_vertices = vt;
  info.subject_vertices = vs;
  info.template_topology = template_topology_;
  info.subject_topology = subject_topology;
  info.checksum = checksum;
  for (const ShardSample& s : shard.samples)
    info.sample_names.push_back(s.name);
  info.sample_hashes = record_hashes;
  info.data_offset = kHeaderBytes + static_cast<int64_t>(meta.size());
  info.record_floats = record_floats;
  std::lock_guard<std::mutex> lock(*mutex_);
  shards_.erase(std::remove_if(shards_.begin(), shards_.end(),
                               [&](const ShardInfo& s) {
                                 return s.subject == shard.subject;
                               }),
                shards_.end());
  shards_.push_back(std::move(info));
  return absl::OkStatus();
}

void DatasetWriter::SetProvenance(const std::string& key,
                                  const std::string& value) {
  provenance_.emplace_back(key, value);
}

absl::Status DatasetWriter::Finish() {
  if (folder_.empty()) {
    return absl::FailedPreconditionError("DatasetWriter used before Open");
  }
  std::vector<ShardInfo> shards;
  {
    std::lock_guard<std::mutex> lock(*mutex_);
    shards = shards_;
  }
  std::sort(shards.begin(), shards.end(),
            [](const ShardInfo& a, const ShardInfo& b) {
              return a.subject < b.subject;
            });
  nlohmann::json j;
  j["format"] = kManifestFormat;
  j["format_version"] = kDatasetFormatVersion;
  j["shard_format_version"] = kShardFormatVersion;
  j["units"] = "mm";
  j["sample_layout"] = "T*,S0,S_P float32 row-major xyz";
  const uint64_t template_content = ContentHash(template_neutral_);
  nlohmann::json t;
  t["vertices"] = template_neutral_.num_vertices();
  t["topology_hash"] = Hex(template_topology_);
  t["content_hash"] = Hex(template_content);
  {
    const Positions& p = template_neutral_.positions;
    t["positions"] = std::vector<double>(p.data(), p.data() + p.size());
    t["face_offsets"] = template_neutral_.faces.offsets;
    t["face_corners"] = template_neutral_.faces.corners;
  }
  j["template"] = t;
  int64_t total = 0;
  nlohmann::json js = nlohmann::json::array();
  nlohmann::json jsub = nlohmann::json::array();
  for (const ShardInfo& s : shards) {
    js.push_back({{"file", s.file},
                  {"subject", s.subject},
                  {"samples", s.num_samples},
                  {"subject_vertices", s.subject_vertices},
                  {"subject_topology", Hex(s.subject_topology)},
                  {"checksum", Hex(s.checksum)}});
    jsub.push_back(
        {{"name", s.subject}, {"split", s.split}, {"shard", s.file}});
    total += s.num_samples;
  }
  j["shards"] = js;
  j["subjects"] = jsub;
  j["total_samples"] = total;
  j["dataset_hash"] = Hex(DatasetHash(template_content, shards));
  nlohmann::json prov = nlohmann::json::object();
  for (const auto& [k, v] : provenance_) prov[k] = v;
  j["provenance"] = prov;
  return WriteFileAtomically(
      (std::filesystem::path(folder_) / kManifestName).string(), j.dump(1));
}

// ---------------------------------------------------------------- reader

absl::StatusOr<DatasetReader> DatasetReader::Open(const std::string& folder) {
  const std::string manifest_path =
      (std::filesystem::path(folder) / kManifestName).string();
  NFDT_ASSIGN_OR_RETURN(std::string text, ReadFileToString(manifest_path));
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(
        absl::StrCat(manifest_path, ": not valid JSON"));
  }
  DatasetReader r;
  r.folder_ = folder;
  try {
    if (j.at("format").get<std::string>() != kManifestFormat) {
      return absl::InvalidArgumentError(
          absl::StrCat(manifest_path, ": not an nfdt dataset manifest"));
    }
    const int version = j.at("format_version").get<int>();
    if (version != kDatasetFormatVersion) {
      return absl::FailedPreconditionError(
          absl::StrCat(manifest_path, ": dataset format version ", version,
                       ", this build reads ", kDatasetFormatVersion));
    }
    const nlohmann::json& t = j.at("template");
    const int vt = t.at("vertices").get<int>();
    std::vector<double> pos = t.at("positions").get<std::vector<double>>();
    if (static_cast<int64_t>(pos.size()) != 3LL * vt) {
      return absl::InvalidArgumentError(
          absl::StrCat(manifest_path, ": template.positions holds ", pos.size(),
                       " numbers, expected ", 3LL * vt));
    }
    r.template_neutral_.positions = Eigen::Map<Positions>(pos.data(), vt, 3);
    r.template_neutral_.faces.offsets =
        t.at("face_offsets").get<std::vector<int32_t>>();
    r.template_neutral_.faces.corners =
        t.at("face_corners").get<std::vector<int32_t>>();
    absl::Status valid = r.template_neutral_.Validate();
    if (!valid.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat(manifest_path, ": template neutral: ", valid.message()));
    }
    r.template_topology_ = TopologyHash(vt, r.template_neutral_.faces);
    NFDT_ASSIGN_OR_RETURN(
        uint64_t stated,
        ParseHex(t.at("topology_hash").get<std::string>(), manifest_path));
    if (stated != r.template_topology_) {
      return absl::DataLossError(absl::StrCat(
          manifest_path, ": template topology hash does not match its faces"));
    }
    std::map<std::string, std::string> split_of;
    for (const auto& s : j.at("subjects")) {
      split_of[s.at("name").get<std::string>()] =
          s.at("split").get<std::string>();
    }
    for (const auto& js : j.at("shards")) {
      const std::string file = js.at("file").get<std::string>();
      const std::string path = (std::filesystem::path(folder) / file).string();
      NFDT_ASSIGN_OR_RETURN(ShardInfo info, ReadShardInfo(path, false));
      info.file = file;
      NFDT_ASSIGN_OR_RETURN(
          uint64_t checksum,
          ParseHex(js.at("checksum").get<std::string>(), manifest_path));
      if (checksum != info.checksum) {
        return absl::DataLossError(absl::StrCat(
            path, ": checksum differs from the manifest (shard replaced?)"));
      }
      if (info.template_topology != r.template_topology_ ||
          info.template_vertices != vt) {
        return absl::FailedPreconditionError(absl::StrCat(
            path, ": made for another template (", info.template_vertices,
            " vertices, topology ", Hex(info.template_topology), ")"));
      }
      if (js.at("samples").get<int64_t>() != info.num_samples) {
        return absl::DataLossError(
            absl::StrCat(path, ": sample count differs from the manifest"));
      }
      auto it = split_of.find(info.subject);
      if (it != split_of.end() && it->second != info.split) {
        return absl::DataLossError(
            absl::StrCat(path, ": split differs from the manifest"));
      }
      const int shard_index = static_cast<int>(r.shards_.size());
      for (int64_t i = 0; i < info.num_samples; ++i) {
        r.samples_.push_back({shard_index, static_cast<int>(i)});
      }
      r.shards_.push_back(std::move(info));
    }
    r.dataset_hash_ = DatasetHash(ContentHash(r.template_neutral_), r.shards_);
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(manifest_path, ": ", e.what()));
  }
  return r;
}

std::vector<int> DatasetReader::SamplesInSplit(const std::string& split) const {
  std::vector<int> out;
  for (int i = 0; i < num_samples(); ++i) {
    if (shards_[samples_[i].shard].split == split) out.push_back(i);
  }
  return out;
}

absl::StatusOr<DatasetSample> DatasetReader::LoadSample(int i) const {
  if (i < 0 || i >= num_samples()) {
    return absl::OutOfRangeError(
        absl::StrCat("sample ", i, " out of range [0, ", num_samples(), ")"));
  }
  const SampleRef ref = samples_[i];
  const ShardInfo& info = shards_[ref.shard];
  const std::string path =
      (std::filesystem::path(folder_) / info.file).string();
  std::ifstream in(path, std::ios::binary);
  if (!in)
    return absl::NotFoundError(absl::StrCat(path, ": cannot open shard"));
  std::vector<float> rec(info.record_floats);
  const int64_t bytes =
      info.record_floats * static_cast<int64_t>(sizeof(float));
  in.seekg(info.data_offset + ref.index * bytes);
  in.read(reinterpret_cast<char*>(rec.data()), bytes);
  if (!in) return DataLoss(path, "truncated shard (record cut off)");
  if (HashBytes(rec.data(), bytes) != info.sample_hashes[ref.index]) {
    return DataLoss(path, absl::StrCat("corrupt record of sample ",
                                       info.sample_names[ref.index]));
  }
  DatasetSample s;
  FillSample(info, rec.data(), &s);
  s.name = info.sample_names[ref.index];
  return s;
}

absl::StatusOr<std::vector<DatasetSample>> DatasetReader::LoadShard(
    int s) const {
  if (s < 0 || s >= num_shards()) {
    return absl::OutOfRangeError(
        absl::StrCat("shard ", s, " out of range [0, ", num_shards(), ")"));
  }
  const ShardInfo& info = shards_[s];
  const std::string path =
      (std::filesystem::path(folder_) / info.file).string();
  NFDT_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(path));
  if (static_cast<int64_t>(bytes.size()) != ExpectedFileSize(info)) {
    return DataLoss(path, "shard size changed since the dataset was opened");
  }
  if (HashBytes(bytes.data(), bytes.size() - kTrailerBytes) != info.checksum) {
    return DataLoss(path, "corrupt shard (checksum mismatch)");
  }
  std::vector<DatasetSample> out(info.num_samples);
  const float* base =
      reinterpret_cast<const float*>(bytes.data() + info.data_offset);
  for (int64_t i = 0; i < info.num_samples; ++i) {
    FillSample(info, base + i * info.record_floats, &out[i]);
    out[i].name = info.sample_names[i];
  }
  return out;
}

}  // namespace nfdt
