#include "dq/screw.h"

#include "support/random.h"

#include <gtest/gtest.h>

using namespace cs;
using cs::test::kTight;

TEST(Screw, RoundTripOnRandomRigidTransforms) {
  test::Rng rng(11);
  for (int i = 0; i < 1000; ++i) {
    const auto q = rng.rigid();
    const auto s = dq::to_screw(q);
    EXPECT_NEAR(glm::length(s.axis), 1.0, kTight);
    EXPECT_NEAR(glm::dot(s.axis, s.moment), 0.0, 1e-8);  // Plücker: s0 . s_eps = 0
    EXPECT_LT(test::dq_distance(dq::from_screw(s), q), 1e-8);
  }
}

// The screw's geometry: a point on the axis (s0 x s_eps is the closest one to the origin) moves by d
// along the axis, and the rotation angle is theta.
TEST(Screw, AxisPointsMoveAlongTheAxis) {
  test::Rng rng(12);
  for (int i = 0; i < 300; ++i) {
    const auto q = rng.rigid();
    const auto s = dq::to_screw(q);
    const glm::dvec3 on_axis = glm::cross(s.axis, s.moment) + s.axis * rng.uniform(-3, 3);
    EXPECT_LT(glm::length(dq::transform_point(q, on_axis) - (on_axis + s.axis * s.d)), 1e-8);
    const double angle = 2.0 * std::acos(std::clamp(std::abs(q.real.w), 0.0, 1.0));
    EXPECT_NEAR(std::min(s.theta, 2 * glm::pi<double>() - s.theta), angle, 1e-7);
  }
}

TEST(Screw, PureTranslationAndFullTurn) {
  const glm::dvec3 t(1.0, -2.0, 0.5);
  const auto q = dq::from_rotation_translation(dq::Quat<double>(1, 0, 0, 0), t);
  auto s = dq::to_screw(q);
  EXPECT_EQ(s.theta, 0.0);
  EXPECT_NEAR(s.d, glm::length(t), kTight);
  EXPECT_LT(glm::length(s.axis - glm::normalize(t)), kTight);
  EXPECT_LT(test::dq_distance(dq::from_screw(s), q), kTight);

  // theta = 2 pi: real part -1 (the same transform as q, with the other sign).
  const auto neg = -q;
  s = dq::to_screw(neg);
  EXPECT_NEAR(s.theta, 2 * glm::pi<double>(), kTight);
  EXPECT_LT(test::dq_distance(dq::from_screw(s), neg), kTight);
  EXPECT_LT(test::dq_distance(dq::exp(dq::log(neg)), neg), kTight);

  // The identity: no axis, no translation.
  s = dq::to_screw(dq::identity<double>());
  EXPECT_EQ(s.theta, 0.0);
  EXPECT_EQ(s.d, 0.0);
  EXPECT_LT(test::dq_distance(dq::from_screw(s), dq::identity<double>()), kTight);
}

TEST(Screw, ExpLogPowerScLerp) {
  test::Rng rng(13);
  for (int i = 0; i < 500; ++i) {
    auto q = rng.rigid();
    EXPECT_LT(test::dq_distance(dq::exp(dq::log(q)), q), 1e-8);
    EXPECT_TRUE(dq::is_unit(dq::exp(dq::log(q)), kTight));
    EXPECT_LT(test::dq_distance(dq::pow(q, 1.0), q), 1e-8);
    EXPECT_LT(test::dq_distance(dq::pow(q, 0.0), dq::identity<double>()), 1e-8);
    const auto h = dq::pow(q, 0.5);
    EXPECT_LT(test::dq_distance(h * h, q), 1e-8);
    const auto a = rng.rigid(), b = rng.rigid();
    EXPECT_LT(test::dq_distance_signless(dq::sclerp(0.0, a, b), a), 1e-8);
    EXPECT_LT(test::dq_distance_signless(dq::sclerp(1.0, a, b), b), 1e-8);
  }
  // exp near zero uses the series and stays unit.
  const dq::dualquatd tiny(dq::pure(glm::dvec3(1e-9, 0, 0)), dq::pure(glm::dvec3(0, 1, 0)));
  EXPECT_TRUE(dq::is_unit(dq::exp(tiny), kTight));
}
