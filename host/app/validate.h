// `crowdskin validate`: skins a character through the engine (crowdskin::Service: its palettes, lanes,
// rows, batches and kernel choice) and with the double-precision reference, and reports the
// differences per method against named tolerances, per kernel variant the Service ran. The Service
// skins batches of 1 to 8 instances (the small-batch kernels where the path has one) and one of
// `instances` (the 16-lane kernels, one instance hidden every other frame and one at a second LOD),
// and groups whose poses take each scale path (a uniform root scale: shared; engine-fed poses with
// one joint's local scale times 1.25: uniform, or times (1.25, 1, 0.8): general). The reference skins the
// model-matrix palettes (anim::instance_palette without the Service's bind paths); both are checked
// against glTF's own result, LBS of the truth matrices in double.
#pragma once

#include "anim/crowd.h"
#include "cl/runtime.h"

#include <string>
#include <vector>

namespace cs::app {

// Named tolerances for float32 kernels against the double reference.
struct Tolerance {
  double position_rel{1e-5};   // max |p - p_ref| / the skinned result's extent (skinned_extent)
  double normal_deg{0.05};     // max angle between kernel and reference normals
  // Against glTF's own result (LBS of the truth matrices, anim::truth_matrices, in double): vertices
  // with one matrix (one influence, or all influences the same matrix) within position_rel; blended
  // vertices with a scaled joint within blend_rel of the diagonal beyond the rotational allowance.
  // DLB differs from LBS on blends by design (no candy wrapper), by up to about r (1 - cos(theta / 2))
  // at a distance r from joints whose rotations differ by theta (LBS's chord against DLB's arc), so
  // the check takes what exceeds that allowance: a wrong treatment of scale does by far. blend_vs_lbs
  // reports every blended vertex without the allowance.
  double blend_rel{kBlendVsLbs};
  static constexpr double kBlendVsLbs = 0.05;
};
Tolerance tolerance_for(skin::Method m, skin::Format f = skin::Format::kF32);

// What position errors are relative to: the larger of the skinned positions' bounding-box diagonal
// and their largest distance from the origin (float keeps 24 bits of either), at least 1e-30. A x100
// rig is measured against its x100 size, one under a 0.01 armature against its hundredth.
double skinned_extent(const std::vector<glm::dvec3>& positions);

// One kernel variant the Service ran for a method: its entry point, path and kind, the batch sizes
// and LODs it ran at, and its worst position error against the reference (of the skinned extent).
struct KernelReport {
  std::string kernel;
  skin::ScalePath path{skin::ScalePath::kRigid};
  bool small{false};
  std::vector<std::uint32_t> batch_sizes;  // ascending, distinct
  std::vector<int> lods;                   // ascending, distinct
  std::size_t instances_checked{0};        // instance-frames
  double max_rel{0};
  std::size_t non_finite{0};               // vertices whose output was not finite
};
// "skin_dlb_small (rigid, small-batch; batches of 1, 2, 3; LOD 0, 1)".
std::string kernel_label(const KernelReport& k);

struct MethodReport {
  skin::Method method{skin::Method::kDlb};
  double max_abs{0}, mean_abs{0}, max_rel{0}, max_normal_deg{0};
  std::size_t non_finite{0};
  std::size_t vertices_checked{0};
  Tolerance tolerance;
  // The kernel against glTF's LBS (relative to the skinned result's diagonal, per instance and frame:
  // a rig under a 0.01 armature comes out a hundredth of its rest size): on vertices with one matrix, and on
  // blended ones, with the worst blended vertex named (its joints and their scales).
  // blend_vs_lbs over every blended vertex; scaled_blend_vs_lbs over those with a joint whose matrix
  // has scale, beyond the rotational allowance (the one that fails), and its worst vertex.
  double rigid_vs_lbs{0}, blend_vs_lbs{0}, scaled_blend_vs_lbs{0};
  std::size_t rigid_vertices{0}, blend_vertices{0}, scaled_blend_vertices{0};
  std::string worst_blend;
  // The scale path the kernels took (the most general over instances and frames) and why; the first
  // singular joint that influences vertices ("" if none).
  skin::ScalePath path{skin::ScalePath::kRigid};
  std::string path_reason, singular_joint;
  std::vector<KernelReport> kernels;      // the variants the Service ran, in the order first seen
  std::vector<std::string> not_run;       // the method's variants it did not run ("skin_dlb (rigid)"): not checked
  std::size_t hidden_checked{0};          // instance-frames of hidden instances (their output kept)
  double hidden_max_rel{0};               // and their worst error against the frame they were last skinned at
  bool pass_reference() const {
    return non_finite == 0 && max_rel <= tolerance.position_rel && max_normal_deg <= tolerance.normal_deg && hidden_max_rel <= tolerance.position_rel;
  }
  bool pass_truth() const { return rigid_vs_lbs <= tolerance.position_rel && scaled_blend_vs_lbs <= tolerance.blend_rel; }
  bool pass() const { return pass_reference() && pass_truth(); }
  // Why it failed, naming the vertex and joints ("" when it passed).
  std::string failure() const;
};

struct ValidateOptions {
  std::vector<skin::Method> methods{skin::all_methods()};
  // The largest batch: batches of 1 .. min(8, instances) run too, and one of `instances` when more
  // than 8 (the 16-lane kernels; the Service may split it into batches of its own).
  std::uint32_t instances{17};
  std::uint32_t frames{4};
  double fps{30};
  std::uint64_t seed{1};
  skin::Layout layout{skin::Layout::kInstanceMajor};
  skin::Format format{skin::Format::kF32};
  double blend_rel{Tolerance::kBlendVsLbs};  // --blend-limit
};

// `c`: LOD 0 (with the skeleton and clips), or a character whose parts are named for LODs; where it
// has one LOD, LOD 1 is the same mesh with each part's vertices in reverse order (a second rest mesh
// the LOD instance must be read from). Runs on rt's device, context and queue.
std::vector<MethodReport> validate(cl::Runtime& rt, const asset::Character& c, const ValidateOptions& opt);

// The report as one JSON object / as a table.
std::string validate_json(const cl::Runtime& rt, const std::string& model, const ValidateOptions& opt,
                          const std::vector<MethodReport>& r);
std::string validate_table(const cl::Runtime& rt, const std::string& model, const ValidateOptions& opt,
                           const std::vector<MethodReport>& r);

}  // namespace cs::app
