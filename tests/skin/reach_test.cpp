// skin::within_reach, the Service's check against poses that overflow float in the kernels: its fast
// test of squares agrees with the bound joint_reach computes, on every palette kind and scale path,
// on both sides of kMaxReach and kMaxScale, and refuses what is not finite.
#include "dq/dq.h"
#include "skin/palette.h"

#include <gtest/gtest.h>
#include <glm/gtc/matrix_transform.hpp>

#include <limits>

namespace {

cs::skin::InstancePalette lbs(const glm::dmat4& m) {
  cs::skin::InstancePalette p;
  p.matrices = {m};
  return p;
}

cs::skin::InstancePalette rigid(const glm::dvec3& t, double angle) {
  cs::skin::InstancePalette p;
  const glm::dquat q = glm::angleAxis(angle, glm::normalize(glm::dvec3(1, 2, 3)));
  p.dqs = {cs::dq::from_rotation_translation(q, t)};
  return p;
}

void expect_agrees(const cs::skin::InstancePalette& p, double r, const char* what) {
  const auto e = cs::skin::joint_reach(p, 0, r);
  const bool within = e.distance <= cs::skin::kMaxReach && e.scale <= cs::skin::kMaxScale;
  EXPECT_EQ(cs::skin::within_reach(p, 0, r), within) << what << ": distance " << e.distance << " scale " << e.scale << " r " << r;
}

}  // namespace

TEST(Reach, TheFastTestAgreesWithTheBoundOnBothSidesOfTheLimits) {
  using cs::skin::kMaxReach;
  for (double f : {1e-3, 0.5, 0.9, 0.99, 1.01, 2.0, 1e3}) {
    const double d = f * kMaxReach;
    expect_agrees(lbs(glm::translate(glm::dmat4(1.0), glm::dvec3(d, 0, 0))), 1.0, "lbs translation");
    expect_agrees(lbs(glm::scale(glm::dmat4(1.0), glm::dvec3(1.0))), d / std::sqrt(3.0), "lbs vertex distance");
    expect_agrees(lbs(glm::scale(glm::dmat4(1.0), glm::dvec3(f * cs::skin::kMaxScale / std::sqrt(3.0)))), 1.0, "lbs scale");
    expect_agrees(rigid(glm::dvec3(0, d, 0), 0.7), 1.0, "rigid translation");
    expect_agrees(rigid(glm::dvec3(0, 0, 0), 2.0), d / std::sqrt(3.0), "rigid vertex distance");
    auto shared = rigid(glm::dvec3(1, 0, 0), 0.3);
    shared.path = cs::skin::ScalePath::kShared;
    shared.shared = f * 1e10;
    expect_agrees(shared, 1e20 / std::sqrt(3.0), "shared scale");
    auto uniform = rigid(glm::dvec3(1, 0, 0), 0.3);
    uniform.path = cs::skin::ScalePath::kUniform;
    uniform.uniform = {glm::dvec4(1.0, d, 0, 0)};
    expect_agrees(uniform, 1.0, "uniform offset");
  }
  // Ordinary poses pass; anything not finite is refused.
  EXPECT_TRUE(cs::skin::within_reach(rigid(glm::dvec3(1e3, -2e3, 5), 1.0), 0, 100.0));
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(cs::skin::within_reach(lbs(glm::translate(glm::dmat4(1.0), glm::dvec3(inf, 0, 0))), 0, 1.0));
  EXPECT_FALSE(cs::skin::within_reach(lbs(glm::translate(glm::dmat4(1.0), glm::dvec3(nan, 0, 0))), 0, 1.0));
  EXPECT_FALSE(cs::skin::within_reach(rigid(glm::dvec3(nan, 0, 0), 1.0), 0, 1.0));
}
