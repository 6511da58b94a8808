// crowdskin run: the main job end to end, its batches, memory shares and devices.
#include "app/run.h"
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "cl/runtime.h"
#include "io/json.h"

#include "support/bake.h"
#include "support/cli.h"
#include "support/files.h"
#include "support/opencl.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>

namespace {

using cs::test::run;

using cs::test::frame_files;
std::string read(const std::string& p) { return cs::test::read_file(p); }

}  // namespace

// run keeps one Service per method alive (the methods take turns each frame), so they share the
// memory cap: a crowd that fits one batch for one method is split into batches when four share it.
TEST(RunCommand, MethodsShareTheMemoryCap) {
  CROWDSKIN_REQUIRE_OPENCL();
  cs::app::RunOptions o;
  o.models = {"synthetic:5002,54,4"};
  o.instances = 512;  // about 64 MB of outputs and palettes per method
  o.frames = 1;
  o.max_batch = 0;
  o.roofline = false;
  o.memory_cap = std::size_t(256) << 20;
  o.methods = {cs::skin::Method::kDlb};
  const auto one = cs::app::run_crowd(o);
  ASSERT_EQ(one.reports.size(), 1u);
  EXPECT_EQ(one.reports[0].batches, 1u);
  o.methods = cs::skin::all_methods();  // 64 MB each
  const auto all = cs::app::run_crowd(o);
  ASSERT_EQ(all.reports.size(), 4u);
  for (const auto& r : all.reports) EXPECT_GE(r.batches, 2u) << cs::skin::method_name(r.method);
}

// Unset, run's batch size follows the device: on CPU devices (PoCL here) the whole crowd at once, as
// overlapping the pose threads with the kernels only shares the same cores; elsewhere 256, so that
// the host evaluates a batch while the device skins the one before. Given, it is used as it is.
TEST(RunCommand, BatchSizeFollowsTheDeviceUnlessGiven) {
  CROWDSKIN_REQUIRE_OPENCL();
  cs::app::RunOptions o;
  o.models = {"synthetic:500,20,4"};
  o.instances = 64;
  o.frames = 1;
  o.roofline = false;
  o.methods = {cs::skin::Method::kDlb};
  const bool cpu = cs::cl::select_device("").type == "CPU";
  const auto deflt = cs::app::run_crowd(o);
  EXPECT_EQ(deflt.max_batch, cpu ? 0u : 256u);
  if (cpu) {
    EXPECT_EQ(deflt.reports[0].batches, 1u);
  }
  o.max_batch = 16;
  const auto given = cs::app::run_crowd(o);
  EXPECT_EQ(given.max_batch, 16u);
  EXPECT_EQ(given.reports[0].batches, 4u);
  EXPECT_NE(cs::app::run_json(given).find("\"max_batch\": 16"), std::string::npos);
  EXPECT_NE(cs::app::run_table(deflt).find(cpu ? "batches as large as memory allows" : "batches of up to 256"), std::string::npos);
}

TEST(RunCommand, EndToEndOnTheBundledCharacterAndASharedModel) {
  CROWDSKIN_REQUIRE_OPENCL();
  auto r = run("run --instances 40 --frames 3 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.std_out);
  ASSERT_EQ(j["methods"].size(), 4u);
  for (const auto& m : j["methods"]) {
    EXPECT_GT(m["kernel_vertices_per_s"].get<double>(), 0.0);
    EXPECT_GT(m["end_to_end_vertices_per_s"].get<double>(), 0.0);
    EXPECT_LE(m["end_to_end_vertices_per_s"].get<double>(), m["kernel_vertices_per_s"].get<double>() * 1.0001);
    EXPECT_GT(m["time_ratio_to_lbs"].get<double>(), 0.0);  // the median of per-frame ratios
  }
  EXPECT_EQ(j["methods"]["lbs"]["time_ratio_to_lbs"].get<double>(), 1.0);
  EXPECT_EQ(j["schema_version"], cs::io::kJsonSchemaVersion);
  EXPECT_EQ(j["workload"]["instances"], 40);
  if (cs::test::have_shared_gltf()) {
    r = run("run " + cs::test::shared("RiggedFigure/glTF-Binary/RiggedFigure.glb") + " --instances 20 --frames 2 --method dlb");
    EXPECT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("dlb"), std::string::npos);
  }
  r = run("run synthetic:5002,54,4 --instances 16 --frames 2 --method lbs --json");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.std_out)["workload"]["vertices"], 5002);
}

