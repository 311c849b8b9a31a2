#include "core/io/prompt_sheet.h"

#include "core/base/files.h"
#include "tests/io/test_meshes.h"
#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::nfdt::testing::QuadTestMesh;
using ::nfdt::testing::StatusIs;
using ::nfdt::testing::TempDir;
using ::testing::HasSubstr;

TEST(PromptSheetTest, RoundTripSortedByName) {
  const std::string path = TempDir("sheet") + "/prompts.json";
  const PromptSheet sheet = {
      {"smile", {{"mouthSmile_L", 0.7}, {"jawOpen", 0.25}}},
      {"blink", {{"eyeBlink_L", 1.0}}},
      {"rest", {}}};
  ASSERT_OK(WritePromptSheet(path, sheet));
  ASSERT_OK_AND_ASSIGN(PromptSheet back, ReadPromptSheet(path));
  ASSERT_EQ(back.size(), 3u);
  EXPECT_EQ(back[0].name, "blink");
  EXPECT_EQ(back[1].name, "rest");
  EXPECT_TRUE(back[1].weights.empty());
  ASSERT_EQ(back[2].name, "smile");
  ASSERT_EQ(back[2].weights.size(), 2u);  // shapes sorted by name too
  EXPECT_EQ(back[2].weights[0].first, "jawOpen");
  EXPECT_DOUBLE_EQ(back[2].weights[0].second, 0.25);
  EXPECT_EQ(back[2].weights[1].first, "mouthSmile_L");
  EXPECT_DOUBLE_EQ(back[2].weights[1].second, 0.7);
}

TEST(PromptSheetTest, BadSheetsNameTheFilePromptAndShape) {
  const std::string dir = TempDir("badsheet");
  auto read = [&](const std::string& name, const std::string& text) {
    const std::string path = dir + "/" + name;
    EXPECT_OK(WriteFileAtomically(path, text));
    return ReadPromptSheet(path);
  };
  EXPECT_THAT(read("a.json", "{\"prompts\": {"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("a.json: not valid JSON")));
  EXPECT_THAT(read("b.json", "{\"units\": \"rig weights\"}"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("\"prompts\" object")));
  EXPECT_THAT(read("c.json", "{\"prompts\": {\"smile\": 0.5}}"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("prompt 'smile' must map shape names")));
  EXPECT_THAT(
      read("d.json", "{\"prompts\": {\"smile\": {\"jawOpen\": \"x\"}}}"),
      StatusIs(absl::StatusCode::kInvalidArgument,
               HasSubstr("'smile' shape 'jawOpen': the weight is not")));
  EXPECT_THAT(read("e.json", "{\"prompts\": {\"smile\": {\"jawOpen\": 1.5}}}"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("e.json: prompt 'smile' shape 'jawOpen': "
                                 "weight 1.5 is not in [0, 1]")));
  EXPECT_THAT(read("f.json", "{\"prompts\": {\"smile\": {\"\": 0.5}}}"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("empty shape name")));
  EXPECT_THAT(ReadPromptSheet(dir + "/absent.json"),
              StatusIs(absl::StatusCode::kNotFound));
  EXPECT_THAT(WritePromptSheet(dir + "/g.json", {{"a", {}}, {"a", {}}}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("prompt 'a' appears twice")));
}

TEST(PromptSheetTest, PosesTheRigAndNamesAMissingShape) {
  Rig rig;
  rig.neutral = QuadTestMesh();
  const Positions& n = rig.neutral.positions;
  Positions up = n, side = n;
  up.col(1).array() += 2.0;
  side.col(0).array() += 4.0;
  rig.shapes = {{"up", up}, {"side", side}};
  ASSERT_OK_AND_ASSIGN(Positions posed,
                       PoseRig(rig, {"p", {{"up", 0.5}, {"side", 0.25}}}));
  Positions expected = n;
  expected.col(1).array() += 1.0;
  expected.col(0).array() += 1.0;
  EXPECT_TRUE(posed.isApprox(expected, 1e-12));
  ASSERT_OK_AND_ASSIGN(Positions rest, PoseRig(rig, {"rest", {}}));
  EXPECT_EQ(rest, n);
  EXPECT_THAT(PoseRig(rig, {"p", {{"down", 1.0}}}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("prompt 'p': the template rig has no shape "
                                 "'down'")));
}

}  // namespace
}  // namespace nfdt
