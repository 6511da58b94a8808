#include "dq/blend.h"

#include "support/random.h"

#include <gtest/gtest.h>

#include <vector>

using namespace cs;
using cs::test::kTight;

namespace {
std::vector<double> convex_weights(test::Rng& rng, int n) {
  std::vector<double> w(static_cast<std::size_t>(n));
  double s = 0;
  for (auto& x : w) s += (x = rng.uniform(0.05, 1.0));
  for (auto& x : w) x /= s;
  return w;
}
dq::dualquatd blend(const std::vector<double>& w, const std::vector<dq::dualquatd>& q) {
  return dq::dlb<double>(w, q).q;
}
}  // namespace

// Lemma 2: DLB is left- and right-invariant.
TEST(Dlb, Lemma2BiInvariance) {
  test::Rng rng(21);
  for (int i = 0; i < 1000; ++i) {
    const int n = 2 + int(rng.uniform() * 4);
    std::vector<dq::dualquatd> q, lq, rq;
    const auto p = rng.rigid();
    for (int k = 0; k < n; ++k) {
      q.push_back(rng.rigid());
      lq.push_back(p * q.back());
      rq.push_back(q.back() * p);
    }
    const auto w = convex_weights(rng, n);
    const auto b = blend(w, q);
    EXPECT_LT(test::dq_distance_signless(blend(w, lq), p * b), 1e-9);
    EXPECT_LT(test::dq_distance_signless(blend(w, rq), b * p), 1e-9);
    EXPECT_TRUE(dq::is_unit(b, kTight));
  }
}

// Lemma 5: whenever brute force over all 2^n sign choices finds a valid sequence (Eq. 16), so does
// Algorithm 2.
TEST(Dlb, Lemma5AlgorithmTwoFindsAValidSequence) {
  test::Rng rng(22);
  int with_valid = 0, without_valid = 0;
  auto valid = [](const std::vector<dq::Quat<double>>& q, unsigned signs) {
    for (std::size_t h = 0; h < q.size(); ++h)
      for (std::size_t i = h + 1; i < q.size(); ++i) {
        const double sh = (signs >> h) & 1u ? -1.0 : 1.0, si = (signs >> i) & 1u ? -1.0 : 1.0;
        if (sh * si * dq::dot4(q[h], q[i]) < 0) return false;
      }
    return true;
  };
  for (int t = 0; t < 20000; ++t) {
    const int n = 2 + int(rng.uniform() * 3);  // 2..4
    // Quaternions spread around a centre by a random amount, with random signs: spread 0 gives
    // (almost) always a valid sequence, large spreads often none.
    const auto centre = rng.rotation();
    const double spread = rng.uniform(0.0, 2.5);
    std::vector<dq::Quat<double>> q;
    for (int k = 0; k < n; ++k) {
      dq::Quat<double> x = centre + dq::Quat<double>(rng.normal(), rng.normal(), rng.normal(), rng.normal()) * spread;
      x = glm::normalize(x);
      q.push_back(rng.uniform() < 0.5 ? -x : x);
    }
    bool any = false;
    for (unsigned s = 0; s < (1u << n) && !any; ++s) any = valid(q, s);
    const auto alg = dq::antipodal_signs<double>(q);
    unsigned alg_bits = 0;
    for (int k = 0; k < n; ++k) alg_bits |= alg[std::size_t(k)] ? (1u << k) : 0u;
    EXPECT_FALSE(alg[0]);
    if (any) {
      ++with_valid;
      EXPECT_TRUE(valid(q, alg_bits)) << "trial " << t;
    } else {
      ++without_valid;
    }
  }
  // Both cases were exercised.
  EXPECT_GT(with_valid, 5000);
  EXPECT_GT(without_valid, 500);
}

