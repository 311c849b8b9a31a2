// Training datasets on disk: the triples (template expression T*, subject
// neutral S0, subject expression S_P) that datagen writes and the trainer
// reads. A dataset is a folder:
//
//   DATASET/manifest.json          shards, subjects and splits, hashes, the
//                                  template neutral (positions and faces)
//   DATASET/<subject>.nfdtshard    one shard per subject (binary, below)
//   DATASET/template_neutral.obj   the same template neutral as a mesh file
//                                  (written by `nfdt datagen`, not read here)
//   DATASET/shards.tsv             datagen's resume ledger (what made each
//                                  shard, its comparison with the truth),
//                                  not read here
//
// Shard format, version 1 (all integers little-endian, floats IEEE float32):
//
//   offset size  field
//   0      8     magic "NFDTSHRD"
//   8      4     u32 format version (kShardFormatVersion)
//   12     4     u32 sample layout (kSampleLayoutTSP: T*, S0, S_P, each
//                vertex-major xyz, millimetres)
//   16     8     u64 number of samples (#S)
//   24     4     u32 template vertex count (#Vt)
//   28     4     u32 subject vertex count (#Vs)
//   32     8     u64 template topology hash (TopologyHash of the template)
//   40     8     u64 subject topology id (TopologyHash of the subject neutral)
//   48     8     u64 bytes of the metadata block that follows the header
//   56     8     u64 FNV-1a hash of bytes [0, 56) and of the metadata block
//   64     ...   metadata block (zero-padded to a multiple of 8 bytes):
//                strings are u32 length + UTF-8 bytes;
//                  subject name, split ("train" or "heldout"),
//                  then per sample: name, u64 FNV-1a hash of its float record
//   ...    ...   #S float records of (#Vt + 2 #Vs) * 3 float32 each:
//                  T* (#Vt by 3), S0 (#Vs by 3), S_P (#Vs by 3), row-major
//   end-16 8     u64 FNV-1a hash of every byte before it
//   end-8  8     magic "NFDTEND1"
//
// The header states the exact file size, so truncation is found when a shard
// is opened; per-record hashes catch corruption on random access, the trailing
// hash when a whole shard is loaded or verified. Shards are written atomically
// (temporary file + rename), so a killed job leaves whole shards only.
#ifndef NFDT_CORE_DATAGEN_DATASET_H_
#define NFDT_CORE_DATAGEN_DATASET_H_

#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry/mesh.h"

namespace nfdt {

inline constexpr uint32_t kShardFormatVersion = 1;
inline constexpr uint32_t kSampleLayoutTSP = 1;
inline constexpr int kDatasetFormatVersion = 1;
inline constexpr char kShardExtension[] = ".nfdtshard";

// True for the name of a sequence or one of its frames ("sequences/talk",
// "sequences/talk#0012"); expressions are named "expressions/<stem>".
inline bool IsSequenceName(const std::string& name) {
  return name.rfind("sequences/", 0) == 0;
}

// One training triple.
struct DatasetSample {
  std::string subject;             // subject name
  std::string split;               // "train" or "heldout"
  std::string name;                // "expressions/smile", "sequences/talk#0012"
  PositionsF template_expression;  // T*: #Vt by 3, mm, template topology
  PositionsF subject_neutral;      // S0: #Vs by 3, mm
  PositionsF subject_expression;   // S_P: #Vs by 3, mm, rigid motion removed
};

// What a writer is given for one subject.
struct ShardSample {
  std::string name;
  Positions template_expression;  // T*: #Vt by 3, mm
  Positions subject_expression;   // S_P: #Vs by 3, mm
};
struct ShardData {
  std::string subject;
  std::string split;     // "train" or "heldout"
  Mesh subject_neutral;  // S0 (its faces give the subject topology id)
  std::vector<ShardSample> samples;
};

// What a shard's header and metadata say (no float data).
struct ShardInfo {
  std::string file;  // file name inside the dataset folder
  std::string subject;
  std::string split;
  int64_t num_samples = 0;
  int template_vertices = 0;
  int subject_vertices = 0;
  uint64_t template_topology = 0;
  uint64_t subject_topology = 0;
  uint64_t checksum = 0;  // the trailing whole-file hash
  std::vector<std::string> sample_names;
  std::vector<uint64_t> sample_hashes;
  int64_t data_offset = 0;  // byte offset of the first float record
  int64_t record_floats = 0;
};

// The shard file name of a subject ("<subject>.nfdtshard").
std::string ShardFileName(const std::string& subject);

// Reads a shard's header and metadata and checks the file size it states.
// With `verify_checksum` the whole file is read and the trailing hash checked.
// DATA_LOSS for truncation or corruption, the message naming the file.
absl::StatusOr<ShardInfo> ReadShardInfo(const std::string& path,
                                        bool verify_checksum);

// Writes shards of one dataset folder and, at the end, its manifest.
//
//   DatasetWriter writer;
//   NFDT_RETURN_IF_ERROR(writer.Open("out/dataset", rig.neutral));
//   for (subject) {
//     if (writer.AdoptFinishedShard(name)) continue;   // resume
//     NFDT_RETURN_IF_ERROR(writer.WriteShard(data));
//   }
//   NFDT_RETURN_IF_ERROR(writer.Finish());
class DatasetWriter {
 public:
  // Creates the folder if needed. `template_neutral` (#Vt vertices) fixes the
  // template vertex count and topology every shard must carry.
  absl::Status Open(const std::string& folder, const Mesh& template_neutral);

