// The crowdskin command, run as a user would: usage, option forms, exit codes and JSON shapes.
#include "asset/generate.h"
#include "io/json.h"

#include "support/bake.h"
#include "support/cli.h"
#include "support/opencl.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {
using cs::test::run;

const char* const kCommands[] = {"devices", "demo", "inspect", "validate", "run", "bake", "render", "gen-assets"};

struct Case {
  std::string args;
  int code;
  std::string says;
};
void expect_cases(const std::vector<Case>& cases) {
  for (const auto& c : cases) {
    const auto r = run(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.says), std::string::npos) << c.args << "\n" << r.out;
  }
}
}  // namespace

TEST(Cli, HelpOnEveryCommandExitsZero) {
  auto r = run("--help");
  EXPECT_EQ(r.code, 0) << r.out;
  for (const char* c : kCommands) EXPECT_NE(r.out.find(std::string("  ") + c), std::string::npos) << c;
  EXPECT_NE(r.out.find("exit codes: 0 success, 1 a check failed"), std::string::npos) << r.out;
  for (const char* c : kCommands) {
    for (const char* h : {" --help", " -h"}) {
      r = run(std::string(c) + h);
      EXPECT_EQ(r.code, 0) << c << h << "\n" << r.out;
      EXPECT_NE(r.std_out.find("Usage: "), std::string::npos) << c << h << "\n" << r.out;
    }
  }
  // The usage comes from the declared options: every option a command takes is listed.
  r = run("run --help");
  for (const char* o : {"--instances", "--frames", "--method", "--device", "--batch", "--layout", "--vertex-format", "--seed", "--json"})
    EXPECT_NE(r.out.find(o), std::string::npos) << o;
  r = run("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out.rfind("crowdskin ", 0), 0u) << r.out;
}

TEST(Cli, BadUsageExitsTwo) {
  expect_cases({
      {"frobnicate", 2, "unknown command 'frobnicate'"},
      {"devices --yaml", 2, "devices: The following argument was not expected: --yaml"},
      {"", 2, "Usage: crowdskin"},
      {"demo extra", 2, "demo: The following argument was not expected: extra"},
      {"inspect a.glb b.glb", 2, "inspect: The following argument was not expected: b.glb"},
  });
}

TEST(Cli, NoPlatformExitsTwoWithAClearMessage) {
  const auto r = run("devices", "OCL_ICD_VENDORS=/nonexistent-crowdskin-test");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("no OpenCL platform found"), std::string::npos) << r.out;
}

TEST(Cli, DevicesListsPoclAsJson) {
  const auto r = run("devices --json");
  if (r.code == 2 && r.out.find("no OpenCL platform") != std::string::npos)
    GTEST_SKIP() << "no OpenCL platform on this machine: " << r.out;
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.std_out);
  EXPECT_EQ(j["schema_version"], cs::io::kJsonSchemaVersion);
  ASSERT_GE(j["devices"].size(), 1u);
  for (const char* key : {"type", "compute_units", "global_mem_bytes", "opencl_c_version"}) EXPECT_TRUE(j["devices"][0].contains(key)) << key;
  EXPECT_EQ(j["devices"][0]["opencl_c_version"].get<std::string>().rfind("OpenCL C", 0), 0u);
}

TEST(Cli, DemoShowsTheCandyWrapper) {
  const auto r = run("demo");
  ASSERT_EQ(r.code, 0) << r.out;
  // At 180 degrees: LBS radius 0, DLB radius 1, QLB drifts by the joint's distance 3, DIB as DLB.
  const auto at = r.out.find("180 deg");
  ASSERT_NE(at, std::string::npos) << r.out;
  double v[8] = {};
  ASSERT_EQ(std::sscanf(r.out.c_str() + at, "180 deg %lf / %lf %lf / %lf %lf / %lf %lf / %lf", &v[0], &v[1], &v[2], &v[3],
                        &v[4], &v[5], &v[6], &v[7]),
            8);
  EXPECT_LT(v[0], 1e-6);
  EXPECT_NEAR(v[2], 1.0, 1e-6);
  EXPECT_NEAR(v[5], 3.0, 1e-6);
  EXPECT_NEAR(v[6], 1.0, 1e-6);
}