// Section 3.4: DLB and ScLERP of two transforms differ by less than 8.15 degrees in rotation angle and
// less than 15.1 % of the relative translation. The sampled maximum must come within 10 % of 8.15
// degrees, so the sampling reaches the hard cases (angles near pi, t near 1/4).
TEST(Dlb, Section34BoundsAgainstScLerp) {
  test::Rng rng(23);
  double max_angle = 0, max_trans = 0;
  const double bound_angle = glm::radians(8.15), bound_trans = 0.151;
  for (int i = 0; i < 200000; ++i) {
    const auto q1 = rng.rigid(), q2 = rng.rigid(3.0);
    const double t = rng.uniform();
    auto d = q2 * dq::conjugate_quat(q1);
    if (d.real.w < 0) d = -d;  // both blends take the short way
    const std::vector<dq::dualquatd> pair = {dq::identity<double>(), d};
    const auto b = blend({1 - t, t}, pair);
    const auto sc = dq::pow(d, t);
    const auto sd = dq::to_screw(d), sb = dq::to_screw(b), ss = dq::to_screw(sc);
    const double da = std::abs(sb.theta - ss.theta);
    EXPECT_LT(da, bound_angle) << "theta " << sd.theta << " t " << t;
    max_angle = std::max(max_angle, da);
    if (std::abs(sd.d) > 1e-3 && std::sin(sd.theta / 2) > 1e-3) {
      // Same axis for both (Section 3.4), so compare the translations along it.
      const double sign = glm::dot(sb.axis, ss.axis) < 0 ? -1.0 : 1.0;
      const double dt = std::abs(sign * sb.d - ss.d) / std::abs(sd.d);
      EXPECT_LT(dt, bound_trans);
      max_trans = std::max(max_trans, dt);
    }
  }
  EXPECT_GT(max_angle, 0.9 * bound_angle) << "sampled max " << glm::degrees(max_angle) << " deg";
  RecordProperty("max_angle_deg", std::to_string(glm::degrees(max_angle)));
  RecordProperty("max_translation_fraction", std::to_string(max_trans));
  std::printf("Section 3.4 sampled maxima: %.4f deg (bound 8.15), %.4f of the translation (bound 0.151)\n",
              glm::degrees(max_angle), max_trans);
}

TEST(Dib, EqualsScLerpForTwo) {
  test::Rng rng(24);
  for (int i = 0; i < 500; ++i) {
    const auto q1 = rng.rigid(), q2 = rng.rigid();
    const double t = rng.uniform();
    const std::vector<dq::dualquatd> q = {q1, q2};
    const auto r = dq::dib<double>(std::vector<double>{1 - t, t}, q);
    EXPECT_TRUE(r.converged);
    EXPECT_LT(test::dq_distance_signless(r.q, dq::sclerp(t, q1, q2)), 1e-8);
  }
}

TEST(Dib, ConvergesToAUnitDualQuaternionForMore) {
  test::Rng rng(25);
  int max_iter = 0;
  for (int i = 0; i < 500; ++i) {
    const int n = 3 + int(rng.uniform() * 6);  // 3..8
    std::vector<dq::dualquatd> q;
    // Spread like skinning joints: within about 120 degrees of each other.
    const auto base = rng.rigid();
    for (int k = 0; k < n; ++k) {
      const auto rel = dq::from_rotation_translation(
          glm::angleAxis(rng.uniform(-1.0, 1.0), rng.unit3()), rng.vec3(1.0));
      q.push_back(base * rel);
    }
    const auto w = convex_weights(rng, n);
    dq::DibOptions opt;
    opt.precision = 1e-10;
    const auto r = dq::dib<double>(w, q, opt);
    EXPECT_TRUE(r.converged);
    EXPECT_TRUE(dq::is_unit(r.q, kTight));
    max_iter = std::max(max_iter, r.iterations);
    // At the fixed point the weighted sum of logs vanishes.
    dq::dualquatd x(dq::Quat<double>(0, 0, 0, 0), dq::Quat<double>(0, 0, 0, 0));
    for (int k = 0; k < n; ++k) {
      auto rel = dq::conjugate_quat(r.q) * q[std::size_t(k)];
      if (rel.real.w < 0) rel = -rel;
      const auto l = dq::log(rel);
      x.real += l.real * w[std::size_t(k)];
      x.dual += l.dual * w[std::size_t(k)];
    }
    EXPECT_LT(std::sqrt(dq::dot4(x.real, x.real) + dq::dot4(x.dual, x.dual)), 1e-9);
  }
  EXPECT_LE(max_iter, 20);
}