  // Verifies an existing shard of `subject` in full (size, hashes, template
  // topology) and, when `expected_samples` is given, that it holds exactly
  // those sample names in that order (a shard written from an earlier
  // database with other expressions is not this run's), and when
  // `expected_checksum` is given, that it is that file (its trailing
  // whole-file hash). True and recorded for the manifest when it is whole
  // and matches; false when it is absent, damaged or stale (it will be
  // overwritten).
  bool AdoptFinishedShard(
      const std::string& subject,
      const std::vector<std::string>* expected_samples = nullptr,
      std::optional<uint64_t> expected_checksum = std::nullopt);

  // Writes the subject's shard atomically and records it for the manifest.
  // Thread-safe: shards of different subjects may be written concurrently.
  absl::Status WriteShard(const ShardData& shard);

  // Extra key/values stored under "provenance" in the manifest.
  void SetProvenance(const std::string& key, const std::string& value);

  // Writes manifest.json atomically, shards sorted by subject name.
  absl::Status Finish();

  const std::string& folder() const { return folder_; }

 private:
  std::string folder_;
  Mesh template_neutral_;
  uint64_t template_topology_ = 0;
  std::vector<ShardInfo> shards_;
  std::vector<std::pair<std::string, std::string>> provenance_;
  std::unique_ptr<std::mutex> mutex_ = std::make_unique<std::mutex>();
};

// Reads a dataset folder. Opening reads the manifest and every shard's header
// (cheap), checking sizes and template agreement; samples are then loaded on
// demand, in any order, from any thread.
class DatasetReader {
 public:
  struct SampleRef {
    int shard = 0;  // index into shards()
    int index = 0;  // sample index inside the shard
  };

  static absl::StatusOr<DatasetReader> Open(const std::string& folder);

  int num_samples() const { return static_cast<int>(samples_.size()); }
  int num_shards() const { return static_cast<int>(shards_.size()); }
  const std::vector<ShardInfo>& shards() const { return shards_; }
  const std::vector<SampleRef>& samples() const { return samples_; }
  // Indices of the samples whose subject is in `split` ("train", "heldout").
  std::vector<int> SamplesInSplit(const std::string& split) const;

  // The template neutral the dataset was made for (#Vt vertices, faces).
  const Mesh& template_neutral() const { return template_neutral_; }
  int template_vertices() const { return template_neutral_.num_vertices(); }
  uint64_t template_topology() const { return template_topology_; }
  // Hash over the template and every shard's checksum (dataset identity).
  uint64_t dataset_hash() const { return dataset_hash_; }
  const std::string& folder() const { return folder_; }

  // Loads sample `i` (0 <= i < num_samples()), checking its record hash.
  absl::StatusOr<DatasetSample> LoadSample(int i) const;
  // Loads every sample of shard `s`, checking the whole-file hash.
  absl::StatusOr<std::vector<DatasetSample>> LoadShard(int s) const;

 private:
  std::string folder_;
  Mesh template_neutral_;
  uint64_t template_topology_ = 0;
  uint64_t dataset_hash_ = 0;
  std::vector<ShardInfo> shards_;
  std::vector<SampleRef> samples_;
};

}  // namespace nfdt

#endif  // NFDT_CORE_DATAGEN_DATASET_H_
