// The split of a skinning matrix into a scale phase about the joint's bind position and a rigid
// phase (skin/scale_split.h): exact for any affine matrix, and the path it chooses.
#include "skin/scale_split.h"
#include "dq/blend.h"

#include "support/random.h"

#include <glm/gtc/matrix_transform.hpp>
#include <gtest/gtest.h>

using namespace cs;

namespace {
glm::dvec3 apply_split(const dq::dualquatd& x, const glm::dmat4& p, const glm::dvec3& v) {
  return dq::transform_point(x, glm::dvec3(p * glm::dvec4(v, 1.0)));
}
}  // namespace

TEST(ScaleSplit, NearestRotationOfARotationIsItself) {
  test::Rng rng(3);
  for (int k = 0; k < 500; ++k) {
    glm::dquat q = k % 4 == 0 ? glm::angleAxis(glm::pi<double>() - rng.uniform(0.0, 1e-3), rng.unit3()) : rng.rotation();
    if (q.w < 0) q = -q;
    const glm::dquat r = skin::nearest_rotation(glm::mat3_cast(q));
    EXPECT_LT(std::min(glm::length(glm::dvec4(r.x - q.x, r.y - q.y, r.z - q.z, r.w - q.w)),
                       glm::length(glm::dvec4(r.x + q.x, r.y + q.y, r.z + q.z, r.w + q.w))),
              1e-9)
        << k;
    // Scaled (any positive factor, per-axis too) the rotation is the polar one.
    const glm::dmat3 scaled = glm::mat3_cast(q) * glm::dmat3(glm::dvec3(3, 0, 0), glm::dvec3(0, 3, 0), glm::dvec3(0, 0, 3));
    EXPECT_LT(test::mat_distance(glm::dmat4(glm::mat3_cast(skin::nearest_rotation(scaled))), glm::dmat4(glm::mat3_cast(q))), 1e-9);
  }
}

// Rule 1: for any affine M (scales 1e-3 to 1e3, near-180-degree rotations, shear, mirrors) X P = M
// at every point, whatever the path, with R a proper rotation and, without a mirror, K = R^T L
// symmetric (a polar decomposition; a mirror's rotation is pulled towards its parent's instead).
TEST(ScaleSplit, RigidTimesScalePhaseIsTheMatrixForAnyAffine) {
  test::Rng rng(11);
  for (int k = 0; k < 2000; ++k) {
    const glm::dmat4 m = rng.affine();
    const glm::dvec3 c = rng.vec3(3.0);
    const skin::JointSplit s = skin::split_joint(m, c);
    EXPECT_NEAR(glm::length(s.rigid.r), 1.0, 1e-12);
    const glm::dmat3 k3 = s.scale;
    const double norm = std::max({std::abs(k3[0][0]), std::abs(k3[1][1]), std::abs(k3[2][2]), 1e-300});
    if (!s.mirrored) {
      EXPECT_LT(test::mat_distance(glm::dmat4(k3), glm::dmat4(glm::transpose(k3))) / norm, 1e-9) << k;
    }
    EXPECT_EQ(s.mirrored, glm::determinant(glm::dmat3(m)) < 0);
    glm::dmat4 p(s.scale);
    p[3] = glm::dvec4(c - s.scale * c, 1.0);
    const dq::dualquatd x = dq::to_dualquat(s.rigid);
    for (int t = 0; t < 4; ++t) {
      const glm::dvec3 v = rng.vec3(4.0);
      const glm::dvec3 want(m * glm::dvec4(v, 1.0));
      EXPECT_LT(glm::length(apply_split(x, p, v) - want), 1e-9 * (1.0 + glm::length(want))) << k;
    }
  }
}

