// The double-precision CPU reference skinning: one function per method, over a ref::Mesh and a
// per-joint palette. It is the oracle every OpenCL kernel is tested against (`crowdskin validate`).
//
// All functions validate first and throw ref::InvalidInput (the message names the vertex or palette
// entry and the rule). Output normals are unit length (LBS and phase one of two-phase renormalise
// after the cofactor transform; rotations keep the input length, so unit input normals stay unit).
// Tangents: xyz transformed like a surface direction, w (the handedness) copied.
#pragma once

#include "dq/blend.h"
#include "ref/mesh.h"

#include <span>

namespace cs::ref {

using dq::Antipodality;
using dq::dualquatd;

// LBS (paper, Eq. 1): v' = (sum w_i C_i) v. `palette` holds C_i as 4x4 affine matrices (the last row
// is ignored). Normals by the cofactor (inverse transpose up to scale) of the blended 3x3. Where
// that collapses (a rank-deficient blend, e.g. the candy wrapper's middle ring), the normal is
// transformed by the heaviest influence's cofactor instead, and left as given if that is zero too.
Skinned skin_lbs(const Mesh& mesh, std::span<const glm::dmat4> palette);

// DLB (paper, Eq. 11, Algorithm 1) over unit dual quaternions. kPerVertex resolves antipodality per
// vertex with Algorithm 2 (the default); kAsGiven blends the palette's signs as they are (use with
// dq::sign_against_parent, end of Section 4.1). A degenerate blend (real part below
// dq::kDegenerateBlend * sum|w|) uses the heaviest influence's transform.
Skinned skin_dlb(const Mesh& mesh, std::span<const dualquatd> palette, Antipodality mode = Antipodality::kPerVertex);

// QLB, for the artefact comparisons (paper, Fig. 6): each C_i split into (q_i, t_i) about the model
// origin; q = normalise(sum w_i q_i) (Algorithm 2 signs), t = sum w_i t_i, v' = q v q* + t.
Skinned skin_qlb(const Mesh& mesh, std::span<const dualquatd> palette);

// DIB skinning, the gold standard (Algorithm 3), per vertex with `options`.
Skinned skin_dib(const Mesh& mesh, std::span<const dualquatd> palette, const dq::DibOptions& options = {});

// The rigid blend of the dual quaternion methods: DLB (Eq. 11), DIB (Algorithm 3) or QLB.
enum class RigidBlend { kDlb, kDib, kQlb };

// Two-phase scale/shear skinning (paper, Section 4.2): phase one blends the scale/shear matrices C'_i
// linearly, v1 = (sum w_i C'_i) v, normals by its cofactor; phase two is the rigid blend (DLB by
// default; DIB and QLB as their functions above) of the rigid C''_i. It is how every dual quaternion
// method skins a rig with scale (skin/scale_split.h): where a vertex has one influence the result is
// C''_i C'_i v exactly.
Skinned skin_two_phase(const Mesh& mesh, std::span<const glm::dmat4> scale_palette,
                       std::span<const dualquatd> rigid_palette, Antipodality mode = Antipodality::kPerVertex,
                       RigidBlend blend = RigidBlend::kDlb);

// Palette checks shared by the methods: finite entries; unit dual quaternions within 1e-6.
void validate_palette(std::span<const glm::dmat4> palette, const char* what);
void validate_palette(std::span<const dualquatd> palette, const char* what);

}  // namespace cs::ref