TEST(Dib, IterationCapIsHonoured) {
  test::Rng rng(26);
  std::vector<dq::dualquatd> q = {rng.rigid(), rng.rigid(), rng.rigid()};
  dq::DibOptions opt;
  opt.precision = 0.0;  // never reached
  opt.max_iterations = 3;
  const auto r = dq::dib<double>(std::vector<double>{0.2, 0.3, 0.5}, q, opt);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.iterations, 3);
  EXPECT_TRUE(dq::is_unit(r.q, kTight));
}

TEST(Dlb, DegenerateBlendsFallBackToTheHeaviestInfluence) {
  test::Rng rng(27);
  const auto a = rng.rigid(), b = rng.rigid();
  // Weights summing to zero on the same transform.
  std::vector<dq::dualquatd> q = {a, a};
  auto r = dq::dlb<double>(std::vector<double>{0.5, -0.5}, q);
  EXPECT_TRUE(r.degenerate);
  EXPECT_TRUE(dq::is_unit(r.q, kTight));
  // Opposite signs cancelling when the signs are taken as given.
  q = {a, -a, b};
  r = dq::dlb<double>(std::vector<double>{0.5, 0.5, 0.0}, q, dq::Antipodality::kAsGiven);
  EXPECT_TRUE(r.degenerate);
  EXPECT_LT(test::dq_distance_signless(r.q, a), kTight);
  // The same input with per-vertex antipodality is fine.
  r = dq::dlb<double>(std::vector<double>{0.5, 0.5, 0.0}, q);
  EXPECT_FALSE(r.degenerate);
  EXPECT_LT(test::dq_distance_signless(r.q, a), kTight);
  // All-zero weights, and no influences at all.
  r = dq::dlb<double>(std::vector<double>{0.0, 0.0}, std::vector<dq::dualquatd>{a, b});
  EXPECT_TRUE(r.degenerate);
  EXPECT_TRUE(std::isfinite(r.q.real.w));
  r = dq::dlb<double>(std::span<const double>{}, std::span<const dq::dualquatd>{});
  EXPECT_LT(test::dq_distance(r.q, dq::identity<double>()), kTight);
}

TEST(Dlb, SignAgainstParent) {
  test::Rng rng(28);
  // A chain and a branch, listed children-first to check the order does not matter.
  const std::vector<int> parents = {3, 3, 0, -1, 1};
  std::vector<dq::dualquatd> q(parents.size());
  for (auto& x : q) x = rng.rigid();
  auto fixed = q;
  ASSERT_TRUE(dq::sign_against_parent<double>(parents, fixed));
  for (std::size_t i = 0; i < q.size(); ++i) {
    EXPECT_LT(test::dq_distance_signless(fixed[i], q[i]), kTight);  // same transforms
    if (parents[i] >= 0) {
      EXPECT_GE(dq::dot4(fixed[std::size_t(parents[i])].real, fixed[i].real), 0.0);
    }
  }
  EXPECT_LT(test::dq_distance(fixed[3], q[3]), kTight);  // the root keeps its sign
  const std::vector<int> cycle = {1, 2, 0};
  std::vector<dq::dualquatd> c(3, dq::identity<double>());
  EXPECT_FALSE(dq::sign_against_parent<double>(cycle, c));
  const std::vector<int> out_of_range = {-1, 7};
  std::vector<dq::dualquatd> o(2, dq::identity<double>());
  EXPECT_FALSE(dq::sign_against_parent<double>(out_of_range, o));
}
