#include "core/io/eval_set.h"

#include <algorithm>
#include <filesystem>
#include <set>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "core/base/files.h"
#include "core/base/status_macros.h"
#include "core/geometry/units.h"
#include "core/io/io_internal.h"
#include "core/io/mesh_io.h"
#include "nlohmann/json.hpp"

namespace nfdt {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

const std::set<std::string>& CaseKinds() {
  static const std::set<std::string> kinds = {
      "static",   "sequence", "interpolation", "irregular",
      "creature", "body",     "production"};
  return kinds;
}

std::vector<std::string> FilesWithExtensions(
    const fs::path& folder, const std::set<std::string>& extensions) {
  std::vector<std::string> files;
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return files;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    const std::string name = entry.path().filename().string();
    if (!entry.is_regular_file(ec) || name.empty() || name[0] == '.') continue;
    if (extensions.count(FileExtension(name))) {
      files.push_back(entry.path().string());
    }
  }
  // Sorted by name, i.e. by stem; the whole path sorts the same in one folder.
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace

absl::StatusOr<std::vector<SubjectEntry>> ListSubjects(
    const std::string& database_dir) {
  std::error_code ec;
  if (!fs::is_directory(database_dir, ec)) {
    return absl::NotFoundError(
        absl::StrCat(database_dir, ": subject database folder not found"));
  }
  std::vector<SubjectEntry> subjects;
  for (const auto& entry : fs::directory_iterator(database_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (!entry.is_directory(ec) || name.empty() || name[0] == '.') continue;
    SubjectEntry s;
    s.name = name;
    s.folder = entry.path().string();
    const fs::path neutral = entry.path() / "neutral.obj";
    if (!fs::is_regular_file(neutral, ec)) {
      return absl::NotFoundError(absl::StrCat(database_dir, ": subject '", name,
                                              "' has no neutral.obj"));
    }
    s.neutral_path = neutral.string();
    s.expression_paths = FilesWithExtensions(
        entry.path() / "expressions", {"obj", "ply", "off", "stl", "drc"});
    s.sequence_paths = FilesWithExtensions(entry.path() / "sequences", {"pc2"});
    const fs::path split = entry.path() / "split";
    if (fs::exists(split, ec)) {
      NFDT_ASSIGN_OR_RETURN(std::string word, ReadFileToString(split.string()));
      s.split = std::string(absl::StripAsciiWhitespace(word));
      if (s.split != "train" && s.split != "heldout") {
        return absl::InvalidArgumentError(
            absl::StrCat(split.string(), ": split is '", s.split,
                         "', expected 'train' or 'heldout'"));
      }
    }
    subjects.push_back(std::move(s));
  }
  if (subjects.empty()) {
    return absl::NotFoundError(
        absl::StrCat(database_dir, ": holds no subject folders"));
  }
  std::sort(subjects.begin(), subjects.end(),
            [](const SubjectEntry& a, const SubjectEntry& b) {
              return a.name < b.name;
            });
  return subjects;
}

absl::StatusOr<EvalSet> ReadEvalSet(const std::string& eval_dir) {
  const std::string manifest_path =
      (fs::path(eval_dir) / "manifest.json").string();
  NFDT_ASSIGN_OR_RETURN(json manifest,
                        io_internal::ReadJsonFile(manifest_path));
  auto bad = [&](const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat(manifest_path, ": ", what));
  };
  if (!manifest.is_object()) return bad("expected a JSON object");
  if (!manifest.contains("template") || !manifest["template"].is_string()) {
    return bad("\"template\" (path of the template rig) is missing");
  }
  if (manifest.contains("units") && manifest["units"] != json("mm")) {
    return bad("\"units\" must be \"mm\"");
  }
  if (!manifest.contains("cases") || !manifest["cases"].is_array()) {
    return bad("\"cases\" (an array) is missing");
  }
  EvalSet set;
  set.folder = eval_dir;
  set.template_rig_path =
      (fs::path(eval_dir) / manifest["template"].get<std::string>())
          .lexically_normal()
          .string();
  std::set<std::string> names;
  for (size_t i = 0; i < manifest["cases"].size(); ++i) {
    const json& c = manifest["cases"][i];
    const std::string where = absl::StrCat("cases[", i, "]");
    if (!c.is_object() || !c.contains("name") || !c["name"].is_string() ||
        c["name"].get<std::string>().empty()) {
      return bad(absl::StrCat(where, " needs a non-empty \"name\""));
    }
    EvalCase ec;
    ec.name = c["name"].get<std::string>();
    if (ec.name.find_first_of("/\\") != std::string::npos || ec.name == "." ||
        ec.name == "..") {
      return bad(
          absl::StrCat(where, " name '", ec.name, "' is not a folder name"));
    }
    if (!names.insert(ec.name).second) {
      return bad(absl::StrCat(where, " name '", ec.name, "' appears twice"));
    }
    if (!c.contains("kind") || !c["kind"].is_string() ||
        !CaseKinds().count(c["kind"].get<std::string>())) {
      return bad(absl::StrCat(where, " (", ec.name,
                              ") \"kind\" must be one of static, sequence, "
                              "interpolation, irregular, creature, body"));
    }
    ec.kind = c["kind"].get<std::string>();
    if (c.contains("subject")) {
      if (!c["subject"].is_string()) {
        return bad(absl::StrCat(where, " \"subject\" must be a string"));
      }
      ec.subject = c["subject"].get<std::string>();
    }
    ec.folder = (fs::path(eval_dir) / ec.name).string();
    set.cases.push_back(std::move(ec));
  }
  return set;
}

absl::Status WriteEvalSetManifest(const EvalSet& set) {
  if (set.folder.empty()) {
    return absl::InvalidArgumentError("eval set has no folder");
  }
  const fs::path folder(set.folder);
  json manifest;
  // The template path is stored relative to the eval folder when it can be.
  fs::path rig(set.template_rig_path);
  fs::path relative = rig.is_absolute() == folder.is_absolute()
                          ? rig.lexically_relative(folder)
                          : fs::path();
  manifest["template"] =
      relative.empty() ? rig.string() : relative.generic_string();
  manifest["units"] = "mm";
  manifest["cases"] = json::array();
  for (const EvalCase& c : set.cases) {
    if (c.name.empty() || !CaseKinds().count(c.kind)) {
      return absl::InvalidArgumentError(
          absl::StrCat(set.folder, ": case '", c.name, "' has kind '", c.kind,
                       "', expected static, sequence, interpolation, "
                       "irregular, creature or body"));
    }
    json entry = {{"name", c.name}, {"kind", c.kind}, {"subject", c.subject}};
    // The frame count comes from the case's point cache header when written.
    const std::string frames =
        (folder / c.name / "template_frames.pc2").string();
    if (FileExists(frames)) {
      NFDT_ASSIGN_OR_RETURN(PointCacheInfo info, ReadPointCacheInfo(frames));
      entry["frames"] = info.num_frames;
    }
    manifest["cases"].push_back(std::move(entry));
  }
  return WriteFileAtomically((folder / "manifest.json").string(),
                             manifest.dump(2) + "\n");
}

absl::StatusOr<EvalCaseData> ReadEvalCase(const EvalCase& eval_case) {
  const fs::path folder(eval_case.folder);
  EvalCaseData data;
  NFDT_ASSIGN_OR_RETURN(data.target_neutral,
                        ReadMesh((folder / "target_neutral.obj").string()));
  NFDT_ASSIGN_OR_RETURN(
      data.template_frames,
      ReadPointCache((folder / "template_frames.pc2").string()));
  const std::string truth_path = (folder / "ground_truth.pc2").string();
  NFDT_ASSIGN_OR_RETURN(data.ground_truth, ReadPointCache(truth_path));
  if (data.ground_truth.size() != data.template_frames.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        truth_path, ": ", data.ground_truth.size(),
        " frames but template_frames.pc2 has ", data.template_frames.size()));
  }
  if (!data.ground_truth.empty() &&
      data.ground_truth[0].rows() != data.target_neutral.num_vertices()) {
    return absl::InvalidArgumentError(
        absl::StrCat(truth_path, ": ", data.ground_truth[0].rows(),
                     " vertices but target_neutral.obj has ",
                     data.target_neutral.num_vertices()));
  }
  const std::string case_path = (folder / "case.json").string();
  if (fs::exists(case_path)) {
    NFDT_ASSIGN_OR_RETURN(const json j, io_internal::ReadJsonFile(case_path));
    if (!j.is_object()) {
      return absl::InvalidArgumentError(
          absl::StrCat(case_path, ": not a JSON object"));
    }
    if (j.contains("scored_vertices")) {
      const json& n = j["scored_vertices"];
      if (!n.is_number_integer() || n.get<int64_t>() < 1 ||
          n.get<int64_t>() > data.target_neutral.num_vertices()) {
        return absl::InvalidArgumentError(absl::StrCat(
            case_path, ": scored_vertices must be a whole number from 1 to ",
            data.target_neutral.num_vertices(), " (the target's vertices)"));
      }
      data.scored_vertices = n.get<int>();
    }
    if (j.contains("delivered")) {
      if (!j["delivered"].is_boolean()) {
        return absl::InvalidArgumentError(
            absl::StrCat(case_path, ": delivered must be true or false"));
      }
      data.delivered = j["delivered"].get<bool>();
    }
    if (j.contains("units")) {
      absl::StatusOr<double> unit =
          j["units"].is_string() ? ParseUnits(j["units"].get<std::string>())
                                 : absl::InvalidArgumentError("");
      if (!unit.ok() || *unit == 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            case_path,
            ": units must be one of \"mm\", \"cm\", \"dm\", \"in\", "
            "\"m\" (the target's and the ground truth's)"));
      }
      data.unit_mm = *unit;
    }
  }
  return data;
}

