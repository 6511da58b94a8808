// Two-phase scale/shear skinning (paper, Section 4.2, Fig. 13).
#include "anim/two_phase_palette.h"
#include "demo/candy_wrapper.h"
#include "ref/skin.h"

#include "support/random.h"

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

using namespace cs;

namespace {

// The candy-wrapper cylinder as an arm: joint 0 (upper arm) at the start, joint 1 (forearm) at x = 1.
struct Arm {
  demo::CandyWrapper c = demo::make_candy_wrapper(41, 32, glm::dvec3(0.0, 0.5, 0.0));
  std::vector<int> parents = {-1, 0};
  std::vector<glm::dmat4> rest = {glm::translate(glm::dmat4(1.0), c.offset),
                                  glm::translate(glm::dmat4(1.0), glm::dvec3(1.0, 0.0, 0.0))};
};

glm::dmat4 rot(double angle, glm::dvec3 axis) { return glm::rotate(glm::dmat4(1.0), angle, axis); }

double max_diff(const std::vector<glm::dvec3>& a, const std::vector<glm::dvec3>& b) {
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, glm::length(a[i] - b[i]));
  return m;
}

}  // namespace

TEST(TwoPhase, WithRigidJointsEqualsDlb) {
  Arm arm;
  test::Rng rng(31);
  for (int i = 0; i < 20; ++i) {
    const std::vector<glm::dmat4> pose = {rot(rng.uniform(-2, 2), rng.unit3()), rot(rng.uniform(-2.5, 2.5), rng.unit3())};
    const std::vector<glm::dmat3> scale(2, glm::dmat3(1.0));
    const auto pal = anim::two_phase_palette(arm.parents, arm.rest, pose, scale);
    const auto two = ref::skin_two_phase(arm.c.mesh, pal.scale, pal.rigid);
    const auto dlb = ref::skin_dlb(arm.c.mesh, pal.rigid);
    EXPECT_LT(max_diff(two.positions, dlb.positions), 1e-12);
    EXPECT_LT(max_diff(two.normals, dlb.normals), 1e-12);
    EXPECT_LT(test::mat_distance(pal.scale[1], glm::dmat4(1.0)), 1e-12);
  }
}

TEST(TwoPhase, WithScaleOnlyJointsEqualsLbsOfTheScaleMatrices) {
  Arm arm;
  const std::vector<glm::dmat4> pose(2, glm::dmat4(1.0));
  const std::vector<glm::dmat3> scale = {glm::dmat3(glm::scale(glm::dmat4(1.0), glm::dvec3(1.3, 1.5, 0.8))),
                                         glm::dmat3(glm::scale(glm::dmat4(1.0), glm::dvec3(0.7, 1.2, 1.2)))};
  const auto pal = anim::two_phase_palette(arm.parents, arm.rest, pose, scale);
  const auto two = ref::skin_two_phase(arm.c.mesh, pal.scale, pal.rigid);
  const auto lbs = ref::skin_lbs(arm.c.mesh, pal.scale);
  EXPECT_LT(max_diff(two.positions, lbs.positions), 1e-12);
  EXPECT_LT(max_diff(two.normals, lbs.normals), 1e-12);
  // The scale is local to joint 0: its bone is elongated to 1.3, so the forearm tip (x = 2 at rest,
  // all weight on joint 1) moves rigidly by 0.3 and is scaled only by joint 1's own scale about x = 1.3.
  const glm::dvec3 tip = lbs.positions[arm.c.vertex(arm.c.rings - 1, 0)] - arm.c.offset;
  EXPECT_NEAR(tip.x, 1.3 + 0.7 * 1.0, 1e-12);
  EXPECT_NEAR(tip.y, 1.2, 1e-12);  // segment 0 sits at (x, 1, 0) at rest
}