// A mirror with equal singular values has no nearest rotation (every reflection axis ties); the
// mirrored joint takes the one nearest its parent joint's: at rest (parent identity) the identity,
// with the reflection in K; posed, the parent's rotation times the mirror's own rotation part.
TEST(ScaleSplit, MirrorTakesTheRotationNearestItsParents) {
  const glm::dvec3 c(0.2, 1.4, 0.1);
  for (const glm::dvec3& axis : {glm::dvec3(1, 0, 0), glm::dvec3(0, 1, 0), glm::normalize(glm::dvec3(1, 2, 3))}) {
    const glm::dmat3 f = glm::dmat3(1.0) - 2.0 * glm::outerProduct(axis, axis);  // a reflection
    const std::vector<glm::dmat4> m = {glm::dmat4(1.0), glm::dmat4(f)};
    const std::vector<glm::dvec3> bind = {c, c};
    const std::vector<int> parents = {-1, 0};
    skin::SplitPalette sp;
    skin::split_palette(m, bind, skin::ScalePath::kRigid, sp, parents);
    EXPECT_EQ(sp.path, skin::ScalePath::kGeneral);
    EXPECT_NEAR(std::abs(sp.rigid[1].real.w), 1.0, 1e-9) << "the identity";
    EXPECT_LT(test::mat_distance(sp.scale[1], glm::dmat4(glm::dmat3(f)) * glm::translate(glm::dmat4(1.0), -c) + glm::translate(glm::dmat4(1.0), c) - glm::dmat4(1.0)), 1e-9);
    // Posed: the parent and the mirrored child rotated alike by q; the child's rotation is q.
    const glm::dquat q = glm::angleAxis(2.5, glm::normalize(glm::dvec3(0.3, -1, 0.4)));
    const std::vector<glm::dmat4> posed = {glm::dmat4(glm::mat3_cast(q)), glm::dmat4(glm::mat3_cast(q) * f)};
    skin::split_palette(posed, bind, skin::ScalePath::kRigid, sp, parents);
    EXPECT_NEAR(std::abs(dq::dot4(sp.rigid[1].real, sp.rigid[0].real)), 1.0, 1e-9);
  }
}

TEST(ScaleSplit, PathFollowsTheMostGeneralJoint) {
  const glm::dvec3 c(0.3, 1.2, -0.4);
  const glm::dmat4 rigid = glm::rotate(glm::translate(glm::dmat4(1.0), glm::dvec3(1, 2, 3)), 2.0, glm::dvec3(0, 1, 0));
  EXPECT_EQ(skin::split_joint(rigid, c).path, skin::ScalePath::kRigid);
  EXPECT_EQ(skin::split_joint(glm::scale(rigid, glm::dvec3(1 + 5e-6)), c).path, skin::ScalePath::kRigid);  // an exporter's 1 +- 5e-6
  const auto u = skin::split_joint(glm::scale(rigid, glm::dvec3(0.01)), c);
  EXPECT_EQ(u.path, skin::ScalePath::kUniform);
  EXPECT_NEAR(u.uniform, 0.01, 1e-12);
  EXPECT_EQ(skin::split_joint(glm::scale(rigid, glm::dvec3(1, 1.5, 1)), c).path, skin::ScalePath::kGeneral);
  const auto mirror = skin::split_joint(glm::scale(rigid, glm::dvec3(-1, 1, 1)), c);
  EXPECT_EQ(mirror.path, skin::ScalePath::kGeneral);
  EXPECT_TRUE(mirror.mirrored);
  EXPECT_NE(skin::describe_split(mirror).find("mirror"), std::string::npos);
  const auto zero = skin::split_joint(glm::scale(rigid, glm::dvec3(1, 0, 1)), c);
  EXPECT_TRUE(zero.degenerate);
  EXPECT_NE(skin::describe_split(zero).find("singular"), std::string::npos);

  std::vector<glm::dmat4> pal = {rigid, glm::scale(rigid, glm::dvec3(0.01)), rigid};
  const std::vector<glm::dvec3> bind(3, c);
  skin::SplitPalette sp;
  skin::split_palette(pal, bind, skin::ScalePath::kRigid, sp);
  EXPECT_EQ(sp.path, skin::ScalePath::kUniform);
  EXPECT_EQ(sp.deciding_joint, 1);
  ASSERT_EQ(sp.uniform.size(), 3u);
  EXPECT_TRUE(sp.scale.empty());
  EXPECT_EQ(skin::path_reason(sp.deciding_joint, sp.deciding, "j1"), "uniform scale 0.01 on joint 'j1'");
  pal[2] = glm::scale(rigid, glm::dvec3(1, 0, 1));
  skin::split_palette(pal, bind, skin::ScalePath::kRigid, sp);
  EXPECT_EQ(sp.path, skin::ScalePath::kGeneral);
  EXPECT_EQ(sp.singular_joint, 2);
  pal = {rigid, rigid};
  skin::split_palette(std::span(pal), std::span(bind).first(2), skin::ScalePath::kRigid, sp);
  EXPECT_EQ(sp.path, skin::ScalePath::kRigid);
  EXPECT_EQ(skin::path_reason(sp.deciding_joint, sp.deciding, ""), "every joint's scale within 1e-05 of 1");
  skin::split_palette(std::span(pal), std::span(bind).first(2), skin::ScalePath::kGeneral, sp);  // raised by the caller
  EXPECT_EQ(sp.path, skin::ScalePath::kGeneral);
  EXPECT_EQ(sp.scale.size(), 2u);
}

