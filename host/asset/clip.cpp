#include "asset/clip.h"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>

namespace cs::asset {

glm::dmat4 Trs::matrix() const {
  // T * R * S written out: the rotation's columns scaled, the translation as the last column (the
  // same matrix as glm::translate * mat4_cast * glm::scale without two 4x4 products).
  const glm::dmat3 r = glm::mat3_cast(rotation);
  return glm::dmat4(glm::dvec4(r[0] * scale.x, 0.0), glm::dvec4(r[1] * scale.y, 0.0), glm::dvec4(r[2] * scale.z, 0.0),
                    glm::dvec4(translation, 1.0));
}

double wrap_time(const Clip& clip, double t, Wrap wrap) {
  if (!std::isfinite(t)) return wrap == Wrap::kClamp ? 0.0 : clip.start;  // never propagate NaN into a pose
  if (wrap == Wrap::kClamp) return std::clamp(t, 0.0, clip.end);
  const double len = clip.end - clip.start;
  if (!(len > 0)) return clip.start;
  double u = std::fmod(t - clip.start, len);
  if (u < 0) u += len;
  return clip.start + u;
}

namespace {

glm::dvec4 key(const Channel& ch, std::size_t k, int which /* 0 in-tangent, 1 value, 2 out-tangent */) {
  const int c = ch.components();
  const std::size_t stride = ch.interpolation == Interpolation::kCubicSpline ? 3 : 1;
  const std::size_t slot = ch.interpolation == Interpolation::kCubicSpline ? std::size_t(which) : 0;
  const float* p = ch.values.data() + (k * stride + slot) * std::size_t(c);
  return c == 4 ? glm::dvec4(p[0], p[1], p[2], p[3]) : glm::dvec4(p[0], p[1], p[2], 0.0);
}

SlerpSegment slerp_segment(const glm::dvec4& a, const glm::dvec4& b) {
  SlerpSegment s;
  const double d = glm::dot(a, b);
  s.flip = d < 0;
  s.a = a;
  s.b = s.flip ? -b : b;
  const double c = std::abs(d);
  if (c > 1.0 - 1e-9) return s;  // (almost) equal keys: lerp
  s.angle = std::acos(c);
  s.cos_angle = c;
  s.inv_sin = 1.0 / std::sqrt((1.0 - c) * (1.0 + c));
  return s;
}

// From s.a to s.b (already negated where s.flip) at fraction u.
glm::dvec4 slerp_short(const SlerpSegment& s, double u) {
  const glm::dvec4 &a = s.a, &b = s.b;
  if (s.angle == 0.0) return glm::normalize(a + (b - a) * u);
  // sin((1-u) th) / sin th = cos(u th) - cos th sin(u th) / sin th: one sin and cos of u th.
  double su, cu;
  sincos_quarter(u * s.angle, su, cu);
  su *= s.inv_sin;
  return a * (cu - s.cos_angle * su) + b * su;
}

}  // namespace

void sincos_quarter(double x, double& s, double& c) {
  // The coefficients (-1)^k / (2k+1)! and (-1)^k / (2k)!, evaluated in y = x^2 by Estrin's scheme
  // (pairs, then pairs of pairs: a dependency chain of 5 steps, where Horner's is 10).
  static constexpr auto k = [] {
    struct {
      double sin[10], cos[11];
    } r{};
    double f = 1;  // n!
    for (int n = 0; n <= 20; ++n) {
      if (n > 0) f *= n;
      const double v = ((n / 2) % 2 ? -1.0 : 1.0) / f;
      if (n % 2) r.sin[n / 2] = v;
      else r.cos[n / 2] = v;
    }
    return r;
  }();
  const double y = x * x, y2 = y * y, y4 = y2 * y2, y8 = y4 * y4;
  const double ps = (k.sin[0] + k.sin[1] * y) + y2 * (k.sin[2] + k.sin[3] * y) +
                    y4 * ((k.sin[4] + k.sin[5] * y) + y2 * (k.sin[6] + k.sin[7] * y)) + y8 * (k.sin[8] + k.sin[9] * y);
  const double pc = (k.cos[0] + k.cos[1] * y) + y2 * (k.cos[2] + k.cos[3] * y) +
                    y4 * ((k.cos[4] + k.cos[5] * y) + y2 * (k.cos[6] + k.cos[7] * y)) + y8 * ((k.cos[8] + k.cos[9] * y) + y2 * k.cos[10]);
  s = x * ps;
  c = pc;
}

namespace {

// Where t falls among a channel's key times: on key k (before the first key, at or after the last,
// or exactly on one), or inside segment k at fraction u of its length td.
struct KeyPosition {
  std::size_t k{0};
  double u{0}, td{0};
  bool on_key{true};
};

KeyPosition locate(const std::vector<float>& times, double t) {
  const std::size_t n = times.size();
  if (t <= times.front()) return {};
  if (t >= times.back()) return {n - 1};
  // k: the last key with times[k] <= t
  const auto after = std::upper_bound(times.begin(), times.end(), t, [](double a, float b) { return a < double(b); });
  const std::size_t k = std::size_t(after - times.begin()) - 1;  // in [0, n-2]: front < t < back
  const double tk = times[k];
  if (t == tk) return {k};  // exact keyframes are used as they are
  const double td = double(times[k + 1]) - tk;
  return {k, (t - tk) / td, td, false};
}

glm::dvec4 evaluate(const Channel& ch, const KeyPosition& at) {
  const bool rot = ch.path == Path::kRotation;
  auto finish = [&](glm::dvec4 v) { return rot ? glm::normalize(v) : v; };
  const std::size_t k = at.k;
  if (at.on_key) return finish(key(ch, k, 1));
  const double u = at.u, td = at.td;
  switch (ch.interpolation) {
    case Interpolation::kStep:
      return finish(key(ch, k, 1));
    case Interpolation::kLinear:
      if (rot) {
        // Prepared segments hold the keys normalised (and flipped) once. (A segment constructed here
        // for both cases was zeroed on every call, a rep stos: about a quarter of the pose time.)
        if (ch.segments.size() + 1 == ch.times.size()) return slerp_short(ch.segments[k], u);
        return slerp_short(slerp_segment(glm::normalize(key(ch, k, 1)), glm::normalize(key(ch, k + 1, 1))), u);
      }
      return key(ch, k, 1) * (1 - u) + key(ch, k + 1, 1) * u;
    case Interpolation::kCubicSpline: {
      const double u2 = u * u, u3 = u2 * u;
      const glm::dvec4 v = key(ch, k, 1) * (2 * u3 - 3 * u2 + 1) + key(ch, k, 2) * (td * (u3 - 2 * u2 + u)) +
                           key(ch, k + 1, 1) * (-2 * u3 + 3 * u2) + key(ch, k + 1, 0) * (td * (u3 - u2));
      return finish(v);
    }
  }
  return finish(key(ch, k, 1));
}

}  // namespace

glm::dvec4 sample_channel(const Channel& ch, double t) { return evaluate(ch, locate(ch.times, t)); }

void prepare_segments(Clip& clip) {
  for (std::size_t c = 0; c < clip.channels.size(); ++c) {
    Channel& ch = clip.channels[c];
    ch.same_times_as_previous = c > 0 && ch.times == clip.channels[c - 1].times;
    ch.segments.clear();
    if (ch.path != Path::kRotation || ch.interpolation != Interpolation::kLinear || ch.times.size() < 2) continue;
    for (std::size_t k = 0; k + 1 < ch.times.size(); ++k)
      ch.segments.push_back(slerp_segment(glm::normalize(key(ch, k, 1)), glm::normalize(key(ch, k + 1, 1))));
  }
}

void sample_clip(const Clip& clip, double t, std::vector<Trs>& locals) {
  KeyPosition at;
  std::size_t keys = 0;  // of the channel `at` was located in (a guard against a stale flag)
  for (const Channel& ch : clip.channels) {
    if (!ch.same_times_as_previous || ch.times.size() != keys) {
      at = locate(ch.times, t);
      keys = ch.times.size();
    }
    const glm::dvec4 v = evaluate(ch, at);
    Trs& l = locals[std::size_t(ch.node)];
    switch (ch.path) {
      case Path::kTranslation: l.translation = glm::dvec3(v); break;
      case Path::kRotation: l.rotation = glm::dquat(v.w, v.x, v.y, v.z); break;
      case Path::kScale: l.scale = glm::dvec3(v); break;
    }
  }
}

}  // namespace cs::asset
