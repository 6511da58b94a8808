// The double-precision reference result of a kernel method for one instance's palette: what every
// kernel is checked against.
#pragma once

#include "ref/skin.h"
#include "skin/palette.h"

namespace cs::skin {

// LBS; DLB (per-vertex or precomputed signs) of the rigid parts after
// the palette's scale phase (two-phase where it is not rigid).
// `blend` DIB or QLB (no kernels; render and the tests) replace the rigid blend of a DLB palette.
ref::Skinned reference_skin(Method method, const ref::Mesh& mesh, const InstancePalette& p,
                            ref::RigidBlend blend = ref::RigidBlend::kDlb);


}  // namespace cs::skin
