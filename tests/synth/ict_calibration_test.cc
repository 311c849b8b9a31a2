// The template's action units against a production ARKit rig: the ICT
// FaceKit's expression shapes (../shared, skipped when absent). Each unit's
// largest motion should be of the rig's size and the area it moves of the
// same order, so errors in mm mean what they would on a studio's head.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "Eigen/Geometry"
#include "core/base/files.h"
#include "core/io/mesh_io.h"
#include "core/synth/world.h"
#include "tests/testing/status_matchers.h"

namespace nfdt::synth {
namespace {

// Per-vertex area (mm^2) of the first `limit` vertices' faces.
std::vector<double> VertexAreas(const Positions& p, const PolygonFaces& faces,
                                int limit) {
  std::vector<double> area(p.rows(), 0.0);
  const Triangles tri = Triangulate(faces);
  for (int t = 0; t < tri.rows(); ++t) {
    if (tri.row(t).maxCoeff() >= limit) continue;
    const Eigen::Vector3d a = p.row(tri(t, 0)), b = p.row(tri(t, 1)),
                          c = p.row(tri(t, 2));
    const double third = 0.5 * (b - a).cross(c - a).norm() / 3;
    for (int j = 0; j < 3; ++j) area[tri(t, j)] += third;
  }
  return area;
}

struct Motion {
  double max_mm = 0;
  double volume = 0;  // integral of |displacement| over the area, mm^3
};
Motion Measure(const Positions& neutral, const Positions& shape,
               const std::vector<double>& area, int limit) {
  Motion m;
  for (int i = 0; i < limit; ++i) {
    const double d = (shape.row(i) - neutral.row(i)).norm();
    m.max_mm = std::max(m.max_mm, d);
    m.volume += d * area[i];
  }
  return m;
}

// Each unit of `set` against the kit's shape of the same name (or its left
// and right shapes together); mouthClose, which the kit and ARKit define as
// what closes the lips over an open jaw, is measured alone as the kit's is.
void ExpectUnitsMoveLikeTheKit(UnitSet set) {
  const std::string shared = ::nfdt::testing::SharedDataDir();
  const std::string dir = shared + "/ict-facekit";
  if (shared.empty() || !FileExists(dir + "/generic_neutral_mesh.obj")) {
    GTEST_SKIP() << "ICT FaceKit not found under SharedDataDir()/ict-facekit "
                    "(set NFDT_SHARED_DATA_DIR); skipping";
  }
  constexpr int kFaceVertices = 9409;  // the kit's face area: 0-9408
  constexpr double kCmToMm = 10;
  ASSERT_OK_AND_ASSIGN(Mesh ict, ReadMesh(dir + "/generic_neutral_mesh.obj"));
  ict.positions *= kCmToMm;
  const std::vector<double> ict_area =
      VertexAreas(ict.positions, ict.faces, kFaceVertices);
  double ict_total = 0;
  for (int i = 0; i < kFaceVertices; ++i) ict_total += ict_area[i];

  WorldOptions o;
  o.subjects = 0;
  o.heldout = 0;
  o.eval_subjects = 0;
  o.units = set;
  const World world(o);
  const FaceModel& tmpl = world.template_model();
  const int nv = tmpl.num_vertices();
  const std::vector<double> area =
      VertexAreas(tmpl.neutral(), world.regular().faces, nv);
  double total = 0;
  for (double a : area) total += a;

  std::vector<double> max_ratios, density_ratios;
  for (const std::string& name : ActionUnitNames(set)) {
    // Ours may be one unit where the kit has a left and a right shape.
    std::vector<std::string> kit = {name};
    if (!FileExists(dir + "/" + name + ".obj"))
      kit = {name + "_L", name + "_R"};
    Motion theirs;
    for (const std::string& k : kit) {
      ASSERT_OK_AND_ASSIGN(Mesh shape, ReadMesh(dir + "/" + k + ".obj"));
      shape.positions *= kCmToMm;
      const Motion m =
          Measure(ict.positions, shape.positions, ict_area, kFaceVertices);
      theirs.max_mm = std::max(theirs.max_mm, m.max_mm);
      theirs.volume += m.volume;
    }
    Activations a = Activations::Zero(NumActionUnits(set));
    a(FindActionUnit(name, set)) = 1;
    const Motion ours = Measure(tmpl.neutral(), tmpl.Evaluate(a), area, nv);
    const double max_ratio = ours.max_mm / theirs.max_mm;
    // Mean motion per unit of face area, so the kit's larger face region
    // (it reaches further onto the neck) does not count against us.
    const double density_ratio =
        (ours.volume / total) / (theirs.volume / ict_total);
    std::printf(
        "%-15s max %5.1f mm (kit %5.1f, x%.2f)  mean over the face "
        "x%.2f of the kit's\n",
        name.c_str(), ours.max_mm, theirs.max_mm, max_ratio, density_ratio);
    EXPECT_GT(max_ratio, 0.5) << name;
    EXPECT_LT(max_ratio, 2.5) << name;
    max_ratios.push_back(max_ratio);
    density_ratios.push_back(density_ratio);
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  std::printf("median: max x%.2f, mean over the face x%.2f\n",
              median(max_ratios), median(density_ratios));
  EXPECT_GT(median(max_ratios), 0.75);
  EXPECT_LT(median(max_ratios), 1.33);
  EXPECT_GT(median(density_ratios), 0.6);
  EXPECT_LT(median(density_ratios), 1.67);
}

TEST(IctCalibrationTest, ActionUnitsMoveLikeAProductionRig) {
  ExpectUnitsMoveLikeTheKit(UnitSet::kCore);
}

TEST(IctCalibrationTest, TheArkitSetsUnitsMoveLikeAProductionRig) {
  ExpectUnitsMoveLikeTheKit(UnitSet::kArkit);
}

}  // namespace
}  // namespace nfdt::synth
