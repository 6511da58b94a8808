// Per-instance palettes in double precision and their packing into a batch's tiled palette
// (kernels/abi.h), the layout of each method and scale path.
#pragma once

#include "dq/dq.h"
#include "skin/contract.h"
#include "skin/scale_split.h"

#include <cstdint>
#include <span>
#include <vector>

namespace cs::skin {

// One instance's palette. LBS: `matrices` are C_j. The dual quaternion methods (skin/scale_split.h):
// `dqs` are the rigid parts X_j (signs used as given), and by `path`: nothing more (rigid), `shared`
// the one scale of every joint about the origin (shared), `uniform` (s_j, (1 - s_j) c_j) per joint,
// or `matrices` the scale/shear phases P_j (general; always for dlb-scale, whose P_j and X_j are the
// paper's C'_j and C''_j).
struct InstancePalette {
  std::vector<glm::dmat4> matrices;
  std::vector<dq::dualquatd> dqs;
  std::vector<glm::dvec4> uniform;
  double shared{1.0};
  ScalePath path{ScalePath::kRigid};
  int deciding_joint{-1};  // the joint that set `path` (-1: rigid), and its split
  JointSplit deciding;
  int singular_joint{-1};  // the first joint with a singular matrix, -1 if none
  // The scale phase of joint j as a matrix, whatever the path (identity when rigid).
  glm::dmat4 scale_matrix(std::size_t j) const;
};

// How far joint j's transforms in `p` can carry a vertex at distance r from the origin (an upper
// bound on |skinned position|: the scale phase's norm times r, its offset and the rigid translation),
// and the norm of its linear part (the normals' transforms reach its square). Non-finite parts give
// Inf or NaN. The Service refuses a pose past kMaxReach or kMaxScale: the kernels' float arithmetic
// would overflow into Inf or NaN beyond them.
struct Reach {
  double distance{0}, scale{0};
};
Reach joint_reach(const InstancePalette& p, std::size_t j, double r);
constexpr double kMaxReach = 1e30;  // float ends at 3.4e38; the blends and normalisations keep a margin
constexpr double kMaxScale = 1e15;  // squared by the normals' cofactors: 1e30
// joint_reach(p, j, r) within kMaxReach and kMaxScale (false for NaN): a test of squares without a
// square root that settles every ordinary pose, joint_reach itself only near the limits.
bool within_reach(const InstancePalette& p, std::size_t j, double r);

// The path a batch of palettes takes: the most general of its instances' (kernel_path of it).
ScalePath batch_path(Method method, std::span<const InstancePalette> instances);
// Packs per-instance palettes into the kernel layout for `method` and `path` (at least
// batch_path(method, instances); lanes of a lower path are promoted: s = 1, o = 0, or [s I | o]),
// with `stride` (>= instances); padding lanes repeat instance 0. Throws std::invalid_argument on
// missing or uneven palettes, or a path below an instance's.
std::vector<float> pack_palettes(Method method, const std::vector<InstancePalette>& instances, std::uint32_t stride, ScalePath path);
// As above, with path = batch_path(method, instances).
std::vector<float> pack_palettes(Method method, const std::vector<InstancePalette>& instances, std::uint32_t stride);
// Writes the palettes of consecutive lanes lane, lane + 1, ... (p[0] into `lane`) into a batch
// palette at `out`. They must lie in one tile of CS_LANES lanes, which is then written row by row.
// Throws std::invalid_argument when the lanes cross a tile, the palettes differ in size or one
// needs a more general path than `path`.
void write_lanes(Method method, ScalePath path, std::span<const InstancePalette> p, std::uint32_t lane, float* out);
// Whether a method on a path has small-batch kernels (kernels/skin_small.cl: the rigid DLB pair and
// LBS), whose palettes write_small packs: each lane's joints contiguous (cs_small_palette_index).
bool has_small_layout(Method method, ScalePath path);
void write_small(Method method, ScalePath path, std::span<const InstancePalette> p, std::uint32_t lane, float* out);
// Every instance in the small layout (the tools' and tests' packing).
std::vector<float> pack_small(Method method, const std::vector<InstancePalette>& instances, ScalePath path = ScalePath::kRigid);
// Fills the padding lanes [count, stride) of a batch palette of `joints` joints with lane 0's palette,
// so that the kernels' padding lanes compute finite values (vertex-major output keeps them).
void pad_lanes(Method method, ScalePath path, std::uint32_t joints, std::uint32_t count, std::uint32_t stride, float* out);

}  // namespace cs::skin
