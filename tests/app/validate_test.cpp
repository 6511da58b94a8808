// crowdskin validate: every kernel against the reference on the shared glTF models and the bundled
// characters, and the command's exit codes.
#include "app/validate.h"
#include "asset/generate.h"
#include "asset/gltf_export.h"
#include "asset/gltf_import.h"

#include "support/opencl.h"
#include "support/shared_assets.h"

#include "support/cli.h"
#include "support/kernels.h"

#include <gtest/gtest.h>

#include <array>
#include <fstream>
#include <iterator>
#include <sys/wait.h>

namespace {

void expect_all_pass(cs::cl::Runtime& rt, const std::string& path, std::uint32_t instances, std::uint32_t frames) {
  SCOPED_TRACE(path);
  const auto c = cs::asset::load_gltf(path);
  cs::app::ValidateOptions opt;
  opt.instances = instances;
  opt.frames = frames;
  for (auto layout : {cs::skin::Layout::kInstanceMajor, cs::skin::Layout::kVertexMajor}) {
    opt.layout = layout;
    for (const auto& r : cs::app::validate(rt, c, opt)) {
      EXPECT_TRUE(r.pass()) << cs::skin::method_name(r.method) << ": max rel " << r.max_rel << ", normal " << r.max_normal_deg
                            << " deg, non-finite " << r.non_finite;
      EXPECT_GT(r.vertices_checked, 0u);
    }
  }
}

using cs::test::run;

}  // namespace

TEST(Validate, SharedModels) {
  CROWDSKIN_REQUIRE_OPENCL();
  CROWDSKIN_REQUIRE_SHARED_ASSETS();
  for (const char* rel : {"RiggedSimple/glTF-Binary/RiggedSimple.glb", "RiggedFigure/glTF-Binary/RiggedFigure.glb",
                          "CesiumMan/glTF-Binary/CesiumMan.glb", "SimpleSkin/glTF/SimpleSkin.gltf",
                          "AssetGenerator-Animation_Skin/Animation_Skin_06.gltf", "AssetGenerator-Animation_Skin/Animation_Skin_08.gltf",
                          "InterpolationTest/glTF-Binary/InterpolationTest.glb"})
    expect_all_pass(*rt, cs::test::shared(rel), 19, 3);
}

TEST(Validate, BundledCharacters) {
  CROWDSKIN_REQUIRE_OPENCL();
  for (const auto& g : cs::asset::generated_assets()) expect_all_pass(*rt, cs::asset::assets_dir() + "/" + g.file, 17, 3);
}

TEST(ValidateCommand, JsonAndExitZero) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto r = run("validate --instances 5 --frames 2 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* key : {"\"device\": ", "\"lbs\": {", "\"dlb\": {", "\"dlb-precomputed\": {", "\"dlb-scale\": {",
                          "\"max_rel_position_error\": ", "\"max_normal_angle_deg\": ", "\"non_finite\": 0", "\"tolerance\": {"})
    EXPECT_NE(r.out.find(key), std::string::npos) << key << "\n" << r.out;
}

// A kernel that is wrong on purpose (through the override directory) must fail validation: exit 1.
TEST(ValidateCommand, AWrongKernelExitsOne) {
  CROWDSKIN_REQUIRE_OPENCL();
  // LBS of the heaviest joint only.
  const std::string dir = cs::test::mutated_kernels("wrong", "skin.cl", "store(out, row, prm, v, i0, rows_point(m, rest_position(geom, v))",
                                                    "store(out, row, prm, v, i0, rows_point(m0, rest_position(geom, v))");
  const auto r = run("validate --method lbs --instances 4 --frames 2", "CROWDSKIN_KERNEL_DIR=" + dir);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("FAIL"), std::string::npos) << r.out;
  std::filesystem::remove_all(dir);
}

// Every vertex format validates on the bundled characters within its own tolerance; f16 really is
// half precision (its error is far above float32's, far below its tolerance's bound).
TEST(Validate, EveryVertexFormatOnTheBundledCharacters) {
  CROWDSKIN_REQUIRE_OPENCL();
  for (const auto& g : cs::asset::generated_assets()) {
    SCOPED_TRACE(g.file);
    const auto c = cs::asset::load_gltf(cs::asset::assets_dir() + "/" + g.file);
    for (cs::skin::Format f : {cs::skin::Format::kOct16, cs::skin::Format::kF16}) {
      cs::app::ValidateOptions opt;
      opt.instances = 9;
      opt.frames = 2;
      opt.format = f;
      for (const auto& r : cs::app::validate(*rt, c, opt)) {
        EXPECT_TRUE(r.pass()) << cs::skin::format_name(f) << " " << cs::skin::method_name(r.method) << ": max rel " << r.max_rel << ", normal "
                              << r.max_normal_deg << " deg";
        if (f == cs::skin::Format::kF16) {
          EXPECT_GT(r.max_rel, 1e-5) << cs::skin::method_name(r.method);
        }
      }
    }
  }
}

