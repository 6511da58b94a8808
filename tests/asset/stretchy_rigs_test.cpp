// Issue 14's stretchy rigs (asset/scaled_rigs.h): non-uniform scale animated on parented chains,
// propagated to the children as glTF does, at armature scale 1 and under a 0.01 armature. Every
// method against glTF's own result (LBS of G_j IBM_j): vertices with one matrix exact, blends within
// 2 % of the skinned diagonal beyond DLB's rotational allowance; the torn rig as a regression.
#include "app/validate.h"
#include "asset/scaled_rigs.h"

#include "anim/crowd.h"
#include "ref/character_mesh.h"
#include "skin/reference.h"

#include "support/opencl.h"

#include <gtest/gtest.h>

namespace {
const cs::asset::ScaledRig& rig(const std::string& name) {
  static const auto rigs = cs::asset::scaled_rigs();
  for (const auto& r : rigs)
    if (r.name == name) return r;
  throw std::logic_error("no rig " + name);
}
const char* const kStretchy[] = {"walker_stretchy", "walker_stretchy_armature_0.01", "walker_squash_stretch",
                                 "walker_inherited_shear_armature_0.01"};
constexpr double kStretchyBlend = 0.02;  // the limit: 2 % of the skinned diagonal beyond the allowance
}  // namespace

TEST(StretchyRigs, EveryMethodMatchesGltfWithinTwoPercent) {
  CROWDSKIN_REQUIRE_OPENCL();
  for (const char* name : kStretchy) {
    SCOPED_TRACE(name);
    cs::app::ValidateOptions opt;
    opt.instances = 4;
    opt.frames = 4;
    opt.blend_rel = kStretchyBlend;
    for (const auto& m : cs::app::validate(*rt, rig(name).character, opt)) {
      EXPECT_TRUE(m.pass()) << cs::skin::method_name(m.method) << ": " << m.failure();
      EXPECT_GT(m.rigid_vertices, 0u);
      if (m.method != cs::skin::Method::kLbs) {
        EXPECT_GT(m.scaled_blend_vertices, 0u) << cs::skin::method_name(m.method);
        EXPECT_EQ(m.path, cs::skin::ScalePath::kGeneral) << cs::skin::method_name(m.method) << ": " << m.path_reason;
      }
      std::printf("%-38s %-16s 1-matrix %.2e  blend %.2e  scaled blend beyond allowance %.2e\n", name, cs::skin::method_name(m.method),
                  m.rigid_vs_lbs, m.blend_vs_lbs, m.scaled_blend_vs_lbs);
    }
  }
}

// The rig issue 14 found torn (stretch-to chains under a 0.01 armature; the figures before and after
// are in docs/ACCURACY.md): with continuous phases the 0.01
// armature factors out of every method exactly, so the rig skins as 0.01 times the unscaled one,
// blends included, and the worst blended vertex (the left thigh against the hips) stays put.
TEST(StretchyRigs, TheTornRigIsTheUnscaledOneScaled) {
  const cs::asset::Character& big = rig("walker_stretchy").character;
  const cs::asset::Character& small = rig("walker_stretchy_armature_0.01").character;
  const cs::ref::Mesh mesh = cs::ref::to_ref_mesh(big);
  for (cs::skin::Method m : cs::skin::all_methods()) {
    double worst = 0, size = 0;
    const auto specs = cs::anim::varied_instances(big, 3, 7, true, m == cs::skin::Method::kDlbScale);
    for (const auto& spec : specs)
      for (double t : {0.0, 0.1, 0.37}) {
        const auto a = cs::skin::reference_skin(m, mesh, cs::anim::instance_palette(big, spec, t, m));
        const auto b = cs::skin::reference_skin(m, mesh, cs::anim::instance_palette(small, spec, t, m));
        for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
          worst = std::max(worst, glm::length(b.positions[v] - 0.01 * a.positions[v]));
          size = std::max(size, glm::length(a.positions[v]));
        }
      }
    EXPECT_LT(worst, 1e-9 * size) << cs::skin::method_name(m);
    std::printf("%-16s stretchy rig under 0.01 against 0.01 x the unscaled one: %.2e of its size\n", cs::skin::method_name(m), worst / size);
  }
}