// Fig. 13: a thickened upper arm bent and twisted at the elbow. Criterion: the enclosed volume of the
// two-phase result stays within 1 % of the volume of the scaled rest pose (what phase one makes;
// phase two is rigid per vertex), and is closer to it than LBS of the composed matrices C''C'.
TEST(TwoPhase, ScaledArmPreservesVolumeBetterThanLbs) {
  Arm arm;
  const std::vector<glm::dmat3> scale = {glm::dmat3(glm::scale(glm::dmat4(1.0), glm::dvec3(1.0, 1.6, 1.6))),
                                         glm::dmat3(1.0)};
  const std::vector<glm::dmat4> rest_pose(2, glm::dmat4(1.0));
  const std::vector<glm::dmat4> pose = {glm::dmat4(1.0),
                                        rot(glm::radians(100.0), glm::dvec3(0, 0, 1)) * rot(glm::radians(90.0), glm::dvec3(1, 0, 0))};
  const auto pal_rest = anim::two_phase_palette(arm.parents, arm.rest, rest_pose, scale);
  const auto pal = anim::two_phase_palette(arm.parents, arm.rest, pose, scale);
  const double v_scaled = demo::enclosed_volume(arm.c, ref::skin_lbs(arm.c.mesh, pal_rest.scale).positions);
  const double v_two = demo::enclosed_volume(arm.c, ref::skin_two_phase(arm.c.mesh, pal.scale, pal.rigid).positions);
  const double v_lbs = demo::enclosed_volume(arm.c, ref::skin_lbs(arm.c.mesh, pal.composed).positions);
  const double e_two = std::abs(v_two / v_scaled - 1.0), e_lbs = std::abs(v_lbs / v_scaled - 1.0);
  std::printf("scaled arm volume: rest %.4f, two-phase %.4f (%.2f %%), LBS %.4f (%.2f %%)\n", v_scaled, v_two,
              100 * e_two, v_lbs, 100 * e_lbs);
  EXPECT_LT(e_two, 0.01);
  EXPECT_LT(e_two, 0.1 * e_lbs);  // measured: about 0.05 % against 15 %
}

TEST(TwoPhase, PaletteRejectsBadSkeletons) {
  Arm arm;
  const std::vector<glm::dmat4> pose(2, glm::dmat4(1.0));
  const std::vector<glm::dmat3> scale(2, glm::dmat3(1.0));
  const std::vector<int> wrong_order = {1, -1};
  EXPECT_THROW(anim::two_phase_palette(wrong_order, arm.rest, pose, scale), std::invalid_argument);
  std::vector<glm::dmat4> scaled_pose = pose;
  scaled_pose[1] = glm::scale(glm::dmat4(1.0), glm::dvec3(2.0));
  try {
    anim::two_phase_palette(arm.parents, arm.rest, scaled_pose, scale);
    FAIL() << "a scaled joint transform must be rejected (scale goes in local_scale)";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("joint 1"), std::string::npos) << e.what();
  }
  // A precomputed A^-1 of another skeleton's size, and a child before its parent named by joint.
  const std::vector<glm::dmat4> one_inverse(1, glm::dmat4(1.0));
  EXPECT_THROW(anim::two_phase_palette(arm.parents, arm.rest, pose, scale, false, one_inverse), std::invalid_argument);
  try {
    anim::rest_absolute_inverse(wrong_order, arm.rest);
    FAIL() << "a child before its parent must be rejected";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("joint 0 comes before its parent 1"), std::string::npos) << e.what();
  }
}

// The per-frame path (no validation, A^-1 precomputed once per skeleton) gives the validated
// path's palette.
TEST(TwoPhase, PrecomputedRestInverseGivesTheSamePalette) {
  Arm arm;
  std::vector<glm::dmat4> pose(2, glm::dmat4(1.0));
  pose[1] = glm::rotate(glm::dmat4(1.0), 0.7, glm::dvec3(0, 0, 1));
  std::vector<glm::dmat3> scale(2, glm::dmat3(1.0));
  scale[0] = glm::dmat3(glm::dvec3(1.3, 0, 0), glm::dvec3(0, 0.8, 0), glm::dvec3(0, 0, 1.1));
  const auto a_inv = anim::rest_absolute_inverse(arm.parents, arm.rest);
  // A_0 = R_0, A_1 = R_0 R_1 (arm.parents: {-1, 0}).
  EXPECT_LT(test::mat_distance(a_inv[0] * arm.rest[0], glm::dmat4(1.0)), 1e-12);
  EXPECT_LT(test::mat_distance(a_inv[1] * arm.rest[0] * arm.rest[1], glm::dmat4(1.0)), 1e-12);
  const auto checked = anim::two_phase_palette(arm.parents, arm.rest, pose, scale);
  const auto fast = anim::two_phase_palette(arm.parents, arm.rest, pose, scale, false, a_inv);
  EXPECT_TRUE(fast.composed.empty());
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_LT(test::mat_distance(fast.scale[i], checked.scale[i]), 1e-12) << i;
    EXPECT_LT(test::dq_distance_signless(fast.rigid[i], checked.rigid[i]), 1e-12) << i;
  }
}
