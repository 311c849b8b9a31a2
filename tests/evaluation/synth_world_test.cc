// Baselines on the synthetic world: the irregular tessellation goes through
// the surface correspondence and must be about as accurate as the same
// subject on the template's topology; deformation transfer is n/a there.
#include "core/synth/world.h"
#include "tests/testing/status_matchers.h"
#include "training/evaluation/evaluation.h"

namespace nfdt {
namespace {

TEST(SynthWorldBaselinesTest, IrregularTessellationMatchesRegular) {
  synth::WorldOptions o;
  o.whole_head = false;  // the face mask's tessellations
  o.units = synth::UnitSet::kCore;
  o.subjects = 6;
  o.heldout = 1;
  o.expressions = 2;
  o.sequences = 1;
  o.sequence_frames = 4;
  o.eval_subjects = 1;
  o.eval_static_extra = 4;
  const synth::World world(o);
  const Rig rig = world.TemplateRig();
  std::vector<NamedCase> cases;
  for (int i = 0; i < static_cast<int>(world.eval_cases().size()); ++i) {
    const synth::EvalCaseSpec& spec = world.eval_cases()[i];
    if (spec.kind != "static" && spec.kind != "irregular") continue;
    ASSERT_OK_AND_ASSIGN(synth::EvalCaseResult r, world.GenerateEvalCase(i));
    NamedCase c;
    c.info.name = spec.name;
    c.info.kind = spec.kind;
    c.data.target_neutral = std::move(r.target_neutral);
    c.data.template_frames = std::move(r.template_frames);
    c.data.ground_truth = std::move(r.ground_truth);
    cases.push_back(std::move(c));
  }
  ASSERT_EQ(cases.size(), 2u);
  ASSERT_NE(cases[0].data.target_neutral.num_vertices(),
            cases[1].data.target_neutral.num_vertices());
  ASSERT_OK_AND_ASSIGN(
      EvalReport r,
      EvaluateCases(rig.neutral, cases,
                    {DeltaMethod(), DeformationTransferMethod()}, {}));
  ASSERT_EQ(r.rows.size(), 4u);
  const TableRow& regular = r.rows[0];
  const TableRow& irregular = r.rows[1];
  ASSERT_EQ(irregular.kind, "irregular");
  ASSERT_TRUE(irregular.note.empty()) << irregular.note;
  EXPECT_GT(irregular.stats.frames, 0);
  EXPECT_LT(irregular.stats.mean_mm, regular.stats.mean_mm + 0.5)
      << "regular " << regular.stats.BriefReport() << ", irregular "
      << irregular.stats.BriefReport();
  EXPECT_EQ(r.rows[3].note, "n/a: topology differs");
  EXPECT_TRUE(r.rows[2].note.empty());
}

}  // namespace
}  // namespace nfdt
