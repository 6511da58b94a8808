// Issue 08's rigs with scale, as exporters write them: every kernel against glTF's own result (LBS
// of the truth matrices) through validate, the path each takes, and the size each comes out at.
#include "app/validate.h"
#include "asset/scaled_rigs.h"

#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "ref/character_mesh.h"
#include "asset/gltf_import.h"

#include "support/cli.h"
#include "support/opencl.h"
#include "support/shared_assets.h"
#include "skin/reference.h"

#include <gtest/gtest.h>

#include <map>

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
  const std::map<std::string, cs::skin::ScalePath> want = {
      {"walker_armature_0.01", cs::skin::ScalePath::kShared}, {"walker_armature_100", cs::skin::ScalePath::kShared},
      {"walker_x100_compensated", cs::skin::ScalePath::kRigid},
      {"attachments_x100", cs::skin::ScalePath::kUniform},     {"walker_animated_scale", cs::skin::ScalePath::kGeneral},
      {"walker_shear", cs::skin::ScalePath::kGeneral},         {"walker_mirrored", cs::skin::ScalePath::kGeneral},
      {"walker_stretchy", cs::skin::ScalePath::kGeneral},      {"walker_stretchy_armature_0.01", cs::skin::ScalePath::kGeneral},
      {"walker_squash_stretch", cs::skin::ScalePath::kGeneral}, {"walker_inherited_shear_armature_0.01", cs::skin::ScalePath::kGeneral}};
  ASSERT_EQ(rigs().size(), want.size());
  for (const auto& r : rigs()) {
    SCOPED_TRACE(r.name);
    cs::app::ValidateOptions opt;
    opt.instances = 5;
    opt.frames = 3;
    for (const auto& m : cs::app::validate(*rt, r.character, opt)) {
      EXPECT_TRUE(m.pass()) << cs::skin::method_name(m.method) << ": " << m.failure();
      EXPECT_GT(m.rigid_vertices, 0u);
      if (m.method == cs::skin::Method::kDlb || m.method == cs::skin::Method::kDlbPrecomputed) {
        EXPECT_EQ(m.path, want.at(r.name)) << cs::skin::method_name(m.method) << ": " << m.path_reason;
      }
      std::printf("%-24s %-16s path %-8s 1-matrix %.2e  blend %.2e  scaled blend %.2e  (%s)\n", r.name.c_str(), cs::skin::method_name(m.method),
                  cs::skin::scale_path_name(m.path), m.rigid_vs_lbs, m.blend_vs_lbs, m.scaled_blend_vs_lbs, m.path_reason.c_str());
    }
  }
}

// The reasons name the deciding joint and its scale.
TEST(ScaledRigs, ReasonsNameTheJointAndItsScale) {
  CROWDSKIN_REQUIRE_OPENCL();
  cs::app::ValidateOptions opt;
  opt.instances = 2;
  opt.frames = 1;
  opt.methods = {cs::skin::Method::kDlb};
  auto reason = [&](const std::string& name) { return cs::app::validate(*rt, rig(name).character, opt).at(0).path_reason; };
  EXPECT_NE(reason("walker_armature_0.01").find("uniform scale 0.01 on joint 'hips'"), std::string::npos) << reason("walker_armature_0.01");
  EXPECT_NE(reason("walker_mirrored").find("mirror"), std::string::npos) << reason("walker_mirrored");
  EXPECT_NE(reason("walker_shear").find("non-uniform scale or shear"), std::string::npos) << reason("walker_shear");
  EXPECT_NE(reason("walker_x100_compensated").find("within 1e-05 of 1"), std::string::npos) << reason("walker_x100_compensated");
}

// As a user meets them: `gen-assets --scaled-rigs DIR` writes the rigs as .glb files (through the
// exporter and the loader, which must accept inverse binds scaled by 1e-4); `inspect` says what scale
// each carries and which path the dual quaternion methods take; `validate` passes them, the
// shared-scale one reporting its path and why in --json.
TEST(ScaledRigs, InspectAndValidateThemAsFiles) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::string dir = cs::test::temp_dir("scaled-rigs");
  auto r = cs::test::run("gen-assets --scaled-rigs " + dir + "/missing");  // a folder that is not there: named
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_NE(r.out.find(dir + "/missing"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("does not exist"), std::string::npos) << r.out;
  r = cs::test::run("gen-assets --scaled-rigs " + dir);
  ASSERT_EQ(r.code, 0) << r.out;
  const std::map<std::string, std::string> says = {
      {"walker_armature_0.01", "scale: global uniform 0.01; the dual quaternion methods take the shared path"},
      {"walker_x100_compensated", "scale: none; the dual quaternion methods take the rigid path"},
      {"attachments_x100", "scale: per-joint uniform; the dual quaternion methods take the uniform path"},
      {"walker_animated_scale", "scale: non-uniform, animated; the dual quaternion methods take the general path"},
      {"walker_shear", "scale: non-uniform; the dual quaternion methods take the general path (non-uniform scale or shear (singular values 1.7, 1, 1) on joint 'shoulder_L'"},
      {"walker_mirrored", "mirrored joints: 'shoulder_L', 'elbow_L'"}};
  for (const auto& [name, text] : says) {
    r = cs::test::run("inspect " + dir + "/" + name + ".glb");
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find(text), std::string::npos) << name << ":\n" << r.out;
  }
  r = cs::test::run("validate " + dir + "/walker_armature_0.01.glb --instances 3 --frames 2 --json");
  EXPECT_EQ(r.code, 0) << r.out;
  for (const char* key : {"\"scale_path\": \"shared\"", "\"scale_path_reason\": \"uniform scale 0.01 on joint 'hips'\"", "\"rigid_vs_lbs\": ",
                          "\"blend_vs_lbs\": ", "\"scaled_blend_vs_lbs\": ", "\"worst_blend\": \"vertex "})
    EXPECT_NE(r.std_out.find(key), std::string::npos) << key << "\n" << r.std_out;
}