// run with several models skins them as one crowd: the instances spread over the characters (the
// first taking the remainder), per-character figures in --json and the table, one launch per kernel
// variant whatever the characters; a bad model among good ones is named and nothing is skinned.
TEST(RunCommand, SeveralModelsAreOneCrowd) {
  CROWDSKIN_REQUIRE_OPENCL();
  auto r = run("run synthetic:3000,40,4 synthetic:1201,17,8 " + cs::asset::default_model_path() + " --instances 31 --frames 2 --method dlb,lbs --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.std_out);
  ASSERT_EQ(j["characters"].size(), 3u);
  EXPECT_EQ(j["characters"][0]["instances"], 11);
  EXPECT_EQ(j["characters"][1]["instances"], 10);
  EXPECT_EQ(j["characters"][2]["instances"], 10);
  EXPECT_EQ(j["characters"][1]["vertices"], 1201);
  double share = 0;
  std::uint64_t per_frame = 0;
  for (const auto& c : j["characters"]) {
    share += c["share_of_vertices"].get<double>();
    per_frame += c["vertices_per_frame"].get<std::uint64_t>();
    EXPECT_EQ(c["scale_paths"]["lbs"], "rigid");
  }
  EXPECT_NEAR(share, 1.0, 1e-9);
  EXPECT_EQ(j["workload"]["instances"], 31);
  EXPECT_NEAR(j["workload"]["vertices"].get<double>(), double(per_frame) / 31, 1.0);
  for (const auto& m : j["methods"]) EXPECT_GT(m["end_to_end_vertices_per_s"].get<double>(), 0.0);
  r = run("run synthetic:3000,40,4 synthetic:1201,17,8 --instances 8 --frames 1 --method dlb");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("synthetic:1201,17,8"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("4 instances"), std::string::npos) << r.out;
  for (const std::string bad : {"/nonexistent/b.glb", "synthetic:0,4,4"}) {
    r = run("run synthetic:300,10,4 " + bad + " " + cs::asset::default_model_path() + " --instances 6 --frames 1");
    EXPECT_NE(r.code, 0) << r.out;
    EXPECT_NE(r.out.find(bad), std::string::npos) << r.out;
  }
  r = run("run synthetic:300,10,4 synthetic:200,10,4 --instances 1 --frames 1");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("1 instances for 2 models"), std::string::npos) << r.out;
}

// Two PoCL devices of different speed (POCL_DEVICES="basic pthread"): run splits the instances by
// measured throughput, and a bake over both equals a bake on one device.
TEST(MultiDevice, SplitByMeasuredThroughputAndSameOutput) {
  CROWDSKIN_REQUIRE_OPENCL();
  if (rt->info().platform_name.find("Portable Computing Language") == std::string::npos)
    GTEST_SKIP() << "SKIPPED: needs PoCL (POCL_DEVICES makes two devices)";
  const std::string env = "POCL_DEVICES='basic pthread' ";
  auto r = run("run --device 0,0 --instances 256 --frames 6 --method dlb --json");  // one device twice
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("is given twice"), std::string::npos) << r.out;
  const auto two = run("run --device 0,1 --instances 256 --frames 6 --method dlb --json", env);
  ASSERT_EQ(two.code, 0) << two.out;
  const auto j = nlohmann::json::parse(two.std_out);
  const auto& devs = j["methods"]["dlb"]["devices"];
  ASSERT_EQ(devs.size(), 2u);
  EXPECT_EQ(devs[0]["instances"].get<int>() + devs[1]["instances"].get<int>(), 256);
  for (const auto& d : devs) {
    EXPECT_GT(d["instances"].get<int>(), 0);
    EXPECT_GT(d["vertices_per_s"].get<double>(), 0.0);
  }
  const auto one_dir = cs::test::temp_dir("md-one"), two_dir = cs::test::temp_dir("md-two");
  const std::string args = " --instances 40 --frames 0:3";
  ASSERT_EQ(run("bake " + cs::asset::default_model_path() + " --out " + one_dir + args).code, 0);
  ASSERT_EQ(run("bake " + cs::asset::default_model_path() + " --out " + two_dir + args + " --device 0,1", env).code, 0);
  for (const auto& f : frame_files(one_dir)) {
    const std::string a = read(one_dir + "/" + f), b = read(two_dir + "/" + f);
    ASSERT_EQ(a.size(), b.size());
    const float* fa = reinterpret_cast<const float*>(a.data());
    const float* fb = reinterpret_cast<const float*>(b.data());
    double e = 0;
    for (std::size_t k = 0; k < a.size() / 4; ++k) e = std::max(e, double(std::abs(fa[k] - fb[k])));
    EXPECT_LT(e, 1e-5) << f;
  }
  cs::test::check_manifests_and_remove(one_dir);
  cs::test::check_manifests_and_remove(two_dir);
}