// --opt value and --opt=value are the same; option names and values are the same in every command.
TEST(Cli, BothOptionFormsAndTheSameNamesEverywhere) {
  CROWDSKIN_REQUIRE_OPENCL();
  const auto a = run("validate synthetic:300,20,2 --method dlb --instances 3 --frames 1 --layout vertex-major --vertex-format oct16 --json");
  const auto b = run("validate synthetic:300,20,2 --method=dlb --instances=3 --frames=1 --layout=vertex-major --vertex-format=oct16 --json");
  ASSERT_EQ(a.code, 0) << a.out;
  ASSERT_EQ(b.code, 0) << b.out;
  const auto ja = nlohmann::json::parse(a.std_out), jb = nlohmann::json::parse(b.std_out);
  EXPECT_EQ(ja, jb);
  EXPECT_EQ(ja["layout"], "vertex-major");  // the value the option took is the value the JSON says
  EXPECT_EQ(ja["vertex_format"], "oct16");
  EXPECT_EQ(ja["model"], "synthetic:300,20,2");  // validate takes synthetic models, as run does
  const auto r = run("run synthetic:300,20,2 --method=lbs,dlb --instances=16 --frames=2 --layout=vertex-major --vertex-format=f16 --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto jr = nlohmann::json::parse(r.std_out);
  EXPECT_EQ(jr["workload"]["vertex_format"], "f16");
  EXPECT_EQ(jr["methods"].size(), 2u);
}

// Every JSON output carries schema_version, and methods are keyed by name wherever they appear.
TEST(Cli, EveryJsonOutputIsVersionedAndKeyedByMethod) {
  CROWDSKIN_REQUIRE_OPENCL();
  auto r = run("inspect --json");
  ASSERT_EQ(r.code, 0) << r.out;
  auto j = nlohmann::json::parse(r.std_out);
  EXPECT_EQ(j["schema_version"], cs::io::kJsonSchemaVersion);
  EXPECT_GT(j["vertices"].get<int>(), 0);
  EXPECT_GE(j["clips"].size(), 1u);
  EXPECT_EQ(j["scale"]["scale_path"], "rigid");
  EXPECT_TRUE(j["warnings"].is_array());
  EXPECT_EQ(j["parts"][0]["max_influences"].get<int>(), j["max_influences"].get<int>());
  r = run("inspect synthetic:300,20,2 --json");  // every command that takes a model takes the synthetic ones
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(r.std_out)["vertices"], 300);
  for (const std::string cmd : {"validate --instances 2 --frames 1 --method lbs,dlb --json", "run --instances 16 --frames 2 --method lbs,dlb --json"}) {
    r = run(cmd);
    ASSERT_EQ(r.code, 0) << cmd << "\n" << r.out;
    j = nlohmann::json::parse(r.std_out);
    EXPECT_EQ(j["schema_version"], cs::io::kJsonSchemaVersion) << cmd;
    ASSERT_TRUE(j["methods"].is_object()) << cmd;
    EXPECT_TRUE(j["methods"].contains("lbs") && j["methods"].contains("dlb")) << cmd;
  }
  const std::string dir = cs::test::temp_dir("cli-json-bake");
  r = run("bake " + cs::asset::default_model_path() + " --out " + dir + " --frames 1");
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream f(dir + "/manifest.json");
  EXPECT_EQ(nlohmann::json::parse(f)["schema_version"], cs::io::kJsonSchemaVersion);
  cs::test::check_manifests_and_remove(dir);
}