TEST(ValidateCommand, TheTruthCheckFailsAWrongTreatmentOfScale) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::string rigs = cs::test::temp_dir("truth-rigs");
  ASSERT_EQ(run("gen-assets --scaled-rigs " + rigs).code, 0);
  const std::string no_scale = cs::test::mutated_kernels("no-scale", "skin.cl", "scale3(dq_point(b, k, rest_position(geom, v)), s)", "dq_point(b, k, rest_position(geom, v))");
  // The mutated-kernel children build their programs for half a minute under the sanitizers; at
  // their exit LeakSanitizer's stop-the-world tracer was seen to crash under the suite's load (a
  // known intermittent sanitizer failure, exit 134 instead of 1), so they skip the leak check only
  // (the other validate runs keep it).
  const std::string no_leak_check = "ASAN_OPTIONS=\"${ASAN_OPTIONS:-}:detect_leaks=0\" ";
  auto r = run("validate " + rigs + "/walker_armature_0.01.glb --method dlb --instances 2 --frames 1",
               no_leak_check + "CROWDSKIN_KERNEL_DIR=" + no_scale);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("dlb FAILED: position"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("vertices with one matrix"), std::string::npos) << r.out;
  // Every influence's scale read from slot 0's entry (weights kept): exact where a vertex's joints
  // share a scale, off on blends across the left shoulder, scaled x5 (uniformly, so the uniform path).
  cs::asset::Character c = cs::asset::make_crowd_walker();
  for (auto& n : c.nodes)
    if (n.name == "shoulder_L") n.rest.scale = glm::dvec3(5.0);
  cs::asset::save_gltf(c, rigs + "/big_shoulder.glb");
  const std::string slot0 = cs::test::mutated_kernels("slot0-scale", "skin.cl", "s = fma(CS_VLOAD(0, q), w, s);",
                                            "s = fma(CS_VLOAD(0, palette_at(pal, CS_DQ_UNIFORM_FLOATS, CS_DQ_FLOATS, pjoints, jv[0], i0)), w, s);");
  r = run("validate " + rigs + "/big_shoulder.glb --method dlb --instances 2 --frames 2", no_leak_check + "CROWDSKIN_KERNEL_DIR=" + slot0);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("blended vertices with a scaled joint"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("vertices with one matrix"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("'shoulder_L' (weight"), std::string::npos) << r.out;
  EXPECT_EQ(run("validate " + rigs + "/big_shoulder.glb --method dlb --instances 2 --frames 2").code, 0);
  EXPECT_EQ(run("validate " + rigs + "/walker_armature_0.01.glb --method dlb --instances 2 --frames 1").code, 0);
}

// validate runs the engine's own path: per method the kernel variants the Service ran, the
// small-batch kernels at batches of 1..8, the 16-lane ones beyond, each scale path (the scale-path
// groups), a hidden instance and one at LOD 1; --json lists them.
TEST(ValidateCommand, ListsTheKernelsTheServiceRan) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto r = run("validate --instances 17 --frames 2 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* key :
       {"{\"kernel\": \"skin_lbs_small\", \"scale_path\": \"rigid\", \"small_batch\": true, \"batch_sizes\": [1, 2, 3, 4, 5, 6, 7, 8",
        "{\"kernel\": \"skin_lbs\", \"scale_path\": \"rigid\", \"small_batch\": false", "{\"kernel\": \"skin_dlb_small\"",
        "{\"kernel\": \"skin_dlb\", \"scale_path\": \"rigid\"", "{\"kernel\": \"skin_dlb_shared\", \"scale_path\": \"shared\"",
        "{\"kernel\": \"skin_dlb_uniform\", \"scale_path\": \"uniform\"", "{\"kernel\": \"skin_dlb_scale\", \"scale_path\": \"general\"",
        "{\"kernel\": \"skin_dlb_precomputed_small\"", "{\"kernel\": \"skin_dlb_scale_precomputed\"", "\"lods\": [0, 1]",
        "\"hidden_checked\": 1,", "\"kernels_not_run\": []"})
    EXPECT_NE(r.std_out.find(key), std::string::npos) << key << "\n" << r.std_out;
  // With fewer instances the rig's own 16-lane rigid kernels do not run, and validate says so.
  const auto few = run("validate --method dlb --instances 9 --frames 1");
  EXPECT_EQ(few.code, 0) << few.out;
  EXPECT_NE(few.out.find("dlb did not run skin_dlb (rigid): not checked"), std::string::npos) << few.out;
}

