#include "core/geometry/mesh.h"

#include "tests/testing/status_matchers.h"

namespace nfdt {
namespace {

using ::nfdt::testing::StatusIs;
using ::testing::HasSubstr;

Mesh QuadAndTriangle() {
  Mesh m;
  m.positions.resize(6, 3);
  m.positions << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 5, 5, 5, 6, 5, 5;
  m.faces.Add({0, 1, 2, 3});
  // vertices 4 and 5: 4-5 joined by nothing; 5 unreferenced too
  return m;
}

TEST(MeshTest, TriangulatesQuadsKeepingSourceFace) {
  Mesh m = QuadAndTriangle();
  m.faces.Add({1, 4, 2});
  std::vector<int> source;
  Triangles t = Triangulate(m.faces, &source);
  ASSERT_EQ(t.rows(), 3);
  EXPECT_EQ(t.row(0), Eigen::RowVector3i(0, 1, 2));
  EXPECT_EQ(t.row(1), Eigen::RowVector3i(0, 2, 3));
  EXPECT_EQ(source, (std::vector<int>{0, 0, 1}));
}

// RegroupFans undoes Triangulate, and says where sizes do not fit.
TEST(MeshTest, RegroupsFansIntoTheirPolygons) {
  PolygonFaces polygons;
  polygons.Add({0, 1, 2, 3});
  polygons.Add({1, 4, 2});
  polygons.Add({0, 3, 5, 6, 7});
  const Triangles t = Triangulate(polygons);
  PolygonFaces triangles;
  for (Eigen::Index k = 0; k < t.rows(); ++k) {
    triangles.Add({t(k, 0), t(k, 1), t(k, 2)});
  }
  absl::StatusOr<PolygonFaces> back = RegroupFans(triangles, {4, 3, 5});
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_TRUE(*back == polygons);
  EXPECT_THAT(RegroupFans(triangles, {4, 3, 4}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("make 5 triangles, the mesh has 6")));
  EXPECT_THAT(RegroupFans(triangles, {4, 3, 2, 3, 3}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("polygon 2 has 2 corners")));
  // Sizes that add up but pair triangles of different polygons.
  EXPECT_THAT(RegroupFans(triangles, {3, 4, 5}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("polygon 1 (4 corners): its triangles are "
                                 "not a fan")));
  EXPECT_THAT(RegroupFans(polygons, {4, 3, 5}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("not all triangles")));
}

TEST(MeshTest, ComponentsCountUnreferencedVertices) {
  Mesh m = QuadAndTriangle();
  int count = 0;
  std::vector<int> c = ConnectedComponents(m.num_vertices(), m.faces, &count);
  EXPECT_EQ(count, 3);  // the quad, vertex 4, vertex 5
  EXPECT_EQ(c[0], c[3]);
  EXPECT_NE(c[4], c[5]);
}

TEST(MeshTest, ValidateNamesTheProblem) {
  Mesh m = QuadAndTriangle();
  EXPECT_OK(m.Validate());
  Mesh bad_index = m;
  bad_index.faces.Add({0, 1, 9});
  EXPECT_THAT(bad_index.Validate(),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("face 1 refers to vertex 9")));
  Mesh nan = m;
  nan.positions(2, 1) = std::nan("");
  EXPECT_THAT(nan.Validate(), StatusIs(absl::StatusCode::kInvalidArgument,
                                       HasSubstr("vertex 2")));
  EXPECT_THAT(Mesh().Validate(), StatusIs(absl::StatusCode::kInvalidArgument,
                                          HasSubstr("no vertices")));
  // Offsets {0, 7, 4} over 4 corners: the last matches, the first face
  // would read past the corners (a model file found by fuzzing).
  Mesh past_end = m;
  past_end.faces.offsets = {0, 7, 4};
  EXPECT_THAT(past_end.Validate(),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("face 0 ends at corner 7 but there are 4")));
}

TEST(MeshTest, RigValidationChecksShapes) {
  Rig rig;
  rig.neutral = QuadAndTriangle();
  rig.shapes.push_back({"jawOpen", rig.neutral.positions});
  EXPECT_OK(rig.Validate());
  rig.shapes.push_back({"short", Positions::Zero(3, 3)});
  EXPECT_THAT(rig.Validate(), StatusIs(absl::StatusCode::kInvalidArgument,
                                       HasSubstr("'short' has 3 vertices")));
}

TEST(MeshTest, TopologyHashIgnoresPositions) {
  Mesh a = QuadAndTriangle(), b = a;
  b.positions *= 2;
  EXPECT_EQ(TopologyHash(a.num_vertices(), a.faces),
            TopologyHash(b.num_vertices(), b.faces));
  EXPECT_NE(ContentHash(a), ContentHash(b));
  b.faces.Add({0, 1, 4});
  EXPECT_NE(TopologyHash(a.num_vertices(), a.faces),
            TopologyHash(b.num_vertices(), b.faces));
}

TEST(MeshTest, NormalsOfAPlanePointUp) {
  Mesh m = QuadAndTriangle();
  Positions n = VertexNormals(m.positions, Triangulate(m.faces));
  EXPECT_NEAR(n(0, 2), 1.0, 1e-12);
  EXPECT_EQ(n.row(5).norm(), 0.0);
}

}  // namespace
}  // namespace nfdt