absl::Status WriteEvalCase(const std::string& folder,
                           const EvalCaseData& data) {
  if (data.ground_truth.size() != data.template_frames.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        folder, ": ", data.ground_truth.size(), " ground-truth frames for ",
        data.template_frames.size(), " template frames"));
  }
  for (size_t f = 0; f < data.ground_truth.size(); ++f) {
    if (data.ground_truth[f].rows() != data.target_neutral.num_vertices()) {
      return absl::InvalidArgumentError(absl::StrCat(
          folder, ": ground-truth frame ", f, " has ",
          data.ground_truth[f].rows(), " vertices, the target neutral ",
          data.target_neutral.num_vertices()));
    }
  }
  NFDT_RETURN_IF_ERROR(MakeDirectories(folder));
  const fs::path dir(folder);
  NFDT_RETURN_IF_ERROR(
      WriteMesh((dir / "target_neutral.obj").string(), data.target_neutral));
  NFDT_RETURN_IF_ERROR(WritePointCache((dir / "template_frames.pc2").string(),
                                       data.template_frames));
  const bool in_mm = data.unit_mm == kMillimetre;
  if (data.scored_vertices >= 0 || data.delivered || !in_mm) {
    json j = json::object();
    if (data.scored_vertices >= 0) j["scored_vertices"] = data.scored_vertices;
    if (data.delivered) j["delivered"] = true;
    if (!in_mm) {
      const std::string name = UnitsName(data.unit_mm);
      absl::StatusOr<double> back = ParseUnits(name);
      if (!back.ok() || *back != data.unit_mm) {
        return absl::InvalidArgumentError(
            absl::StrCat(folder, ": unit_mm ", data.unit_mm,
                         " is none of mm, cm, dm, in, m"));
      }
      j["units"] = name;
    }
    NFDT_RETURN_IF_ERROR(
        WriteFileAtomically((dir / "case.json").string(), j.dump(2) + "\n"));
  }
  return WritePointCache((dir / "ground_truth.pc2").string(),
                         data.ground_truth);
}

}  // namespace nfdt
