// Dual quaternion algebra on top of glm::tdualquat, for float and double.
//
// Conventions (GLM's): a quaternion is glm::qua<T> with members x, y, z, w (w is the scalar part;
// the constructor takes (w, x, y, z)). A dual quaternion is q0 + eps * qe with q0 = `.real` and
// qe = `.dual`. A rigid transform "rotate by r, then translate by t" is r + (eps/2) t r
// (Jia, Eq. 22); its translation is recovered as t = 2 qe q0* (Jia, Eq. 24). The product is
// GLM's operator*, which composes like matrices: (a * b) applies b first.
//
// References: Kavan et al. 2008 (the paper: Appendix A, Section 4) and Jia's "Dual Quaternion"
// notes (Sections 5-8). Section numbers below name which text a function follows.
#pragma once

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtx/dual_quaternion.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <string>

namespace cs::dq {

template <class T> using Quat = glm::qua<T, glm::defaultp>;
template <class T> using DualQuat = glm::tdualquat<T, glm::defaultp>;
template <class T> using Vec3 = glm::vec<3, T, glm::defaultp>;
template <class T> using Vec4 = glm::vec<4, T, glm::defaultp>;
template <class T> using Mat3 = glm::mat<3, 3, T, glm::defaultp>;
template <class T> using Mat4 = glm::mat<4, 4, T, glm::defaultp>;

using dualquatd = DualQuat<double>;
using dualquatf = DualQuat<float>;

// A dual number a0 + eps * ae (paper, Appendix A).
template <class T> struct DualNumber {
  T real{0};
  T dual{0};
};

// ---------------------------------------------------------------- small quaternion helpers

template <class T> inline Vec3<T> vec(const Quat<T>& q) { return {q.x, q.y, q.z}; }
template <class T> inline Quat<T> pure(const Vec3<T>& v) { return Quat<T>(T(0), v.x, v.y, v.z); }
template <class T> inline T dot4(const Quat<T>& a, const Quat<T>& b) {
  return a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z;
}

// ---------------------------------------------------------------- construction

// Identity transform 1 + eps 0.
template <class T> inline DualQuat<T> identity() { return glm::dual_quat_identity<T, glm::defaultp>(); }

// Rotation r (unit) followed by translation t: r + (eps/2) t r (Jia, Eq. 22).
template <class T> inline DualQuat<T> from_rotation_translation(const Quat<T>& r, const Vec3<T>& t) {
  return DualQuat<T>(r, T(0.5) * pure(t) * r);
}

// Translation t followed by rotation r: r + (eps/2) r t (Jia, Eq. 26).
template <class T> inline DualQuat<T> from_translation_rotation(const Vec3<T>& t, const Quat<T>& r) {
  return DualQuat<T>(r, T(0.5) * r * pure(t));
}

// Result of converting a matrix: the dual quaternion, or why the matrix is not rigid.
template <class T> struct FromMatrix {
  std::optional<DualQuat<T>> dq;
  std::string error;  // empty when dq is set
};

// A rigid 4x4 (or its top 3x4) to a unit dual quaternion. The matrix is rigid when its 3x3 part
// R has R^T R = I and det R = +1 within `tolerance` (max abs entry error), and its last row is
// (0, 0, 0, 1). A matrix that is not rigid gives no dual quaternion and an error that says which
// test failed and by how much. The sign returned has a non-negative scalar part.
template <class T> FromMatrix<T> from_rigid_matrix(const Mat4<T>& m, T tolerance = T(1e-4));

// The same for a 3x4 matrix (3 rows, 4 columns: GLM's mat<4, 3>), the last row taken as (0, 0, 0, 1).
template <class T> inline FromMatrix<T> from_rigid_matrix(const glm::mat<4, 3, T, glm::defaultp>& m, T tolerance = T(1e-4)) {
  Mat4<T> full(T(1));
  for (int c = 0; c < 4; ++c) full[c] = Vec4<T>(m[c], c == 3 ? T(1) : T(0));
  return from_rigid_matrix(full, tolerance);
}

// Rotation + translation as a 4x4 rigid matrix (works for non-unit input: it is normalised first).
template <class T> Mat4<T> to_matrix(const DualQuat<T>& q);

// Translation of a unit (or merely non-zero-real) dual quaternion: vector part of 2 qe q0* / |q0|^2.
template <class T> inline Vec3<T> translation(const DualQuat<T>& q) {
  const Quat<T> t = T(2) * q.dual * glm::conjugate(q.real);
  return vec(t) / dot4(q.real, q.real);
}
// The rotation part q0 / |q0|.
template <class T> inline Quat<T> rotation(const DualQuat<T>& q) { return q.real / std::sqrt(dot4(q.real, q.real)); }

// ---------------------------------------------------------------- the three conjugates (Jia, Section 5)

// Quaternion conjugate sigma* = p* + eps q*  (Jia Eq. 17; the paper's q^*).
template <class T> inline DualQuat<T> conjugate_quat(const DualQuat<T>& s) {
  return DualQuat<T>(glm::conjugate(s.real), glm::conjugate(s.dual));
}
// Dual-number conjugate sigma. = p - eps q  (Jia Eq. 18).
template <class T> inline DualQuat<T> conjugate_dual(const DualQuat<T>& s) { return DualQuat<T>(s.real, -s.dual); }
// Both: sigma<> = p* - eps q*  (Jia Eq. 19), used in the point sandwich.
template <class T> inline DualQuat<T> conjugate_both(const DualQuat<T>& s) {
  return DualQuat<T>(glm::conjugate(s.real), -glm::conjugate(s.dual));
}

// ---------------------------------------------------------------- norm, inverse, normalisation

// Dual-number norm ||q|| = |q0| + eps <q0, qe>/|q0| (paper, Lemma 9 / Eq. 22). Needs q0 != 0.
template <class T> inline DualNumber<T> norm(const DualQuat<T>& q) {
  const T n0 = std::sqrt(dot4(q.real, q.real));
  return {n0, dot4(q.real, q.dual) / n0};
}

// Inverse q^-1 = q* / ||q||^2, for any q with q0 != 0 (paper, Appendix A). For unit q this is q*.
// (GLM's glm::inverse is only right for unit input; this one is general.)
template <class T> DualQuat<T> inverse(const DualQuat<T>& q);

// q / ||q||: c0 = q0/|q0|, ce = qe/|q0| - q0 <q0,qe>/|q0|^3. Needs q0 != 0.
template <class T> DualQuat<T> normalize(const DualQuat<T>& q);

// |q0| = 1 and <q0, qe> = 0 within tolerance (Jia, Eqs. 20-21).
template <class T> inline bool is_unit(const DualQuat<T>& q, T tolerance = T(1e-6)) {
  return std::abs(dot4(q.real, q.real) - T(1)) <= tolerance && std::abs(dot4(q.real, q.dual)) <= tolerance;
}

// ---------------------------------------------------------------- transforms

// Point transform, fast form (paper, Algorithm 1 with Lemma 4): for unit q = (a0 + d0) + eps (ae + de),
// v' = v + 2 d0 x (d0 x v + a0 v) + 2 (a0 de - ae d0 + d0 x de).
template <class T> inline Vec3<T> transform_point(const DualQuat<T>& q, const Vec3<T>& v) {
  const Vec3<T> d0 = vec(q.real), de = vec(q.dual);
  const T a0 = q.real.w, ae = q.dual.w;
  return v + T(2) * glm::cross(d0, glm::cross(d0, v) + a0 * v) + T(2) * (a0 * de - ae * d0 + glm::cross(d0, de));
}

// Rotation of a direction (normal) by the real part only: v + 2 d0 x (d0 x v + a0 v) (Lemma 4).
template <class T> inline Vec3<T> rotate_vector(const Quat<T>& q, const Vec3<T>& v) {
  const Vec3<T> d0 = vec(q);
  return v + T(2) * glm::cross(d0, glm::cross(d0, v) + q.w * v);
}

// A rigid transform kept as its rotation r (unit) and translation t, x -> r x r* + t: the transform
// of from_rotation_translation(r, t), cheaper to compose along a joint chain (a quaternion product and
// a rotation, about 60 flops, against about 90 for the dual quaternion product). (a * b) applies b
// first, as the dual quaternion product does.
template <class T> struct RigidTransform {
  Quat<T> r{T(1), T(0), T(0), T(0)};
  Vec3<T> t{T(0)};
};
template <class T> inline RigidTransform<T> operator*(const RigidTransform<T>& a, const RigidTransform<T>& b) {
  return {a.r * b.r, a.t + rotate_vector(a.r, b.t)};
}
// The inverse transform, x -> r* (x - t) r: (r*, -(r* t r)).
template <class T> inline RigidTransform<T> inverse(const RigidTransform<T>& a) {
  const Quat<T> c = glm::conjugate(a.r);
  return {c, -rotate_vector(c, a.t)};
}
// As from_rotation_translation(x.r, x.t), with the product by the pure quaternion t written out:
// (t/2) r = (-(t/2) . v, w t/2 + (t/2) x v) for r = (w, v).
template <class T> inline DualQuat<T> to_dualquat(const RigidTransform<T>& x) {
  const Vec3<T> h = T(0.5) * x.t, v = vec(x.r);
  const Vec3<T> d = x.r.w * h + glm::cross(h, v);
  return DualQuat<T>(x.r, Quat<T>(-glm::dot(h, v), d.x, d.y, d.z));
}
// The rotation and translation of a dual quaternion with a non-zero real part.
template <class T> inline RigidTransform<T> to_rigid(const DualQuat<T>& q) { return {rotation(q), translation(q)}; }

// Point transform as the sandwich sigma (1 + eps v) sigma<> (Jia, Eq. 25). Slower; a cross-check.
template <class T> inline Vec3<T> transform_point_sandwich(const DualQuat<T>& s, const Vec3<T>& v) {
  const DualQuat<T> p(Quat<T>(T(1), T(0), T(0), T(0)), pure(v));
  const DualQuat<T> r = s * p * conjugate_both(s);
  return vec(r.dual);
}

// A line in Plücker coordinates: unit direction l and moment m = p x l for any point p on it.
template <class T> struct Line {
  Vec3<T> direction;
  Vec3<T> moment;
};
template <class T> inline Line<T> line_through(const Vec3<T>& point, const Vec3<T>& direction) {
  const Vec3<T> l = glm::normalize(direction);
  return {l, glm::cross(point, l)};
}
// Line transform l2 = sigma l1 sigma* with l = l + eps m (Jia, Section 8.1, Eq. 29). Note the second
// conjugate (sigma*), not the third one used for points.
template <class T> inline Line<T> transform_line(const DualQuat<T>& s, const Line<T>& line) {
  const DualQuat<T> l(pure(line.direction), pure(line.moment));
  const DualQuat<T> r = s * l * conjugate_quat(s);
  return {vec(r.real), vec(r.dual)};
}

// ---------------------------------------------------------------- implementations

template <class T> FromMatrix<T> from_rigid_matrix(const Mat4<T>& m, T tolerance) {
  FromMatrix<T> out;
  if (!(std::isfinite(tolerance) && tolerance >= T(0))) {
    out.error = "tolerance must be finite and non-negative";
    return out;
  }
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r])) {
        out.error = "matrix has a non-finite entry at row " + std::to_string(r) + ", column " + std::to_string(c);
        return out;
      }
  const T last_row_err = std::max({std::abs(m[0][3]), std::abs(m[1][3]), std::abs(m[2][3]), std::abs(m[3][3] - T(1))});
  if (last_row_err > tolerance) {
    out.error = "last row is not (0, 0, 0, 1) (max error " + std::to_string(double(last_row_err)) + ")";
    return out;
  }
  const Mat3<T> r(m);
  const Mat3<T> rtr = glm::transpose(r) * r;
  T orth_err = 0;
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k) orth_err = std::max(orth_err, std::abs(rtr[c][k] - (c == k ? T(1) : T(0))));
  if (orth_err > tolerance) {
    out.error = "3x3 part is not orthonormal (max |R^T R - I| = " + std::to_string(double(orth_err)) +
                "): the matrix has scale or shear";
    return out;
  }
  const T det = glm::determinant(r);
  if (det < T(0)) {
    out.error = "3x3 part has determinant " + std::to_string(double(det)) + ": a reflection, not a rotation";
    return out;
  }
  Quat<T> q = glm::normalize(glm::quat_cast(r));
  if (q.w < T(0)) q = -q;
  out.dq = from_rotation_translation(q, Vec3<T>(m[3]));
  return out;
}

template <class T> Mat4<T> to_matrix(const DualQuat<T>& q) {
  const Quat<T> r = rotation(q);
  Mat4<T> m(glm::mat3_cast(r));
  const Vec3<T> t = translation(q);
  m[3] = Vec4<T>(t, T(1));
  return m;
}

template <class T> DualQuat<T> inverse(const DualQuat<T>& q) {
  const T n2 = dot4(q.real, q.real);       // real part of ||q||^2
  const T d2 = T(2) * dot4(q.real, q.dual);  // dual part of ||q||^2
  const DualQuat<T> c = conjugate_quat(q);
  // (x + eps y) / (a + eps b) = x/a + eps (y a - x b) / a^2
  return DualQuat<T>(c.real / n2, (c.dual * n2 - c.real * d2) / (n2 * n2));
}

template <class T> DualQuat<T> normalize(const DualQuat<T>& q) {
  const T n2 = dot4(q.real, q.real);
  const T n = std::sqrt(n2);
  const T d = dot4(q.real, q.dual);
  return DualQuat<T>(q.real / n, q.dual / n - q.real * (d / (n2 * n)));
}

}  // namespace cs::dq
