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

namespace {
// A random chain-and-branch skeleton of n joints (parents first) with skinning matrices that take
// `path`: rigid motions times nothing (rigid), one scale s (shared), a scale per joint (uniform) or
// any affine, mirrors included (general); bind positions up to 3 from the origin.
struct RandomRig {
  std::vector<glm::dmat4> m;
  std::vector<glm::dvec3> bind;
  std::vector<int> parents;
};
RandomRig random_rig(test::Rng& rng, std::size_t n, skin::ScalePath path) {
  RandomRig r;
  const double shared = std::exp(rng.uniform(std::log(1e-2), std::log(1e2)));
  for (std::size_t j = 0; j < n; ++j) {
    r.parents.push_back(j == 0 ? -1 : int(rng.uniform(0.0, double(j) - 1e-9)));
    r.bind.push_back(rng.vec3(3.0));
    glm::dmat4 m(glm::mat3_cast(rng.rotation()));
    m[3] = glm::dvec4(rng.vec3(5.0), 1.0);
    if (path == skin::ScalePath::kShared) m = m * glm::scale(glm::dmat4(1.0), glm::dvec3(shared));
    if (path == skin::ScalePath::kUniform) m = m * glm::scale(glm::dmat4(1.0), glm::dvec3(std::exp(rng.uniform(-3.0, 3.0))));
    if (path == skin::ScalePath::kGeneral) m = rng.affine();
    r.m.push_back(m);
  }
  return r;
}
}  // namespace

// Issue 14's rule, for every path the kernels take (and each raised to the more general ones): at
// every joint's bind position the joint's scale phase and its parent's agree (to rounding), a root's
// phase leaves the origin in place, and X_j P_j = M_j at any point (rule 1) with the path's K.
TEST(ScaleSplit, ScalePhasesAreContinuousAtEveryJoint) {
  test::Rng rng(14);
  const skin::ScalePath paths[] = {skin::ScalePath::kRigid, skin::ScalePath::kShared, skin::ScalePath::kUniform, skin::ScalePath::kGeneral};
  for (skin::ScalePath made : paths)
    for (skin::ScalePath at_least : paths) {
      if (at_least < made) continue;
      for (int trial = 0; trial < 40; ++trial) {
        const RandomRig r = random_rig(rng, 12, made);
        skin::SplitPalette sp;
        skin::split_palette(r.m, r.bind, at_least, sp, r.parents);
        ASSERT_GE(sp.path, at_least);
        ASSERT_EQ(sp.offset.size(), r.m.size());
        SCOPED_TRACE(std::string("made ") + skin::scale_path_name(made) + ", path " + skin::scale_path_name(sp.path));
        for (std::size_t j = 0; j < r.m.size(); ++j) {
          const glm::dvec3 e = r.bind[j];
          const double size = 1.0 + glm::length(glm::dvec3(r.m[j] * glm::dvec4(e, 1.0))) + glm::length(sp.phase(j, e));
          if (r.parents[j] < 0) {
            EXPECT_EQ(sp.phase(j, glm::dvec3(0.0)), glm::dvec3(0.0)) << "root " << j;
          } else {
            EXPECT_LT(glm::length(sp.phase(j, e) - sp.phase(std::size_t(r.parents[j]), e)), 1e-12 * size) << "joint " << j;
          }
          // Rule 1 with the path's phase: X_j(P_j(p)) = M_j p (exact on the general path; within the
          // path's tolerance of K_j elsewhere: the matrices here are built exactly on their path).
          const dq::dualquatd x = sp.rigid[j];
          for (int k = 0; k < 3; ++k) {
            const glm::dvec3 p = rng.vec3(4.0);
            const glm::dvec3 want(r.m[j] * glm::dvec4(p, 1.0));
            EXPECT_LT(glm::length(dq::transform_point(x, sp.phase(j, p)) - want), 1e-9 * (1.0 + glm::length(want))) << "joint " << j;
          }
          // What the kernels read carries the same phase.
          if (sp.path == skin::ScalePath::kGeneral) {
            EXPECT_LT(glm::length(glm::dvec3(sp.scale[j] * glm::dvec4(e, 1.0)) - sp.phase(j, e)), 1e-12 * size);
          }
          if (sp.path == skin::ScalePath::kUniform) {
            EXPECT_LT(glm::length(glm::dvec3(skin::uniform_matrix(sp.uniform[j]) * glm::dvec4(e, 1.0)) - sp.phase(j, e)), 1e-12 * size);
          }
        }
      }
    }
}

