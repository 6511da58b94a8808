#include "skin/scale_split.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace cs::skin {

namespace {

// Eigen-decomposition of a symmetric N x N matrix by cyclic Jacobi rotations: `a` is destroyed, its
// diagonal left holding the eigenvalues; the columns of v are the eigenvectors.
template <int N> void jacobi(double a[N][N], double v[N][N]) {
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) v[i][j] = i == j ? 1.0 : 0.0;
  for (int sweep = 0; sweep < 50; ++sweep) {
    double off = 0, diag = 0;
    for (int i = 0; i < N; ++i) {
      diag += a[i][i] * a[i][i];
      for (int j = i + 1; j < N; ++j) off += a[i][j] * a[i][j];
    }
    if (off <= 1e-30 * diag || off == 0.0) return;
    for (int p = 0; p < N; ++p)
      for (int q = p + 1; q < N; ++q) {
        if (a[p][q] == 0.0) continue;
        const double theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        for (int k = 0; k < N; ++k) {  // a <- J^T a J, columns then rows
          const double akp = a[k][p], akq = a[k][q];
          a[k][p] = c * akp - s * akq;
          a[k][q] = s * akp + c * akq;
        }
        for (int k = 0; k < N; ++k) {
          const double apk = a[p][k], aqk = a[q][k];
          a[p][k] = c * apk - s * aqk;
          a[q][k] = s * apk + c * aqk;
        }
        for (int k = 0; k < N; ++k) {
          const double vkp = v[k][p], vkq = v[k][q];
          v[k][p] = c * vkp - s * vkq;
          v[k][q] = s * vkp + c * vkq;
        }
      }
  }
}

double max_abs_diff(const glm::dmat3& a, const glm::dmat3& b) {
  double e = 0;
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) e = std::max(e, std::abs(a[c][r] - b[c][r]));
  return e;
}

// Eigenvalues of the symmetric part of k, largest |value| first.
glm::dvec3 symmetric_eigenvalues(const glm::dmat3& k) {
  double a[3][3], v[3][3];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a[r][c] = 0.5 * (k[c][r] + k[r][c]);
  jacobi<3>(a, v);
  double e[3] = {a[0][0], a[1][1], a[2][2]};
  std::sort(e, e + 3, [](double x, double y) { return std::abs(x) > std::abs(y); });
  return {e[0], e[1], e[2]};
}

}  // namespace

glm::dquat nearest_rotation(const glm::dmat3& m) {
  // trace(R(q)^T L) = q^T N q for unit q = (w, x, y, z); L(i, j) = row i, column j = m[j][i].
  auto L = [&](int i, int j) { return m[j][i]; };
  double n[4][4] = {
      {L(0, 0) + L(1, 1) + L(2, 2), L(2, 1) - L(1, 2), L(0, 2) - L(2, 0), L(1, 0) - L(0, 1)},
      {L(2, 1) - L(1, 2), L(0, 0) - L(1, 1) - L(2, 2), L(0, 1) + L(1, 0), L(0, 2) + L(2, 0)},
      {L(0, 2) - L(2, 0), L(0, 1) + L(1, 0), -L(0, 0) + L(1, 1) - L(2, 2), L(1, 2) + L(2, 1)},
      {L(1, 0) - L(0, 1), L(0, 2) + L(2, 0), L(1, 2) + L(2, 1), -L(0, 0) - L(1, 1) + L(2, 2)},
  };
  double v[4][4];
  jacobi<4>(n, v);
  int best = 0;
  for (int k = 1; k < 4; ++k)
    if (n[k][k] > n[best][best]) best = k;
  glm::dquat q(v[0][best], v[1][best], v[2][best], v[3][best]);
  q = glm::normalize(q);
  return q.w < 0 ? -q : q;
}