// The choice of centre, measured on a bent limb far from the origin: an upper arm (unscaled, fixed)
// and a forearm scaled 1.5x about the elbow and bent 90 degrees there. The elbow vertex, weighted
// half and half, should stay at the elbow as LBS keeps it. Scaled about the bind position it does
// (the rigid parts are the upper arm's identity and a rotation about the elbow). Scaled about the
// model origin (a plain polar split of M) the forearm's rigid part carries the scale's translation,
// and the half-way screw misplaces the elbow by a distance that grows with the arm's distance from
// the origin.
TEST(ScaleSplit, AboutTheBindPositionKeepsABentScaledElbowInPlace) {
  for (double far : {1.0, 10.0, 100.0}) {
    const glm::dvec3 elbow(far, 1.0, 0.0);
    const glm::dmat4 upper(1.0);
    const glm::dmat4 fore = glm::translate(glm::dmat4(1.0), elbow) * glm::rotate(glm::dmat4(1.0), glm::half_pi<double>(), glm::dvec3(0, 0, 1)) *
                            glm::scale(glm::dmat4(1.0), glm::dvec3(1.5)) * glm::translate(glm::dmat4(1.0), -elbow);
    const double w[2] = {0.5, 0.5};
    auto skin = [&](const glm::dvec3& cu, const glm::dvec3& cf) {
      const auto su = skin::split_joint(upper, cu), sf = skin::split_joint(fore, cf);
      const dq::dualquatd q[2] = {dq::to_dualquat(su.rigid), dq::to_dualquat(sf.rigid)};
      glm::dmat4 pu(su.scale), pf(sf.scale);
      pu[3] = glm::dvec4(cu - su.scale * cu, 1.0);
      pf[3] = glm::dvec4(cf - sf.scale * cf, 1.0);
      const glm::dmat4 p = pu * 0.5 + pf * 0.5;
      const auto b = dq::dlb<double>(std::span<const double>(w, 2), std::span<const dq::dualquatd>(q, 2));
      return dq::transform_point(b.q, glm::dvec3(p * glm::dvec4(elbow, 1.0)));
    };
    const glm::dvec3 lbs = glm::dvec3((upper * 0.5 + fore * 0.5) * glm::dvec4(elbow, 1.0));
    EXPECT_LT(glm::length(lbs - elbow), 1e-12);
    const glm::dvec3 shoulder(0.0, 1.0, 0.0);  // the upper arm's bind position
    EXPECT_LT(glm::length(skin(shoulder, elbow) - elbow), 1e-9) << "far " << far;
    const double drift = glm::length(skin(glm::dvec3(0.0), glm::dvec3(0.0)) - elbow);
    EXPECT_GT(drift, 0.05 * far) << "far " << far;
    std::printf("bent scaled elbow at %g from the origin: about the bind position 0, about the origin %.4g off\n", far, drift);
  }
}