// Exit 1: a check failed (validate; a kernel wrong on purpose is in tests/app/validate_test.cpp).
// Exit 2: bad usage or bad input, per command. Exit 3: an output that cannot be written.
TEST(Cli, BadArgumentsPerCommand) {
  const std::string m = cs::asset::default_model_path();
  expect_cases({
      {"inspect /nonexistent/model.glb", 2, "/nonexistent/model.glb: no such file"},
      {"inspect --json /nonexistent/model.glb", 2, "no such file"},
      {"validate --method slerp", 2, "--method: unknown method 'slerp' (use lbs, dlb, dlb-precomputed or dlb-scale)"},
      {"validate --instances 0", 2, "--instances: Value 0 not in range 1 to 16777216"},
      {"validate --instances=many", 2, "--instances"},
      {"validate --layout diagonal", 2, "unknown layout 'diagonal' (use instance-major or vertex-major)"},
      {"validate --vertex-format half", 2, "unknown vertex format 'half' (use f32, oct16 or f16)"},
      {"validate --format f16", 2, "The following argument was not expected: --format"},
      {"validate /nonexistent/model.glb", 2, "/nonexistent/model.glb: no such file"},
      {"validate synthetic:10,2,9", 2, "synthetic:V,J,K"},
      {"validate --device no-such-device-xyz", 2, "matches no OpenCL device"},
      {"validate --blend-limit 0", 2, "--blend-limit needs a fraction of the diagonal in (0, 1], not '0'"},
      {"validate --blend-limit 2", 2, "--blend-limit needs a fraction of the diagonal"},
      {"validate --blend-limit=x", 2, "--blend-limit needs a fraction of the diagonal"},
      {"run --instances -4", 2, "--instances"},
      {"run synthetic:10,2,9", 2, "synthetic:V,J,K"},
      {"run --frames", 2, "--frames: 1 required"},
      {"run --batch -1", 2, "--batch"},
      {"run --device 0,,1", 2, "an empty selector between commas"},
      {"run --vertex-format half", 2, "unknown vertex format 'half'"},
      {"run --method all,dlb", 2, "unknown method 'all'"},
      {"bake", 2, "bake needs MODEL (a glTF file), or --merge DIR"},
      {"bake " + m, 2, "bake needs --out DIR"},
      {"bake --merge /tmp " + m, 2, "bake --merge DIR takes no MODEL"},
      {"bake " + m + " --out /tmp/x --placement /nonexistent.csv", 2, "--placement: File does not exist: /nonexistent.csv"},
      {"bake " + m + " --out /tmp/x --format vat --vertex-format oct16", 2, "needs --format raw: vat takes float32"},
      {"bake " + m + " --out /tmp/x --vat-png-level 10", 2, "--vat-png-level"},
      {"bake " + m + " --out /tmp/x --progress-every 0", 2, "--progress-every"},
      {"bake " + m + " --out /tmp/x --frames 5:2", 2, "B must be greater than A"},
      {"bake " + m + " --out /tmp/x --frames abc", 2, "--frames N needs a whole number"},
      {"bake " + m + " --out /tmp/x --shard 2/2", 2, "I must be below N"},
      {"bake " + m + " --out /tmp/x --shard 1", 2, "--shard needs I/N"},
      {"bake " + m + " --out /tmp/x --format obj", 2, "--format: obj not in {raw,glb,usd,vat}"},
      {"bake " + m + " --out /tmp/x --fps -3", 2, "--fps"},
      {"bake " + m + " --out /tmp/x --time abc", 2, "--time"},
      {"bake " + m + " --out /tmp/x --method qlb", 2, "unknown method 'qlb'"},
      {"bake " + m + " --out /tmp/x --bogus", 2, "The following argument was not expected: --bogus"},
      {"bake /nonexistent.glb --out /tmp/x", 2, "/nonexistent.glb: no such file"},
      {"bake /tmp --out /tmp/x", 2, "/tmp: is a directory, not a glTF file"},
      {"bake /dev/zero --out /tmp/x", 2, "/dev/zero: is not a regular file (a FIFO, socket or device)"},
      {"inspect /dev/null", 2, "/dev/null: is not a regular file"},
      {"bake " + m + " --out /tmp/x --clip nosuchclip", 2, "no such clip"},
      {"bake " + m + " --out /tmp/x --vertex-format half", 2, "unknown vertex format 'half'"},
      {"bake " + m + " --out /tmp/x --format glb --vertex-format f16", 2, "needs --format raw"},
      {"render " + m, 2, "--out is required"},
      {"render " + m + " --out /tmp/x.jpg", 2, "'/tmp/x.jpg': render writes PNG pictures only"},
      {"render " + m + " --out=/tmp/x", 2, "render writes PNG pictures only"},
      {"render " + m + " --out /tmp/x.png --size 10x10", 2, "--size W"},
      {"render " + m + " --out /tmp/x.png --size big", 2, "--size needs WxH"},
      {"render " + m + " --out /tmp/x.png --method slerp", 2, "unknown method 'slerp'"},
      {"render " + m + " --out /tmp/x.png --color rainbow", 2, "--color: rainbow not in {shaded,error,normal,checker}"},
      {"render " + m + " --out /tmp/x.png --color error --against nothing", 2, "--against is a method or 'kernel'"},
      {"render " + m + " --out /tmp/x.png --clip nosuch", 2, "no such clip"},
      {"render " + m + " --out /tmp/x.png --time abc", 2, "--time needs a number"},
      {"render " + m + " --out /tmp/x.png --view 1", 2, "--view needs 2 comma-separated numbers"},
      {"render " + m + " --out /tmp/x.png --offset 1,2", 2, "--offset needs 3 comma-separated numbers"},
      {"render " + m + " --out /tmp/x.png --instances 0", 2, "--instances: Value 0 not in range 1 to 4096"},
      {"render /nonexistent.glb --out /tmp/x.png", 2, "no such file"},
      {"gen-assets --bogus", 2, "The following argument was not expected: --bogus"},
      // The smaller items of issue 22: none is silently taken for something else.
      {"inspect " + m + " " + m, 2, "The following argument was not expected"},
      {"run --instances ' 2'", 2, "--instances: ' 2' is not a whole number (digits only)"},
      {"run --instances +2", 2, "'+2' is not a whole number"},
      {"run --frames 0x2", 2, "'0x2' is not a whole number"},
      {"bake " + m + " --out /tmp/x --instances ' 2'", 2, "is not a whole number"},
      {"bake " + m + " --out /tmp/x --clip ''", 2, "--clip '': give a value, or leave the option out for its default"},
      {"render " + m + " --out /tmp/x.png --clip ''", 2, "--clip '': give a value"},
      {"render " + m + " --out /tmp/x.png --device 99", 2, "99"},
      {"render " + m + " --out /tmp/x.png --against bogus", 2, "--against is a method or 'kernel', not 'bogus'"},
      {"run --memory-cap 0", 2, "--memory-cap '0': a size in bytes"},
  });
  const auto r = cs::test::run("run --instances 2 --frames 1 --method lbs", "CROWDSKIN_FAIL_ALLOC_ABOVE=abc");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("CROWDSKIN_FAIL_ALLOC_ABOVE='abc': a byte count (digits only), or unset"), std::string::npos) << r.out;
}