JointSplit split_joint(const glm::dmat4& m, const glm::dvec3& c, const glm::dquat& toward) {
  JointSplit s;
  const glm::dmat3 l(m);
  const glm::dmat3 ltl = glm::transpose(l) * l;
  const double det = glm::determinant(l);
  // Orthogonal up to a scale s (L^T L = s^2 I, det > 0): the rotation is L / s, no eigen solve.
  const double s2 = (ltl[0][0] + ltl[1][1] + ltl[2][2]) / 3.0;
  glm::dquat r;
  const bool scaled_rotation = det > 0 && s2 > 0 && max_abs_diff(ltl / s2, glm::dmat3(1.0)) <= kRigidScaleTolerance;
  if (scaled_rotation) {
    r = glm::normalize(glm::quat_cast(l / std::sqrt(s2)));
    if (r.w < 0) r = -r;
  } else if (det < 0) {
    const double norm = std::sqrt(std::max(s2, 0.0));
    r = nearest_rotation(l + glm::mat3_cast(toward) * (kMirrorPull * norm));
  } else {
    r = nearest_rotation(l);
  }
  const glm::dmat3 rm = glm::mat3_cast(r);
  s.scale = glm::transpose(rm) * l;  // K = R^T L
  s.uniform = (s.scale[0][0] + s.scale[1][1] + s.scale[2][2]) / 3.0;
  s.mirrored = det < 0;
  if (max_abs_diff(s.scale, glm::dmat3(1.0)) <= kRigidScaleTolerance && !s.mirrored) {
    s.path = ScalePath::kRigid;
    s.singular = glm::dvec3(1.0);
  } else {
    // A rotation times a scale has that scale thrice; anything else takes the eigen solve.
    s.singular = scaled_rotation ? glm::dvec3(std::sqrt(s2)) : glm::abs(symmetric_eigenvalues(s.scale));
    s.degenerate = !(std::abs(det) > kSingularScale * s.singular.x * s.singular.x * s.singular.x);
    const bool uniform = !s.mirrored && !s.degenerate && s.uniform > 0 &&
                         max_abs_diff(s.scale / s.uniform, glm::dmat3(1.0)) <= kRigidScaleTolerance;
    s.path = uniform ? ScalePath::kUniform : ScalePath::kGeneral;
  }
  // X maps the centre to where M takes it.
  s.rigid = {r, glm::dvec3(m * glm::dvec4(c, 1.0)) - rm * c};
  return s;
}

std::string rigid_reason() {
  char buf[64];
  std::snprintf(buf, sizeof buf, "every joint's scale within %g of 1", kRigidScaleTolerance);
  return buf;
}

std::string path_reason(int deciding_joint, const JointSplit& deciding, const std::string& joint_name) {
  return deciding_joint < 0 ? rigid_reason() : describe_split(deciding) + " on joint '" + joint_name + "'";
}

std::string describe_split(const JointSplit& j) {
  char buf[160];
  switch (j.path) {
    case ScalePath::kRigid: return "no scale";
    case ScalePath::kShared:
    case ScalePath::kUniform: std::snprintf(buf, sizeof buf, "uniform scale %.6g", j.uniform); return buf;
    case ScalePath::kGeneral:
      if (j.degenerate)
        std::snprintf(buf, sizeof buf, "singular scale (singular values %.3g, %.3g, %.3g)", j.singular.x, j.singular.y, j.singular.z);
      else if (j.mirrored)
        std::snprintf(buf, sizeof buf, "mirror (det < 0; singular values %.4g, %.4g, %.4g)", j.singular.x, j.singular.y, j.singular.z);
      else if (const double mean = (j.singular.x + j.singular.y + j.singular.z) / 3,
               spread = std::max(j.singular.x - mean, mean - j.singular.z) / mean;
               spread < 1e-3)
        // Nearly uniform (an exporter's rounding of a x100 joint): enough digits to show why it is not.
        std::snprintf(buf, sizeof buf,
                      "non-uniform scale or shear (singular values %.8g, %.8g, %.8g: %.2g from their mean, beyond the %g of a uniform scale)",
                      j.singular.x, j.singular.y, j.singular.z, spread, kRigidScaleTolerance);
      else
        std::snprintf(buf, sizeof buf, "non-uniform scale or shear (singular values %.4g, %.4g, %.4g)", j.singular.x, j.singular.y,
                      j.singular.z);
      return buf;
  }
  return "?";
}

