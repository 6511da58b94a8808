// Issue 08's rigs with scale, as exporters write them: every kernel against glTF's own result (LBS
// of the truth matrices) through validate, the path each takes, and the size each comes out at.
#include "app/validate.h"
#include "asset/scaled_rigs.h"

#include "support/opencl.h"

#include <gtest/gtest.h>

namespace {
const std::vector<cs::asset::ScaledRig>& rigs() {
  static const auto r = cs::asset::scaled_rigs();
  return r;
}
const cs::asset::ScaledRig& rig(const std::string& name) {
  for (const auto& r : rigs())
    if (r.name == name) return r;
  throw std::logic_error("no rig " + name);
}
}  // namespace

// Every method on every rig: vertices with one matrix on glTF's result within the position tolerance,
// blended vertices with a scaled joint within the blend limit, and the path the issue names.
TEST(ScaledRigs, EveryMethodMatchesGltfOnEveryRig) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::map<std::string, cs::anim::ScalePath> want = {
      {"walker_armature_0.01", cs::anim::ScalePath::kUniform}, {"walker_x100_compensated", cs::anim::ScalePath::kRigid},
      {"attachments_x100", cs::anim::ScalePath::kUniform},     {"walker_animated_scale", cs::anim::ScalePath::kGeneral},
      {"walker_shear", cs::anim::ScalePath::kGeneral},         {"walker_mirrored", cs::anim::ScalePath::kGeneral}};
  ASSERT_EQ(rigs().size(), want.size());
  for (const auto& r : rigs()) {
    SCOPED_TRACE(r.name);
    cs::app::ValidateOptions opt;
    opt.instances = 5;
    opt.frames = 3;
    for (const auto& m : cs::app::validate(*rt, r.character, opt)) {
      EXPECT_TRUE(m.pass()) << cs::cl::method_name(m.method) << ": " << m.failure();
      EXPECT_GT(m.rigid_vertices, 0u);
      if (m.method == cs::cl::Method::kDlb || m.method == cs::cl::Method::kDlbPrecomputed) {
        EXPECT_EQ(m.path, want.at(r.name)) << cs::cl::method_name(m.method) << ": " << m.path_reason;
      }
      std::printf("%-24s %-16s path %-8s 1-matrix %.2e  blend %.2e  scaled blend %.2e  (%s)\n", r.name.c_str(), cs::cl::method_name(m.method),
                  cs::anim::scale_path_name(m.path), m.rigid_vs_lbs, m.blend_vs_lbs, m.scaled_blend_vs_lbs, m.path_reason.c_str());
    }
  }
}

// The reasons name the deciding joint and its scale.
TEST(ScaledRigs, ReasonsNameTheJointAndItsScale) {
  CROWDSKIN_REQUIRE_OPENCL();
  cs::app::ValidateOptions opt;
  opt.instances = 2;
  opt.frames = 1;
  opt.methods = {cs::cl::Method::kDlb};
  auto reason = [&](const std::string& name) { return cs::app::validate(*rt, rig(name).character, opt).at(0).path_reason; };
  EXPECT_NE(reason("walker_armature_0.01").find("uniform scale 0.01 on joint 'hips'"), std::string::npos) << reason("walker_armature_0.01");
  EXPECT_NE(reason("walker_mirrored").find("mirror"), std::string::npos) << reason("walker_mirrored");
  EXPECT_NE(reason("walker_shear").find("non-uniform scale or shear"), std::string::npos) << reason("walker_shear");
  EXPECT_NE(reason("walker_x100_compensated").find("within 1e-05 of 1"), std::string::npos) << reason("walker_x100_compensated");
}