// A user without a usable HOME (a service account): PoCL cannot make its cache there and would find no
// device; crowdskin gives it one under the temporary directory instead.
TEST(Cli, NoUsableHomeStillFindsTheDevice) {
  const auto r = cs::test::run("run --instances 2 --frames 1 --method lbs", "env -u XDG_CACHE_HOME -u POCL_CACHE_DIR HOME=/proc/crowdskin-no-home");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(r.out.find("no OpenCL device"), std::string::npos) << r.out;
}

// Every output that cannot be written exits 3, whichever command writes it, naming the file.
TEST(Cli, EveryUnwritableOutputExitsThree) {
  const std::string m = cs::asset::default_model_path();
  expect_cases({
      {"bake " + m + " --out /proc/crowdskin-cannot-write-here", 3, "/proc/crowdskin-cannot-write-here: cannot be created"},
      {"bake " + m + " --out /proc/crowdskin-no/deeper --format glb", 3, "cannot be created"},
      {"render " + m + " --size 64x64 --out /proc/crowdskin-no/x.png", 3, "directory /proc/crowdskin-no does not exist"},
      {"gen-assets --out /proc/crowdskin-no", 3, "/proc/crowdskin-no/candy_wrapper.glb: directory /proc/crowdskin-no does not exist"},
      {"gen-assets --scaled-rigs /proc/crowdskin-no", 3, "directory /proc/crowdskin-no does not exist"},
  });
}
