#include "core/geometry/template_match.h"

#include "tests/geometry/test_meshes.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::nfdt::testing::StatusIs;
using ::testing::HasSubstr;

TEST(TemplateMatchTest, SameNeutralWithinFloatRoundingPasses) {
  const Mesh model = testing::BumpyGrid(6);
  Mesh given = model;
  given.positions = given.positions.cast<float>().cast<double>();
  EXPECT_OK(CheckTemplateMatches(model, "m.nfdt", given, "rig.glb"));
}

TEST(TemplateMatchTest, AnotherNeutralIsRefusedWithTheDistanceNamed) {
  const Mesh model = testing::BumpyGrid(6);
  Mesh given = model;
  given.positions(7, 2) += 1.5;
  EXPECT_THAT(CheckTemplateMatches(model, "m.nfdt", given, "rig.glb"),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       AllOf(HasSubstr("rig.glb"), HasSubstr("m.nfdt"),
                             HasSubstr("up to 1.500 mm (vertex 7"),
                             HasSubstr("--map-template"))));
  Mesh fewer = model;
  fewer.positions.conservativeResize(30, 3);
  fewer.faces = {};
  EXPECT_THAT(CheckTemplateMatches(model, "m.nfdt", fewer, "rig.glb"),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("has 30 vertices")));
  Mesh other_faces = model;
  other_faces.faces = testing::BumpyGrid(6, 100.0, /*quads=*/false).faces;
  EXPECT_THAT(CheckTemplateMatches(model, "m.nfdt", other_faces, "rig.glb"),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("other faces")));
}

TEST(TemplateMatchTest, MappedFramesCarryOnlyTheExpression) {
  const Mesh model = testing::BumpyGrid(6);
  Positions given = model.positions;
  given.col(1).array() += 2.0;  // another neutral
  const Positions frame = testing::RaiseBump(given, 50, 50, 30, 5);
  ASSERT_OK_AND_ASSIGN(auto mapped,
                       MapFramesToTemplate({frame}, given, model.positions));
  EXPECT_LT((mapped[0] - (model.positions + frame - given)).norm(), 1e-12);
  EXPECT_THAT(MapFramesToTemplate({frame.topRows(3)}, given, model.positions),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("frame 0 has 3 vertices")));
}

}  // namespace
}  // namespace nfdt