// Issue 14's torn case in two joints: a root scaled 0.01 (the armature) and a child stretched
// (0.013, 0.0088, 0.0088) and bent 60 degrees about its bind position, far from the origin. The
// vertex at the child's bind position, weighted half and half, is where both joints take it (LBS:
// M_parent e = M_child e): DLB of the split keeps it there (to rounding) with continuous phases;
// with the child's phase about its own bind position, as before issue 14, it lands 0.99 e away in
// rest units before the blend rotates it, orders of magnitude off.
TEST(ScaleSplit, AStretchedChildUnderAScaledArmatureBlendsInPlace) {
  const glm::dvec3 e(0.1, 0.55, 0.0);
  const glm::dmat4 root = glm::scale(glm::dmat4(1.0), glm::dvec3(0.01));
  const glm::dmat4 child = root * glm::translate(glm::dmat4(1.0), e) * glm::rotate(glm::dmat4(1.0), glm::radians(60.0), glm::dvec3(1, 0, 0)) *
                           glm::scale(glm::dmat4(1.0), glm::dvec3(0.88, 1.3, 0.88)) * glm::translate(glm::dmat4(1.0), -e);
  const std::vector<glm::dmat4> m = {root, child};
  const std::vector<glm::dvec3> bind = {glm::dvec3(0.0, 1.0, 0.0), e};
  const std::vector<int> parents = {-1, 0};
  skin::SplitPalette sp;
  skin::split_palette(m, bind, skin::ScalePath::kRigid, sp, parents);
  ASSERT_EQ(sp.path, skin::ScalePath::kGeneral);
  const glm::dvec3 want(root * glm::dvec4(e, 1.0));
  ASSERT_LT(glm::length(glm::dvec3(child * glm::dvec4(e, 1.0)) - want), 1e-15);
  const double w[2] = {0.5, 0.5};
  auto blend = [&](const glm::dmat4& p0, const glm::dmat4& p1) {
    const auto b = dq::dlb<double>(std::span<const double>(w, 2), std::span<const dq::dualquatd>(sp.rigid.data(), 2));
    return dq::transform_point(b.q, glm::dvec3((p0 * 0.5 + p1 * 0.5) * glm::dvec4(e, 1.0)));
  };
  const double continuous = glm::length(blend(sp.scale[0], sp.scale[1]) - want);
  EXPECT_LT(continuous, 1e-15);
  // The old phase of the child (about e) with the rigid part that makes it exact for one influence.
  const skin::JointSplit own = skin::split_joint(child, e);
  glm::dmat4 p_own(own.scale);
  p_own[3] = glm::dvec4(e - own.scale * e, 1.0);
  std::vector<dq::dualquatd> old = {sp.rigid[0], dq::to_dualquat(own.rigid)};
  const auto b = dq::dlb<double>(std::span<const double>(w, 2), std::span<const dq::dualquatd>(old.data(), 2));
  const double torn = glm::length(dq::transform_point(b.q, glm::dvec3((sp.scale[0] * 0.5 + p_own * 0.5) * glm::dvec4(e, 1.0))) - want);
  EXPECT_GT(torn, 10 * glm::length(want));  // the blend lands farther from the joint than the joint is from the origin
  std::printf("stretched child under 0.01: continuous phases %.2e off, own-centre phase %.3g off (the joint is %.3g from the origin)\n",
              continuous, torn, glm::length(want));
}

// A x100 joint with an exporter's rounding past the uniform tolerance (RobotExpressive's joint had
// singular values 100.00126 and 99.99998) takes the general path, and the reason prints enough digits
// to show why. One within it (1e-5 of the mean) stays uniform.
TEST(ScaleSplit, ANearlyUniformScaleSaysHowFarFromUniform) {
  const glm::dmat4 m = glm::scale(glm::rotate(glm::dmat4(1.0), 0.7, glm::dvec3(0, 1, 0)), glm::dvec3(100.0024, 100.0, 99.9988));
  const auto s = skin::split_joint(m, glm::dvec3(0.0));
  EXPECT_EQ(s.path, skin::ScalePath::kGeneral);
  const std::string why = skin::describe_split(s);
  EXPECT_NE(why.find("singular values 100.0024, 100, 99.9988: 2e-05 from their mean, beyond the 1e-05 of a uniform scale"), std::string::npos) << why;
  const glm::dmat4 near = glm::scale(glm::dmat4(1.0), glm::dvec3(100.00126, 100.00126, 99.99998));
  EXPECT_EQ(skin::split_joint(near, glm::dvec3(0.0)).path, skin::ScalePath::kUniform);
}
