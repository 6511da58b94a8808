#include "dq/dq.h"

#include "support/random.h"

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

using namespace cs;
using cs::test::kExact;
using cs::test::kTight;

namespace {
glm::dmat4 rigid_matrix(const dq::Quat<double>& r, const glm::dvec3& t) {
  glm::dmat4 m(glm::mat3_cast(r));
  m[3] = glm::dvec4(t, 1.0);
  return m;
}
}  // namespace

// Jia, Example 1: (a,0,0) rotated by 2pi/3 about (1,1,1), then translated by (0,0,b), gives (0,a,b).
TEST(DualQuat, JiaExample1RotateThenTranslate) {
  const double a = 2.5, b = -1.25;
  const dq::Quat<double> r = glm::angleAxis(2.0 * glm::pi<double>() / 3.0, glm::normalize(glm::dvec3(1, 1, 1)));
  EXPECT_NEAR(r.w, 0.5, kExact);
  EXPECT_NEAR(r.x, 0.5, kExact);
  const auto s = dq::from_rotation_translation(r, glm::dvec3(0, 0, b));
  for (const glm::dvec3& p : {dq::transform_point(s, glm::dvec3(a, 0, 0)), dq::transform_point_sandwich(s, glm::dvec3(a, 0, 0))}) {
    EXPECT_NEAR(p.x, 0.0, kExact);
    EXPECT_NEAR(p.y, a, kExact);
    EXPECT_NEAR(p.z, b, kExact);
  }
  // r v r* = a j exactly.
  const glm::dvec3 rv = dq::rotate_vector(r, glm::dvec3(a, 0, 0));
  EXPECT_NEAR(rv.y, a, kExact);
}

// Jia, Eq. 26-27: the translate-first form r + eps/2 r t gives R(v + t).
TEST(DualQuat, JiaTranslateFirstGivesRotationOfSum) {
  test::Rng rng(1);
  for (int i = 0; i < 100; ++i) {
    const auto r = rng.rotation();
    const glm::dvec3 t = rng.vec3(4), v = rng.vec3(4);
    const auto z = dq::from_translation_rotation(t, r);
    const glm::dvec3 want = glm::mat3_cast(r) * (v + t);
    EXPECT_LT(glm::length(dq::transform_point(z, v) - want), kTight);
    EXPECT_LT(glm::length(dq::transform_point_sandwich(z, v) - want), kTight);
  }
}

TEST(DualQuat, MatrixRoundTripAndTranslationExtraction) {
  test::Rng rng(2);
  for (int i = 0; i < 500; ++i) {
    const auto r = rng.rotation();
    const glm::dvec3 t = rng.vec3(10);
    const glm::dmat4 m = rigid_matrix(r, t);
    const auto got = dq::from_rigid_matrix(m);
    ASSERT_TRUE(got.dq) << got.error;
    EXPECT_TRUE(dq::is_unit(*got.dq, kTight));
    EXPECT_GE(got.dq->real.w, 0.0);
    EXPECT_LT(glm::length(dq::translation(*got.dq) - t), kTight);  // t = 2 qe q0* (Jia, Eq. 24)
    EXPECT_LT(test::mat_distance(dq::to_matrix(*got.dq), m), kTight);
    const auto from3x4 = dq::from_rigid_matrix(glm::dmat4x3(m));
    ASSERT_TRUE(from3x4.dq) << from3x4.error;
    EXPECT_LT(test::dq_distance(*from3x4.dq, *got.dq), kTight);
    const glm::dvec3 v = rng.vec3(3);
    EXPECT_LT(glm::length(dq::transform_point(*got.dq, v) - glm::dvec3(m * glm::dvec4(v, 1))), kTight);
  }
}

TEST(DualQuat, ProductIsMatrixComposition) {
  test::Rng rng(3);
  for (int i = 0; i < 300; ++i) {
    const auto a = rng.rigid(), b = rng.rigid();
    EXPECT_LT(test::mat_distance(dq::to_matrix(a * b), dq::to_matrix(a) * dq::to_matrix(b)), kTight);
  }
}

// The rotation-translation form (what the pose evaluation composes along joint chains) is the dual
// quaternion's transform: its product is the dual quaternion product, and the round trips are exact
// to rounding; a product order swapped fails.
TEST(DualQuat, RigidTransformComposesAsTheDualQuaternion) {
  test::Rng rng(4);
  for (int i = 0; i < 300; ++i) {
    const auto a = rng.rigid(), b = rng.rigid();
    const dq::RigidTransform<double> ra = dq::to_rigid(a), rb = dq::to_rigid(b);
    EXPECT_LT(test::dq_distance(dq::to_dualquat(ra), a), kExact);
    EXPECT_LT(test::dq_distance(dq::to_dualquat(ra * rb), a * b), kExact);
    EXPECT_LT(test::dq_distance(dq::to_dualquat(ra), dq::from_rotation_translation(ra.r, ra.t)), kExact);
    EXPECT_GT(test::dq_distance(dq::to_dualquat(rb * ra), a * b), 1e-6);
  }
}

