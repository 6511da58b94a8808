// Sampling: exact at key times, the known interpolants between them (glTF Appendix C), clamping and
// looping. The expected values are computed here from the raw keys, independently of the sampler.
#include "asset/clip.h"
#include "anim/pose.h"
#include "asset/gltf_import.h"

#include "support/shared_assets.h"

#include <gtest/gtest.h>

using namespace cs;

namespace {

glm::dvec4 raw(const asset::Channel& ch, std::size_t k, int slot) {
  const int c = ch.components();
  const std::size_t per = ch.interpolation == asset::Interpolation::kCubicSpline ? 3 : 1;
  const std::size_t at = (k * per + (per == 3 ? std::size_t(slot) : 0)) * std::size_t(c);
  glm::dvec4 v(0.0);
  for (int i = 0; i < c; ++i) v[i] = ch.values[at + std::size_t(i)];
  return v;
}

glm::dvec4 expected(const asset::Channel& ch, std::size_t k, double u) {
  const glm::dvec4 a = raw(ch, k, 1), b = raw(ch, k + 1, 1);
  const bool rot = ch.path == asset::Path::kRotation;
  switch (ch.interpolation) {
    case asset::Interpolation::kStep: return a;
    case asset::Interpolation::kLinear: {
      if (!rot) return a * (1 - u) + b * u;
      // C.4: a = acos(|vk . vk+1|), s = sign(vk . vk+1)
      const double d = glm::dot(a, b), ang = std::acos(std::min(1.0, std::abs(d))), s = d < 0 ? -1.0 : 1.0;
      if (ang < 1e-6) return glm::normalize(a * (1 - u) + b * (s * u));
      return a * (std::sin(ang * (1 - u)) / std::sin(ang)) + b * (s * std::sin(ang * u) / std::sin(ang));
    }
    case asset::Interpolation::kCubicSpline: {
      const double td = double(ch.times[k + 1]) - ch.times[k];
      const double t2 = u * u, t3 = t2 * u;
      glm::dvec4 v = (2 * t3 - 3 * t2 + 1) * a + td * (t3 - 2 * t2 + u) * raw(ch, k, 2) + (-2 * t3 + 3 * t2) * b +
                     td * (t3 - t2) * raw(ch, k + 1, 0);
      return rot ? glm::normalize(v) : v;
    }
  }
  return a;
}

// Up to the sign for rotations (q and -q are the same rotation).
double distance(const asset::Channel& ch, const glm::dvec4& a, const glm::dvec4& b) {
  const double d = glm::length(a - b);
  return ch.path == asset::Path::kRotation ? std::min(d, glm::length(a + b)) : d;
}

// Returns how many channels of each interpolation were checked.
std::array<int, 3> check_clips(const asset::Character& c) {
  std::array<int, 3> seen{};
  for (const auto& clip : c.clips)
    for (const auto& ch : clip.channels) {
      ++seen[std::size_t(ch.interpolation)];
      for (std::size_t k = 0; k < ch.times.size(); ++k) {
        const glm::dvec4 at_key = asset::sample_channel(ch, ch.times[k]);
        glm::dvec4 want = raw(ch, k, 1);
        if (ch.path == asset::Path::kRotation) want = glm::normalize(want);
        EXPECT_LT(distance(ch, at_key, want), 1e-12) << clip.name << " key " << k;  // the stored value, as is
        if (k + 1 < ch.times.size())
          for (double u : {0.1, 0.25, 0.5, 0.8}) {
            const double t = ch.times[k] + u * (double(ch.times[k + 1]) - ch.times[k]);
            EXPECT_LT(distance(ch, asset::sample_channel(ch, t), expected(ch, k, u)), 1e-6) << clip.name << " key " << k << " u " << u;
          }
      }
      // Clamped outside the keys (3.11).
      EXPECT_LT(distance(ch, asset::sample_channel(ch, ch.times.front() - 1.0), asset::sample_channel(ch, ch.times.front())), 1e-12);
      EXPECT_LT(distance(ch, asset::sample_channel(ch, ch.times.back() + 5.0), asset::sample_channel(ch, ch.times.back())), 1e-12);
    }
  return seen;
}

}  // namespace

TEST(Clip, InterpolationTestModel) {
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  const auto c = asset::load_gltf(test::shared("InterpolationTest/glTF-Binary/InterpolationTest.glb"));
  const auto seen = check_clips(c);
  EXPECT_EQ(seen[0], 3);  // STEP on T, R, S
  EXPECT_EQ(seen[1], 3);  // LINEAR
  EXPECT_EQ(seen[2], 3);  // CUBICSPLINE
  for (const auto& clip : c.clips) {  // the clip names say which interpolation they use
    const auto i = clip.channels.at(0).interpolation;
    const auto want = clip.name.rfind("Step", 0) == 0     ? asset::Interpolation::kStep
                      : clip.name.rfind("Linear", 0) == 0 ? asset::Interpolation::kLinear
                                                          : asset::Interpolation::kCubicSpline;
    EXPECT_EQ(i, want) << clip.name;
  }
}

TEST(Clip, AssetGeneratorAnimationNode) {
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  std::array<int, 3> total{};
  for (int k = 0; k <= 5; ++k) {
    const auto c = asset::load_gltf(test::shared("AssetGenerator-Animation_Node/Animation_Node_0" + std::to_string(k) + ".gltf"));
    const auto s = check_clips(c);
    for (int i = 0; i < 3; ++i) total[std::size_t(i)] += s[std::size_t(i)];
  }
  EXPECT_GT(total[0], 0);
  EXPECT_GT(total[1], 0);
  EXPECT_GT(total[2], 0);
}

