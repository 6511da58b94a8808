// Blending of n rigid transforms: DLB (paper, Eq. 11) with the antipodality rules of Section 4.1,
// and DIB, the iterative exact blend (paper, Algorithm 3, Appendix B.1).
#pragma once

#include "dq/screw.h"
#include "kernels/abi.h"

#include <cstddef>
#include <span>
#include <vector>

namespace cs::dq {

// How DLB chooses the signs of its inputs.
enum class Antipodality {
  kPerVertex,    // Algorithm 2: negate q_i when <q_1.real, q_i.real> < 0 (the default)
  kAsGiven,      // use the signs as given (signs precomputed against the parent, Section 4.1)
};

// Algorithm 2: s_1 = 0, s_i = 1 when <q_1, q_i> < 0. Returns true at i when q_i is to be negated.
// Only the real parts matter. By Lemma 5 the result is a valid sequence (Eq. 16) whenever one exists.
template <class T> std::vector<bool> antipodal_signs(std::span<const Quat<T>> q) {
  std::vector<bool> s(q.size(), false);
  for (std::size_t i = 1; i < q.size(); ++i) s[i] = dot4(q[0], q[i]) < T(0);
  return s;
}

// Weighted sum b = sum w_i q_i (not normalised), signs per `mode`.
template <class T>
DualQuat<T> blend_sum(std::span<const T> w, std::span<const DualQuat<T>> q, Antipodality mode) {
  DualQuat<T> b(Quat<T>(T(0), T(0), T(0), T(0)), Quat<T>(T(0), T(0), T(0), T(0)));
  for (std::size_t i = 0; i < q.size(); ++i) {
    T wi = w[i];
    if (mode == Antipodality::kPerVertex && i > 0 && dot4(q[0].real, q[i].real) < T(0)) wi = -wi;
    b.real += q[i].real * wi;
    b.dual += q[i].dual * wi;
  }
  return b;
}

// A blended real part shorter than this times sum |w_i| is degenerate (opposite signs cancelling,
// weights summing to zero): DLB then falls back to the heaviest influence (largest |w_i|). The
// kernels' threshold (kernels/abi.h), so the reference and the kernels fall back on the same blends.
template <class T> constexpr T kDegenerateBlend = T(CS_DEGENERATE_BLEND);

// Index of the influence with the largest |w_i| (the first one on ties).
template <class T> std::size_t heaviest(std::span<const T> w) {
  std::size_t k = 0;
  for (std::size_t i = 1; i < w.size(); ++i)
    if (std::abs(w[i]) > std::abs(w[k])) k = i;
  return k;
}

// Result of a blend: the unit dual quaternion and whether the degenerate fallback was taken.
template <class T> struct Blended {
  DualQuat<T> q;
  bool degenerate{false};
};

// DLB(w; q_1..q_n) = b / ||b|| (Eq. 11). Weights need not be convex (negative weights are allowed, as
// in the paper). Empty input gives the identity. See kDegenerateBlend for the fallback.
template <class T>
Blended<T> dlb(std::span<const T> w, std::span<const DualQuat<T>> q, Antipodality mode = Antipodality::kPerVertex) {
  if (q.empty()) return {identity<T>(), true};
  const DualQuat<T> b = blend_sum(w, q, mode);
  T wsum = 0;
  for (std::size_t i = 0; i < q.size(); ++i) wsum += std::abs(w[i]);
  const T n0 = std::sqrt(dot4(b.real, b.real));
  if (!(n0 > kDegenerateBlend<T> * wsum) || !std::isfinite(n0)) {
    return {normalize(q[heaviest(w)]), true};
  }
  return {normalize(b), false};
}

// Signs precomputed against the parent (paper, end of Section 4.1): roots keep their sign and every
// other joint is negated when <q_parent.real, q_i.real> < 0, parents first. parents[i] < 0 marks a
// root. Joints may come in any order; returns false (and leaves the rest untouched) on a cycle or a
// parent index out of range.
template <class T> bool sign_against_parent(std::span<const int> parents, std::span<DualQuat<T>> q) {
  const std::size_t n = q.size();
  if (parents.size() != n) return false;
  std::vector<char> done(n, 0);
  std::vector<std::size_t> chain;
  for (std::size_t j = 0; j < n; ++j) {
    chain.clear();
    std::size_t k = j;
    while (!done[k]) {
      chain.push_back(k);
      if (chain.size() > n) return false;  // a cycle
      const int p = parents[k];
      if (p < 0) break;
      if (std::size_t(p) >= n) return false;
      k = std::size_t(p);
    }
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      const int p = parents[*it];
      if (p >= 0 && dot4(q[std::size_t(p)].real, q[*it].real) < T(0)) q[*it] = -q[*it];
      done[*it] = 1;
    }
  }
  return true;
}

struct DibOptions {
  double precision = 1e-12;  // stop when the Euclidean 8-norm of the update x is below this
  int max_iterations = 50;
};
template <class T> struct DibResult {
  DualQuat<T> q;
  int iterations{0};
  bool converged{false};
  bool degenerate{false};  // the DLB start was degenerate (see dlb)
};

// DIB (Algorithm 3): start at DLB, then b <- b exp(sum w_i log(b* q_i)) until ||x|| < precision or
// the iteration cap. Each log takes the short way: q_i is negated when <b.real, q_i.real> < 0, so
// the rotation angle of b* q_i is at most pi. The weights are meant to be convex.
template <class T>
DibResult<T> dib(std::span<const T> w, std::span<const DualQuat<T>> q, const DibOptions& opt = {}) {
  DibResult<T> r;
  const Blended<T> start = dlb(w, q, Antipodality::kPerVertex);
  r.q = start.q;
  r.degenerate = start.degenerate;
  for (r.iterations = 0; r.iterations < opt.max_iterations;) {
    const DualQuat<T> bc = conjugate_quat(r.q);
    DualQuat<T> x(Quat<T>(T(0), T(0), T(0), T(0)), Quat<T>(T(0), T(0), T(0), T(0)));
    for (std::size_t i = 0; i < q.size(); ++i) {
      DualQuat<T> rel = bc * q[i];
      if (rel.real.w < T(0)) rel = -rel;
      const DualQuat<T> l = log(rel);
      x.real += l.real * w[i];
      x.dual += l.dual * w[i];
    }
    r.q = normalize(r.q * exp(x));
    ++r.iterations;
    const T xn = std::sqrt(dot4(x.real, x.real) + dot4(x.dual, x.dual));
    if (xn < T(opt.precision)) {
      r.converged = true;
      break;
    }
  }
  return r;
}

}  // namespace cs::dq
