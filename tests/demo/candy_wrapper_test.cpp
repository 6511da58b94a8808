// The paper's artefacts on the candy-wrapper arm: LBS collapse (Fig. 4), QLB drift about the origin
// (Fig. 6), and the flip of per-vertex antipodality past 180 degrees (Fig. 20).
#include "demo/candy_wrapper.h"
#include "ref/skin.h"

#include <gtest/gtest.h>

using namespace cs;

namespace {
constexpr double kRadiusKept = 1e-9;  // "DLB keeps its radius to 1e-9" (issue 01)
}

TEST(CandyWrapper, LbsCollapsesDlbKeepsTheRadius) {
  const auto c = demo::make_candy_wrapper(21, 24, glm::dvec3(0.0, 2.0, 0.0));
  const double half_turn = glm::pi<double>();
  const auto lbs = ref::skin_lbs(c.mesh, demo::twist_palette_matrices(c, half_turn));
  const auto dlb = ref::skin_dlb(c.mesh, demo::twist_palette(c, half_turn));
  const auto mid_lbs = demo::ring_stats(c, lbs.positions, c.middle_ring());
  EXPECT_LT(mid_lbs.mean_radius, 1e-9) << "LBS middle ring should collapse onto the axis";
  for (int r = 0; r < c.rings; ++r) {
    const auto st = demo::ring_stats(c, dlb.positions, r);
    EXPECT_NEAR(st.mean_radius, 1.0, kRadiusKept) << "ring " << r;
    EXPECT_LT(st.centre_drift, kRadiusKept) << "ring " << r;
    for (int s = 0; s < c.segments; ++s) {  // every vertex, not just the mean
      const glm::dvec3 p = dlb.positions[c.vertex(r, s)] - c.offset;
      EXPECT_NEAR(std::hypot(p.y, p.z), 1.0, kRadiusKept);
    }
  }
  EXPECT_EQ(ref::count_non_finite(lbs), 0u);  // collapsed normals fall back, never NaN
}

TEST(CandyWrapper, QlbDriftsWhenTheJointIsAwayFromTheOrigin) {
  const double twist = glm::radians(150.0);
  double previous_drift = -1.0;
  for (double offset : {0.0, 1.0, 3.0, 10.0}) {
    const auto c = demo::make_candy_wrapper(21, 24, glm::dvec3(0.0, offset, 0.0));
    const auto pal = demo::twist_palette(c, twist);
    const auto qlb = demo::ring_stats(c, ref::skin_qlb(c.mesh, pal).positions, c.middle_ring());
    const auto dlb = demo::ring_stats(c, ref::skin_dlb(c.mesh, pal).positions, c.middle_ring());
    EXPECT_LT(dlb.centre_drift, 1e-9) << "offset " << offset;  // DLB: coordinate-invariant (Lemma 2)
    if (offset == 0.0) EXPECT_LT(qlb.centre_drift, 1e-9);      // joint axis through the origin: no drift
    else EXPECT_GT(qlb.centre_drift, 0.5 * offset);             // grows with the distance (Fig. 6)
    EXPECT_GT(qlb.centre_drift, previous_drift);
    previous_drift = qlb.centre_drift;
  }
}

// Fig. 20: per-vertex antipodality takes the short way, so going from 179 to 181 degrees the middle
// ring jumps by about 180 degrees of rotation; LBS, which has no notion of the short way, moves
// smoothly. The test documents that behaviour: it is the paper's, not a bug.
TEST(CandyWrapper, FlippingBetween179And181Degrees) {
  const auto c = demo::make_candy_wrapper(21, 24);
  auto max_jump = [&](auto skin) {
    const auto a = skin(glm::radians(179.0)), b = skin(glm::radians(181.0));
    double m = 0;
    for (std::size_t v = 0; v < a.size(); ++v) m = std::max(m, glm::length(a[v] - b[v]));
    return m;
  };
  const double dlb = max_jump([&](double ang) { return ref::skin_dlb(c.mesh, demo::twist_palette(c, ang)).positions; });
  const double lbs = max_jump([&](double ang) { return ref::skin_lbs(c.mesh, demo::twist_palette_matrices(c, ang)).positions; });
  EXPECT_GT(dlb, 1.3) << "DLB should flip (the middle ring turns by about 180 degrees)";
  EXPECT_LT(lbs, 0.05) << "LBS should move continuously";
  std::printf("179 -> 181 deg: max vertex jump DLB %.4f, LBS %.4f (radius 1)\n", dlb, lbs);
}