TEST(DualQuat, NonRigidMatricesAreReported) {
  glm::dmat4 scaled = glm::scale(glm::dmat4(1.0), glm::dvec3(1, 2, 1));
  auto r = dq::from_rigid_matrix(scaled);
  EXPECT_FALSE(r.dq);
  EXPECT_NE(r.error.find("scale or shear"), std::string::npos) << r.error;

  glm::dmat4 mirror = glm::scale(glm::dmat4(1.0), glm::dvec3(-1, 1, 1));
  r = dq::from_rigid_matrix(mirror);
  EXPECT_FALSE(r.dq);
  EXPECT_NE(r.error.find("reflection"), std::string::npos) << r.error;

  glm::dmat4 projective(1.0);
  projective[0][3] = 0.5;
  r = dq::from_rigid_matrix(projective);
  EXPECT_FALSE(r.dq);
  EXPECT_NE(r.error.find("last row"), std::string::npos) << r.error;

  glm::dmat4 nan(1.0);
  nan[3][1] = std::numeric_limits<double>::quiet_NaN();
  r = dq::from_rigid_matrix(nan);
  EXPECT_FALSE(r.dq);
  EXPECT_NE(r.error.find("non-finite"), std::string::npos) << r.error;
}

// Jia, Section 5: each conjugate is an involution and reverses products (* and <>) or keeps order (.).
TEST(DualQuat, ConjugateIdentities) {
  test::Rng rng(4);
  for (int i = 0; i < 200; ++i) {
    const auto a = rng.rigid(), b = rng.rigid();
    EXPECT_LT(test::dq_distance(dq::conjugate_quat(dq::conjugate_quat(a)), a), kExact);
    EXPECT_LT(test::dq_distance(dq::conjugate_dual(dq::conjugate_dual(a)), a), kExact);
    EXPECT_LT(test::dq_distance(dq::conjugate_both(dq::conjugate_both(a)), a), kExact);
    EXPECT_LT(test::dq_distance(dq::conjugate_quat(a * b), dq::conjugate_quat(b) * dq::conjugate_quat(a)), kTight);
    EXPECT_LT(test::dq_distance(dq::conjugate_both(a * b), dq::conjugate_both(b) * dq::conjugate_both(a)), kTight);
    EXPECT_LT(test::dq_distance(dq::conjugate_dual(a * b), dq::conjugate_dual(a) * dq::conjugate_dual(b)), kTight);
    // unit: sigma sigma* = 1 (Jia, Section 6)
    EXPECT_LT(test::dq_distance(a * dq::conjugate_quat(a), dq::identity<double>()), kTight);
    // sigma sigma<>: real part scalar, dual part vector (Jia, after Eq. 19)
    const auto p = a * dq::conjugate_both(a);
    EXPECT_LT(glm::length(dq::vec(p.real)), kTight);
    EXPECT_NEAR(p.dual.w, 0.0, kTight);
  }
}

TEST(DualQuat, NormInverseNormalizeOnNonUnitInput) {
  test::Rng rng(5);
  for (int i = 0; i < 200; ++i) {
    const auto u = rng.rigid();
    // A general non-unit dual quaternion: scale by a dual number (s + eps e).
    const double s = rng.uniform(0.3, 3.0), e = rng.uniform(-2, 2);
    const dq::dualquatd q(u.real * s, u.dual * s + u.real * e);
    const auto n = dq::norm(q);
    EXPECT_NEAR(n.real, s, kTight);
    EXPECT_NEAR(n.dual, e, kTight);
    EXPECT_LT(test::dq_distance(q * dq::inverse(q), dq::identity<double>()), kTight);
    EXPECT_LT(test::dq_distance(dq::inverse(q) * q, dq::identity<double>()), kTight);
    EXPECT_LT(test::dq_distance(dq::normalize(q), u), kTight);
    EXPECT_TRUE(dq::is_unit(dq::normalize(q), kTight));
    EXPECT_FALSE(dq::is_unit(q, 1e-3));
  }
}

// Jia, Section 8.1: lines transform by sigma l sigma*, matching the direct computation.
TEST(DualQuat, LineTransformInPluckerCoordinates) {
  test::Rng rng(6);
  for (int i = 0; i < 200; ++i) {
    const auto s = rng.rigid();
    const glm::dvec3 p = rng.vec3(3), d = rng.unit3();
    const auto got = dq::transform_line(s, dq::line_through(p, d));
    const auto want = dq::line_through(dq::transform_point(s, p), dq::rotate_vector(s.real, d));
    EXPECT_LT(glm::length(got.direction - want.direction), kTight);
    EXPECT_LT(glm::length(got.moment - want.moment), kTight);
  }
}

TEST(DualQuat, FloatInstantiationAgreesWithDouble) {
  test::Rng rng(7);
  for (int i = 0; i < 100; ++i) {
    const auto d = rng.rigid();
    const dq::dualquatf f(d);
    const glm::dvec3 v = rng.vec3(2);
    const glm::vec3 pf = dq::transform_point(f, glm::vec3(v));
    EXPECT_LT(glm::length(glm::dvec3(pf) - dq::transform_point(d, v)), 1e-4);
    EXPECT_TRUE(dq::is_unit(dq::normalize(f * 2.0f), 1e-5f));
  }
}