namespace {

// The scale phase's linear part the path's kernels apply for a joint: K_j (general), s_j I (uniform),
// the shared s I (shared), I (rigid).
glm::dmat3 path_scale(ScalePath path, const JointSplit& j, double shared) {
  switch (path) {
    case ScalePath::kRigid: return glm::dmat3(1.0);
    case ScalePath::kShared: return glm::dmat3(shared);
    case ScalePath::kUniform: return glm::dmat3(j.uniform);
    case ScalePath::kGeneral: return j.scale;
  }
  return j.scale;
}

// One scale for every joint (a uniform palette whose s_j agree): shared, about the origin, where it
// factors out exactly.
void shared_or_uniform(SplitPalette& out) {
  const std::vector<JointSplit>& js = out.joints;
  out.shared = 1.0;
  if (out.path != ScalePath::kUniform) return;
  const double s0 = js[0].uniform;
  for (const auto& j : js)
    if (j.path == ScalePath::kGeneral || std::abs(j.uniform - s0) > kRigidScaleTolerance * s0) return;
  out.path = ScalePath::kShared;
  out.shared = s0;
}

// The phases, continuous at every joint: P_j(p) = K_j p + c_j with P_j(e_j) = P_parent(e_j), so
// c_j = c_parent + (K_parent - K_j) e_j (a root's c = 0, about the model origin), K the path's.
// X_j = [R_j | m_j - R_j c_j] then makes X_j P_j = M_j (up to the path's rounding of K_j). Fills
// the offsets, the rigid parts and the path's scale entries; `order` has parents first.
void continuous_phases(std::span<const glm::dmat4> m, std::span<const glm::dvec3> bind_position, std::span<const std::size_t> order,
                       SplitPalette& out) {
  const std::size_t n = m.size();
  std::vector<JointSplit>& js = out.joints;
  out.offset.resize(n);
  for (std::size_t j : order) {
    const int p = out.parent[j];
    const glm::dmat3 k = path_scale(out.path, js[j], out.shared);
    out.offset[j] = p < 0 ? glm::dvec3(0.0)
                          : out.offset[std::size_t(p)] + (path_scale(out.path, js[std::size_t(p)], out.shared) - k) * bind_position[j];
    js[j].rigid.t = glm::dvec3(m[j][3]) - glm::mat3_cast(js[j].rigid.r) * out.offset[j];
  }
  out.rigid.resize(n);
  for (std::size_t j = 0; j < n; ++j) out.rigid[j] = dq::to_dualquat(js[j].rigid);
  out.uniform.clear();
  out.scale.clear();
  if (out.path == ScalePath::kUniform) {
    out.uniform.resize(n);
    for (std::size_t j = 0; j < n; ++j) out.uniform[j] = glm::dvec4(js[j].uniform, out.offset[j]);
  } else if (out.path == ScalePath::kGeneral) {
    out.scale.resize(n);
    for (std::size_t j = 0; j < n; ++j) {
      glm::dmat4 p(js[j].scale);
      p[3] = glm::dvec4(out.offset[j], 1.0);
      out.scale[j] = p;
    }
  }
}

}  // namespace

void split_palette(std::span<const glm::dmat4> m, std::span<const glm::dvec3> bind_position, ScalePath at_least, SplitPalette& out,
                   std::span<const int> parents) {
  const std::size_t n = m.size();
  std::vector<JointSplit>& js = out.joints;  // the caller's memory, reused instance to instance
  thread_local std::vector<char> done;
  thread_local std::vector<std::size_t> order;  // parents before children
  js.resize(n);
  done.assign(n, 0);
  order.clear();
  out.path = ScalePath::kRigid;
  out.deciding_joint = -1;
  out.singular_joint = -1;
  out.parent.assign(n, -1);
  // R_j and K_j do not depend on the phase's offset; a mirror's pull comes from the parent's split.
  auto split = [&](auto&& self, std::size_t j) -> void {
    if (done[j]) return;
    done[j] = 2;  // in progress: a cycle in `parents` ends there (a root, no pull)
    const int p = parents.empty() ? -1 : parents[j];
    const bool parent = p >= 0 && std::size_t(p) < n;
    if (parent && !done[std::size_t(p)]) self(self, std::size_t(p));
    const bool ready = parent && done[std::size_t(p)] == 1;
    const glm::dquat toward = ready && glm::determinant(glm::dmat3(m[j])) < 0 ? js[std::size_t(p)].rigid.r : glm::dquat(1, 0, 0, 0);
    js[j] = split_joint(m[j], glm::dvec3(0.0), toward);
    out.parent[j] = ready ? p : -1;
    order.push_back(j);
    done[j] = 1;
  };
  for (std::size_t j = 0; j < n; ++j) split(split, j);
  for (std::size_t j = 0; j < n; ++j) {
    if (js[j].path > out.path) {
      out.path = js[j].path;
      out.deciding_joint = int(j);
      out.deciding = js[j];
    }
    if (js[j].degenerate && out.singular_joint < 0) out.singular_joint = int(j);
  }
  shared_or_uniform(out);
  out.path = std::max(out.path, at_least);
  continuous_phases(m, bind_position, order, out);
}

glm::dvec3 SplitPalette::phase(std::size_t j, const glm::dvec3& x) const {
  return path_scale(path, joints[j], shared) * x + offset[j];
}

}  // namespace cs::skin