// A joint scaled to zero on one axis that influences vertices: `inspect` and `validate` name it, and
// every kernel's output stays finite (validate counts non-finite vertices and passes).
TEST(ScaledRigs, ASingularJointIsNamedAndSkinsFinite) {
  CROWDSKIN_REQUIRE_OPENCL();
  cs::asset::Character c = rig("walker_shear").character;
  for (auto& n : c.nodes)
    if (n.name == "elbow_L") n.rest.scale = glm::dvec3(1.0, 0.0, 1.0);
  const std::string dir = cs::test::temp_dir("singular-rig");
  cs::asset::save_gltf(c, dir + "/singular.glb");
  auto r = cs::test::run("inspect " + dir + "/singular.glb");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("SINGULAR (zero scale) joints influencing vertices: 'elbow_L'"), std::string::npos) << r.out;
  r = cs::test::run("validate " + dir + "/singular.glb --instances 2 --frames 2");
  EXPECT_NE(r.out.find("singular matrix (zero scale) on joint 'elbow_L'"), std::string::npos) << r.out;
  cs::app::ValidateOptions opt;
  opt.instances = 3;
  opt.frames = 2;
  for (const auto& m : cs::app::validate(*rt, cs::asset::load_gltf(dir + "/singular.glb"), opt)) {
    EXPECT_EQ(m.non_finite, 0u) << cs::skin::method_name(m.method);
    EXPECT_EQ(m.singular_joint, "elbow_L") << cs::skin::method_name(m.method);
    EXPECT_LE(m.rigid_vs_lbs, m.tolerance.position_rel) << cs::skin::method_name(m.method);
  }
}

// A scale shared by the whole rig factors out exactly, blends included: every dual quaternion
// method on the walker under a 0.01 armature is 0.01 times the same method on the walker (with
// dlb-scale's proportions too), as LBS is. With a centre per joint instead, blends were 1.6 % of
// the unscaled diagonal off (a hundred times the scaled character's size).
TEST(ScaledRigs, ASharedScaleFactorsOutOfEveryMethod) {
  const cs::asset::Character walker = cs::asset::make_crowd_walker();
  const cs::asset::Character& small = rig("walker_armature_0.01").character;
  const cs::ref::Mesh mesh = cs::ref::to_ref_mesh(walker);
  for (cs::skin::Method m : cs::skin::all_methods()) {
    double worst = 0, size = 0, normal = 0;
    const auto specs = cs::anim::varied_instances(walker, 3, 5, true, m == cs::skin::Method::kDlbScale);
    for (const auto& spec : specs)
      for (double t : {0.0, 0.37}) {
        const auto a = cs::skin::reference_skin(m, mesh, cs::anim::instance_palette(walker, spec, t, m));
        const auto b = cs::skin::reference_skin(m, mesh, cs::anim::instance_palette(small, spec, t, m));
        for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
          worst = std::max(worst, glm::length(b.positions[v] - 0.01 * a.positions[v]));
          size = std::max(size, glm::length(a.positions[v]));
          normal = std::max(normal, glm::length(b.normals[v] - a.normals[v]));
        }
      }
    // The unscaled walker's DLB palettes are composed as rotation-translation pairs from the locals,
    // the scaled one's split from matrices: the same transforms up to the clips' float keys (1e-8).
    EXPECT_LT(worst, 1e-9 * size) << cs::skin::method_name(m);
    EXPECT_LT(normal, 1e-7) << cs::skin::method_name(m);
    std::printf("%-16s 0.01 rig against 0.01 x the walker: positions %.2e of the walker's size, normals %.2e\n", cs::skin::method_name(m),
                worst / size, normal);
  }
}