// Tolerances relative to the skinned result: a correct kernel passes on a x100 armature (the skinned
// walker 100 times its rest mesh, three.js's RobotExpressive's case, which failed at 1.2e-5 of the
// rest diagonal) and under a 0.01 one.
TEST(ValidateCommand, PassesScaledArmaturesWithCorrectKernels) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::string rigs = cs::test::temp_dir("validate-armatures");
  ASSERT_EQ(run("gen-assets --scaled-rigs " + rigs).code, 0);
  for (const char* name : {"walker_armature_100", "walker_armature_0.01"}) {
    const auto r = run("validate " + rigs + "/" + name + ".glb --instances 9 --frames 2");
    EXPECT_EQ(r.code, 0) << name << "\n" << r.out;
  }
}

namespace {
// A kernel family broken on purpose must fail validate, naming the kernel the failure came from.
void expect_mutation_fails(const std::string& name, const std::string& file, const std::string& from, const std::string& to,
                           const std::string& method, const std::string& kernel) {
  const std::string dir = cs::test::mutated_kernels(name, file, from, to);
  // As in TheTruthCheckFailsAWrongTreatmentOfScale: the children skip LeakSanitizer's exit check only.
  const auto r = run("validate --method " + method + " --instances 17 --frames 2", "ASAN_OPTIONS=\"${ASAN_OPTIONS:-}:detect_leaks=0\" CROWDSKIN_KERNEL_DIR=" + dir);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find(method + " FAILED: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("worst kernel: " + kernel + " ("), std::string::npos) << kernel << "\n" << r.out;
  std::filesystem::remove_all(dir);
}
}  // namespace

// The small-batch kernels (issue 14's example: x + 0.25 in skin_small.cl passed `validate --instances 1`).
TEST(ValidateMutations, SmallBatchPosition) {
  CROWDSKIN_REQUIRE_OPENCL();
  expect_mutation_fails("small-x", "skin_small.cl", "s[0] = p.x;", "s[0] = p.x + 0.25f;", "dlb", "skin_dlb_small");
}
// Their row list ignored: the instance at LOD 1 (row 2 of its batch) lands in row 0.
TEST(ValidateMutations, SmallBatchRows) {
  CROWDSKIN_REQUIRE_OPENCL();
  expect_mutation_fails("small-rows", "skin_small.cl", "out + (size_t)rows[i] * prm.instance_stride", "out + (size_t)i * prm.instance_stride",
                        "lbs", "skin_lbs_small");
}
TEST(ValidateMutations, RigidDualQuaternion) {
  CROWDSKIN_REQUIRE_OPENCL();
  expect_mutation_fails("dlb-rotate", "skin.cl", "i0, dq_point(b, k, rest_position(geom, v)), dq_rotate", "i0, dq_rotate(b, k, rest_position(geom, v)), dq_rotate",
                        "dlb-precomputed", "skin_dlb_precomputed");
}
// The shared path's scale dropped: caught on any rig (the scale-path group's root scale 2).
TEST(ValidateMutations, SharedScale) {
  CROWDSKIN_REQUIRE_OPENCL();
  expect_mutation_fails("shared", "skin.cl", "scale3(dq_point(b, k, rest_position(geom, v)), s)", "dq_point(b, k, rest_position(geom, v))", "dlb",
                        "skin_dlb_shared");
}
// The uniform path's phase offsets dropped (the engine-fed group scales one joint by 1.25).
TEST(ValidateMutations, UniformOffsets) {
  CROWDSKIN_REQUIRE_OPENCL();
  expect_mutation_fails("uniform", "skin.cl", "return mk3(w0 * fma(s, p.x, ox), w0 * fma(s, p.y, oy), w0 * fma(s, p.z, oz));",
                        "return mk3(w0 * s * p.x, w0 * s * p.y, w0 * s * p.z);", "dlb", "skin_dlb_uniform");
}
// The two-phase kernel's phase one dropped (the engine-fed group with a joint scaled (1.25, 1, 0.8)).
TEST(ValidateMutations, GeneralScalePhase) {
  CROWDSKIN_REQUIRE_OPENCL();
  expect_mutation_fails("general", "skin.cl", "const v3 p1 = rows_point(m, rest_position(geom, v));", "const v3 p1 = rest_position(geom, v);", "dlb",
                        "skin_dlb_scale");
}
