// The synthetic world's template as a rig, and the real characters of
// ../shared/data (the ICT FaceKit head, the MakeHuman body) registered to it
// with the template's shapes carried by delta transfer through the
// correspondence (no network: this checks the registration) and checked as a
// rigger would (shape_checks.h).
#ifndef NFDT_TESTS_GEOMETRY_SHARED_HEADS_H_
#define NFDT_TESTS_GEOMETRY_SHARED_HEADS_H_

#include <cstdio>
#include <fstream>
#include <optional>
#include <string>
#include <vector>

#include "core/geometry/correspondence.h"
#include "core/geometry/delta_transfer.h"
#include "core/geometry/shape_checks.h"
#include "core/io/mesh_io.h"
#include "core/synth/face_model.h"
#include "core/synth/tessellation.h"
#include "tests/testing/status_matchers.h"

namespace nfdt::testing {

// The synthetic world's template (`nfdt synth`, seed 1, resolution lo: the
// one the default model was trained for) as a rig, and the same face on
// another tessellation.
struct Faces {
  synth::Tessellation regular =
      synth::RegularTessellation(synth::Resolution::kLo);
  synth::Tessellation irregular =
      synth::IrregularTessellation(synth::Resolution::kLo, 7);
  synth::Identity identity = synth::TemplateIdentity(1);
  Rig TemplateRig() const {
    const synth::FaceModel model(identity, regular.samples);
    Rig rig;
    rig.neutral = synth::MakeMesh(regular, model.neutral());
    for (int k = 0; k < synth::NumActionUnits(); ++k) {
      synth::Activations a = synth::Activations::Zero(synth::NumActionUnits());
      a(k) = 1;
      rig.shapes.push_back({synth::ActionUnitNames()[k], model.Evaluate(a)});
    }
    return rig;
  }
};

// A mesh of ../shared/data (`relative`, e.g. "makehuman/x.obj"); nullopt
// when the shared data or the file is absent (the caller skips).
inline std::optional<Mesh> ReadSharedMesh(const std::string& relative) {
  const std::string dir = SharedDataDir();
  const std::string path = dir + "/" + relative;
  if (dir.empty() || !std::ifstream(path).good()) return std::nullopt;
  absl::StatusOr<Mesh> mesh = ReadMesh(path);
  EXPECT_OK(mesh.status());
  if (!mesh.ok()) return std::nullopt;
  return *std::move(mesh);
}

// `target` registered to the template rig (printing the registration line)
// and the template's shapes `names` carried onto it by delta transfer,
// checked shape by shape (printed). The target's rig goes to `target_rig`
// when given. Empty after a failure (reported as a test failure).
inline std::vector<ShapeCheck> RegisteredChecks(
    const Rig& rig, const Mesh& target, const std::vector<std::string>& names,
    const CorrespondenceOptions& options, Rig* target_rig = nullptr) {
  CorrespondenceSummary summary;
  absl::StatusOr<Correspondence> c =
      ComputeCorrespondence(rig.neutral, target, options, &summary);
  EXPECT_OK(c.status());
  if (!c.ok()) return {};
  std::printf("%s\n", summary.BriefReport().c_str());
  EXPECT_FALSE(summary.openings_missing);
  std::vector<Positions> frames;
  for (const std::string& name : names)
    frames.push_back(rig.shapes[rig.FindShape(name)].positions);
  absl::StatusOr<std::vector<Positions>> moved =
      DeltaTransfer(*c, rig.neutral.positions, frames, target.positions);
  EXPECT_OK(moved.status());
  if (!moved.ok()) return {};
  Rig out;
  out.neutral = target;
  for (size_t k = 0; k < names.size(); ++k)
    out.shapes.push_back({names[k], (*moved)[k]});
  ShapeCheckOptions check_options;
  check_options.registration = options;
  absl::StatusOr<ShapeCheckSummary> checks =
      CheckShapes(rig, out, check_options);
  EXPECT_OK(checks.status());
  if (!checks.ok()) return {};
  for (const ShapeCheck& s : checks->shapes)
    std::printf("%s\n", s.BriefReport().c_str());
  EXPECT_EQ(checks->shapes.size(), names.size());
  if (target_rig != nullptr) *target_rig = std::move(out);
  return checks->shapes;
}

}  // namespace nfdt::testing

#endif  // NFDT_TESTS_GEOMETRY_SHARED_HEADS_H_
