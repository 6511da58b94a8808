// Animation clips: translation / rotation / scale channels with STEP, LINEAR and CUBICSPLINE
// interpolation (glTF 2.0, Appendix C), and local TRS poses.
#pragma once

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <string>
#include <vector>

namespace cs::asset {

// The slerp of one key segment of a LINEAR rotation channel, from its normalised keys a, b: the
// angle along the short path, its cosine and 1 / sine, and whether b is negated for the short path.
// angle 0: the keys are (almost) equal and are lerped.
struct SlerpSegment {
  double angle{0}, cos_angle{1}, inv_sin{0};
  bool flip{false};
  glm::dvec4 a{0.0}, b{0.0};  // the normalised keys, b already negated where flip (prepare_segments)
};

// A node's local transform: T * R * S (glTF, Section 3.5.3).
struct Trs {
  glm::dvec3 translation{0.0};
  glm::dquat rotation{1.0, 0.0, 0.0, 0.0};
  glm::dvec3 scale{1.0};
  glm::dmat4 matrix() const;
};

enum class Path { kTranslation, kRotation, kScale };
enum class Interpolation { kStep, kLinear, kCubicSpline };

struct Channel {
  int node{0};  // index into the character's nodes
  Path path{Path::kTranslation};
  Interpolation interpolation{Interpolation::kLinear};
  std::vector<float> times;  // strictly increasing, >= 0
  // Components per key: 3 (T, S) or 4 (R, x y z w). CUBICSPLINE stores in-tangent, value,
  // out-tangent per key (3x as many), as glTF does.
  std::vector<float> values;
  // LINEAR rotations: one SlerpSegment per key segment, filled by prepare_segments() so that
  // sampling needs one sin and cos instead of acos and three sines. Empty: sample_channel()
  // computes the segment per call (same result).
  std::vector<SlerpSegment> segments;
  // The previous channel of the clip has the same key times (glTF exporters mostly give a clip's
  // channels one sampler input), so sample_clip() locates t among them once for both. Set by
  // prepare_segments(); false is always correct.
  bool same_times_as_previous{false};
  int components() const { return path == Path::kRotation ? 4 : 3; }
};

struct Clip {
  std::string name;
  std::vector<Channel> channels;
  double start{0};  // first key time over all channels
  double end{0};    // last key time over all channels (the clip's duration from t = 0)
};

enum class Wrap {
  kClamp,  // t is clamped to [0, end]; before a channel's first key it holds that key (glTF)
  kLoop,   // t is wrapped into [start, end) so the loop skips any lead-in before the first key
};

// Fills Channel::segments for the clip's LINEAR rotation channels and Channel::same_times_as_previous
// (after the channels are complete).
void prepare_segments(Clip& clip);

// The time at which a clip is sampled for playback time t.
double wrap_time(const Clip& clip, double t, Wrap wrap);

// sin x and cos x for x in [0, pi/2] (the slerp angles of the short path), within 4.5e-16 of std::sin
// and std::cos there: their Taylor series to x^19 and x^20 (the next terms are below 2.5e-16), with
// no argument reduction: faster than glibc's sincos in the pose loop (docs/PERFORMANCE.md).
void sincos_quarter(double x, double& s, double& c);

// Samples one channel at time t (already wrapped), with the interpolation rules of glTF Appendix C.
// LINEAR rotation is slerp along the short path (C.4): exact at the keys and constant angular speed
// in between, where nlerp would differ by up to 8 degrees mid-interval on keys 180 degrees apart
// (the bound of the paper's Section 3.4). CUBICSPLINE is the cubic Hermite of C.5, rotations
// renormalised afterwards.
glm::dvec4 sample_channel(const Channel& ch, double t);

// Writes the clip's channels at time t (already wrapped) over `locals` (the rest pose on entry).
void sample_clip(const Clip& clip, double t, std::vector<Trs>& locals);

}  // namespace cs::asset
