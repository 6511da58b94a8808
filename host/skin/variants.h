// The table of kernel variants: which entry point of kernels/skin.cl serves a method on a scale
// path, with what weights, and the build options of a variant's program (influence slots, layout,
// format, tangents, lanes). The host names kernels only through this table.
#pragma once

#include "skin/contract.h"

#include <array>
#include <cstdint>
#include <string>

namespace cs::skin {

// One entry point. flops_per_vertex: its arithmetic per skinned vertex and lane (4 influences,
// positions and normals, FMA = 2), counted in the disassembly of the PoCL kernels' vertex loops
// (scripts/kernel_asm.py) for the rigid kernels and the two-phase one; the shared and uniform
// paths add what their source adds (3 mul; 4 FMA per influence after slot 0 and 6 more).
struct KernelEntry {
  Method method;
  ScalePath path;
  const char* name;
  int weights;  // CS_WEIGHTS_ABSOLUTE or CS_WEIGHTS_RELATIVE (abi.h): the rest weights it reads
  double flops_per_vertex;
};
inline constexpr std::array<KernelEntry, 10> kKernelEntries{{
    {Method::kLbs, ScalePath::kRigid, "skin_lbs", CS_WEIGHTS_ABSOLUTE, 220},
    {Method::kDlb, ScalePath::kRigid, "skin_dlb", CS_WEIGHTS_RELATIVE, 170},
    {Method::kDlb, ScalePath::kShared, "skin_dlb_shared", CS_WEIGHTS_RELATIVE, 173},
    {Method::kDlb, ScalePath::kUniform, "skin_dlb_uniform", CS_WEIGHTS_RELATIVE, 210},
    {Method::kDlb, ScalePath::kGeneral, "skin_dlb_scale", CS_WEIGHTS_ABSOLUTE, 385},
    {Method::kDlbPrecomputed, ScalePath::kRigid, "skin_dlb_precomputed", CS_WEIGHTS_RELATIVE, 150},
    {Method::kDlbPrecomputed, ScalePath::kShared, "skin_dlb_precomputed_shared", CS_WEIGHTS_RELATIVE, 153},
    {Method::kDlbPrecomputed, ScalePath::kUniform, "skin_dlb_precomputed_uniform", CS_WEIGHTS_RELATIVE, 190},
    {Method::kDlbPrecomputed, ScalePath::kGeneral, "skin_dlb_scale_precomputed", CS_WEIGHTS_ABSOLUTE, 365},
    {Method::kDlbScale, ScalePath::kGeneral, "skin_dlb_scale", CS_WEIGHTS_ABSOLUTE, 385},
}};
// The small-batch entry points (kernels/skin_small.cl: the lanes over vertices, for batches of at
// most CS_SMALL_BATCH instances): rigid DLB and LBS, absolute weights, no tangents, instance-major.
inline constexpr std::array<KernelEntry, 3> kSmallKernelEntries{{
    {Method::kLbs, ScalePath::kRigid, "skin_lbs_small", CS_WEIGHTS_ABSOLUTE, 220},
    {Method::kDlb, ScalePath::kRigid, "skin_dlb_small", CS_WEIGHTS_ABSOLUTE, 170},
    {Method::kDlbPrecomputed, ScalePath::kRigid, "skin_dlb_precomputed_small", CS_WEIGHTS_ABSOLUTE, 150},
}};
// The small-batch entry point of a method on a path (through kernel_path), nullptr if there is none.
const KernelEntry* small_kernel_entry(Method m, ScalePath path = ScalePath::kRigid);
// Whether a batch of `instances` takes the small-batch kernel: at most CS_SMALL_BATCH (where the
// 16-lane kernels become faster), one exists for the method and path, instance-major output without
// tangents. CROWDSKIN_SMALL_BATCH=0 turns it off (A/B).
bool takes_small_kernel(Method m, ScalePath path, Layout layout, bool tangents, std::uint32_t instances);

// The entry point of a method on a path (the path through kernel_path first).
const KernelEntry& kernel_entry(Method m, ScalePath path = ScalePath::kRigid);
inline const char* kernel_name(Method m, ScalePath path = ScalePath::kRigid) { return kernel_entry(m, path).name; }
inline double flops_per_vertex(Method m, ScalePath path = ScalePath::kRigid) { return kernel_entry(m, path).flops_per_vertex; }

// Lanes (instances) one work-item takes: 16 (float16), or 8 (float8) with CROWDSKIN_KERNEL_LANES=8
// (16 also accepted; any other value is an error). Palettes keep their blocks of CS_LANES either way.
std::uint32_t kernel_lanes();

// One compiled variant.
struct KernelVariant {
  Method method{Method::kDlb};
  ScalePath path{ScalePath::kRigid};
  Layout layout{Layout::kInstanceMajor};
  Format format{Format::kF32};
  bool tangents{false};
  std::uint32_t slots{4};   // influence slots: 4 or 8
  std::uint32_t lanes{16};  // lanes per work-item: 16 or 8
  bool small{false};        // the small-batch kernel (kernels/skin_small.cl; lanes ignored)
};
struct KernelBuild {
  const char* program;  // kernels/<program>.cl
  const KernelEntry* entry;
  std::string options;  // the program's build options
};
// The program, entry point and build options of a variant; throws std::invalid_argument for
// tangents in a format without them, slots / lanes the kernels do not have, or a small-batch variant
// that has no kernel.
KernelBuild kernel_build(const KernelVariant& v);

}  // namespace cs::skin