TEST(Clip, WrapClampAndLoop) {
  asset::Clip clip;
  clip.start = 0.5;
  clip.end = 2.5;
  EXPECT_EQ(asset::wrap_time(clip, -1.0, asset::Wrap::kClamp), 0.0);  // before the first key: t = 0 (holds key 0)
  EXPECT_EQ(asset::wrap_time(clip, 9.0, asset::Wrap::kClamp), 2.5);
  EXPECT_NEAR(asset::wrap_time(clip, 2.5, asset::Wrap::kLoop), 0.5, 1e-12);
  EXPECT_NEAR(asset::wrap_time(clip, 3.0, asset::Wrap::kLoop), 1.0, 1e-12);
  EXPECT_NEAR(asset::wrap_time(clip, -0.5, asset::Wrap::kLoop), 1.5, 1e-12);
  EXPECT_EQ(asset::wrap_time(clip, std::nan(""), asset::Wrap::kLoop), 0.5);  // non-finite time: the start
}

// Slerp, not nlerp: keys 90 degrees apart about z, sampled at a quarter, give exactly 22.5 degrees
// (nlerp would give 20.7).
TEST(Clip, LinearRotationIsSlerp) {
  asset::Channel ch;
  ch.path = asset::Path::kRotation;
  ch.times = {0.f, 1.f};
  const double s = std::sqrt(0.5);
  ch.values = {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, float(s), float(s)};  // 0 and 90 degrees (xyzw)
  const glm::dvec4 q = asset::sample_channel(ch, 0.25);
  EXPECT_NEAR(2 * std::atan2(q.z, q.w), glm::radians(22.5), 1e-6);
}

// prepare_segments() caches each segment's slerp angle; sampling with the cache equals sampling
// without it, on short-path flips (negated keys), 180-degree and (almost) equal key pairs.
TEST(Clip, PreparedSegmentsSampleLikeUnprepared) {
  asset::Clip clip;
  asset::Channel ch;
  ch.path = asset::Path::kRotation;
  ch.times = {0.f, 1.f, 2.f, 3.f, 4.f};
  const float s = float(std::sqrt(0.5));
  ch.values = {0, 0, 0, 1,    0, 0, s, s,    0, 0, -s, -s,   1, 0, 0, 0,   1, 0, 0, 1e-6f};  // xyzw
  clip.channels = {ch};
  asset::prepare_segments(clip);
  ASSERT_EQ(clip.channels[0].segments.size(), 4u);
  EXPECT_TRUE(clip.channels[0].segments[1].flip);
  EXPECT_EQ(clip.channels[0].segments[3].angle, 0.0);  // (almost) equal keys
  for (double t = 0; t <= 4.0; t += 0.0625) {
    const glm::dvec4 a = asset::sample_channel(clip.channels[0], t), b = asset::sample_channel(ch, t);
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(a[k], b[k], 1e-14) << "t " << t;
    EXPECT_NEAR(glm::length(a), 1.0, 1e-12) << "t " << t;
  }
}

// The slerp's sin and cos over the short path's angles [0, pi/2] are std::sin and std::cos to two
// units in the last place of 1; past pi/2 the truncated series drifts away (the bound is the range's).
TEST(Clip, QuarterSinCosMatchesTheLibrary) {
  double worst = 0;
  for (int i = 0; i <= 100000; ++i) {
    const double x = 1.5707963267948966 * i / 100000;
    double s, c;
    asset::sincos_quarter(x, s, c);
    worst = std::max({worst, std::abs(s - std::sin(x)), std::abs(c - std::cos(x))});
  }
  EXPECT_LE(worst, 2 * std::numeric_limits<double>::epsilon());  // two units in the last place of 1
  double s, c;
  asset::sincos_quarter(3.0, s, c);
  EXPECT_GT(std::abs(c - std::cos(3.0)), 1e-12);
}

// Channels with the previous channel's key times are flagged by prepare_segments() and located once
// by sample_clip(); the result equals sampling each channel on its own, for shared and unshared times,
// between keys, on a key and outside the clip's range.
TEST(Clip, SharedKeyTimesSampleLikeSeparateChannels) {
  asset::Clip clip;
  asset::Channel r, t, other;
  r.node = 0;
  r.path = asset::Path::kRotation;
  r.times = {0.f, 1.f, 2.f};
  const float s = float(std::sqrt(0.5));
  r.values = {0, 0, 0, 1, 0, 0, s, s, 0, s, 0, s};
  t.node = 1;
  t.path = asset::Path::kTranslation;
  t.times = r.times;
  t.values = {0, 0, 0, 1, 2, 3, -1, 0, 4};
  other = t;
  other.node = 2;
  other.times = {0.f, 0.5f, 2.f};
  clip.channels = {r, t, other};
  asset::prepare_segments(clip);
  EXPECT_FALSE(clip.channels[0].same_times_as_previous);
  EXPECT_TRUE(clip.channels[1].same_times_as_previous);
  EXPECT_FALSE(clip.channels[2].same_times_as_previous);
  for (double time : {-1.0, 0.0, 0.25, 0.5, 1.0, 1.75, 2.0, 3.0}) {
    std::vector<asset::Trs> locals(3);
    asset::sample_clip(clip, time, locals);
    const glm::dvec4 q = asset::sample_channel(clip.channels[0], time);
    EXPECT_EQ(locals[0].rotation, glm::dquat(q.w, q.x, q.y, q.z)) << time;
    EXPECT_EQ(locals[1].translation, glm::dvec3(asset::sample_channel(clip.channels[1], time))) << time;
    EXPECT_EQ(locals[2].translation, glm::dvec3(asset::sample_channel(clip.channels[2], time))) << time;
  }
}
