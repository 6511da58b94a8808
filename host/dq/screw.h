// Screw parameters, exp, log, power and ScLERP of unit dual quaternions.
//
// A unit dual quaternion is cos(theta^/2) + s^ sin(theta^/2) with dual angle theta^ = theta + eps d
// and dual unit vector s^ = s0 + eps s_eps with <s0, s_eps> = 0 (paper, Lemma 13; Jia, Section 8.2).
// theta is the rotation angle, s0 the axis direction, d the translation along the axis and s_eps the
// moment of the screw axis (p x s0 for any point p on the axis).
#pragma once

#include "dq/dq.h"

namespace cs::dq {

template <class T> struct Screw {
  T theta{0};              // rotation angle, in [0, 2*pi]
  T d{0};                  // translation along the axis
  Vec3<T> axis{1, 0, 0};   // unit direction s0
  Vec3<T> moment{0, 0, 0}; // s_eps; zero for a pure translation (axis at infinity)
};

namespace detail {
// sin(h)/h and (cos h - sin h / h) / h^2, stable near h = 0.
template <class T> inline T sinc(T h) { return std::abs(h) < T(1e-4) ? T(1) - h * h / T(6) : std::sin(h) / h; }
template <class T> inline T cos_minus_sinc_over_h2(T h) {
  return std::abs(h) < T(1e-3) ? T(-1) / T(3) + h * h / T(30) : (std::cos(h) - std::sin(h) / h) / (h * h);
}
// Axis used when a transform has none (the identity): any unit vector does.
template <class T> inline Vec3<T> default_axis() { return {T(1), T(0), T(0)}; }
}  // namespace detail

// Screw parameters of a unit dual quaternion (paper, Lemma 13, second part). Pure translations
// (theta = 0 or 2*pi) give axis = t/|t|, d = |t| and a zero moment; the identity gives axis x, d = 0.
template <class T> Screw<T> to_screw(const DualQuat<T>& q) {
  Screw<T> s;
  const Vec3<T> v = vec(q.real);
  const T sin_h = glm::length(v);
  const Vec3<T> t = translation(q);
  const T eps = std::numeric_limits<T>::epsilon() * T(64);
  if (sin_h <= eps) {
    s.theta = q.real.w >= T(0) ? T(0) : T(2) * glm::pi<T>();
    const T tl = glm::length(t);
    s.axis = tl > eps ? t / tl : detail::default_axis<T>();
    s.d = tl;
    return s;
  }
  const T h = std::atan2(sin_h, q.real.w);  // theta / 2 in [0, pi]
  s.theta = T(2) * h;
  s.axis = v / sin_h;
  s.d = glm::dot(t, s.axis);
  // dual vector part = s_eps sin h + s0 (d/2) cos h
  s.moment = (vec(q.dual) - s.axis * (s.d / T(2)) * q.real.w) / sin_h;
  return s;
}

// cos(theta^/2) + s^ sin(theta^/2), with cos(a + eps b) = cos a - eps b sin a and
// sin(a + eps b) = sin a + eps b cos a.
template <class T> DualQuat<T> from_screw(const Screw<T>& s) {
  const T h = s.theta / T(2), he = s.d / T(2);
  const T c = std::cos(h), sn = std::sin(h);
  const Quat<T> real(c, s.axis.x * sn, s.axis.y * sn, s.axis.z * sn);
  const Vec3<T> dv = s.moment * sn + s.axis * (he * c);
  const Quat<T> dual(-he * sn, dv.x, dv.y, dv.z);
  return DualQuat<T>(real, dual);
}

// log q = s^ theta^ / 2, a dual quaternion with zero scalar parts (paper, Appendix A). Takes the
// rotation angle in [0, 2*pi] as the real part gives it: negate q first for the short way.
template <class T> DualQuat<T> log(const DualQuat<T>& q) {
  const Screw<T> s = to_screw(q);
  const T h = s.theta / T(2), he = s.d / T(2);
  const Vec3<T> r = s.axis * h;
  const Vec3<T> d = s.moment * h + s.axis * he;
  return DualQuat<T>(pure(r), pure(d));
}

// exp of a dual quaternion with zero scalar parts, x = a + eps b: a unit dual quaternion (Lemma 13).
// The scalar parts of x are ignored.
template <class T> DualQuat<T> exp(const DualQuat<T>& x) {
  const Vec3<T> a = vec(x.real), b = vec(x.dual);
  const T h = glm::length(a);
  const T ab = glm::dot(a, b);
  const T sc = detail::sinc(h);
  const Quat<T> real(std::cos(h), a.x * sc, a.y * sc, a.z * sc);
  // dual = -<a,b> sinc(h) + b sinc(h) + a <a,b> (cos h - sinc h) / h^2
  const Vec3<T> dv = b * sc + a * (ab * detail::cos_minus_sinc_over_h2(h));
  return DualQuat<T>(real, Quat<T>(-ab * sc, dv.x, dv.y, dv.z));
}

// q^t = exp(t log q): the screw motion scaled by t (same axis, t*theta, t*d).
template <class T> inline DualQuat<T> pow(const DualQuat<T>& q, T t) {
  const DualQuat<T> l = log(q);
  return exp(DualQuat<T>(l.real * t, l.dual * t));
}

// ScLERP(t; q1, q2) = (q2 q1*)^t q1 (paper, Section 3.3), taking the shorter path: q2 is negated
// when <q1.real, q2.real> < 0.
template <class T> DualQuat<T> sclerp(T t, const DualQuat<T>& q1, DualQuat<T> q2) {
  if (dot4(q1.real, q2.real) < T(0)) q2 = -q2;
  return pow(q2 * conjugate_quat(q1), t) * q1;
}

}  // namespace cs::dq
