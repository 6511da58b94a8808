// The crowdskin command, run as a user would.
#include "support/cli.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <string>
#include <sys/wait.h>

namespace {
using cs::test::run;
}  // namespace

TEST(Cli, HelpAndVersion) {
  auto r = run("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("devices [--json]"), std::string::npos);
  r = run("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.out.rfind("crowdskin ", 0), 0u) << r.out;
}

TEST(Cli, BadUsageExitsTwo) {
  auto r = run("frobnicate");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("unknown command 'frobnicate'"), std::string::npos) << r.out;
  r = run("devices --yaml");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.out.find("unknown option '--yaml'"), std::string::npos) << r.out;
  r = run("");
  EXPECT_EQ(r.code, 2);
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
  EXPECT_EQ(r.out.front(), '[');
  for (const char* key : {"\"type\": ", "\"compute_units\": ", "\"global_mem_bytes\": ", "\"opencl_c_version\": \"OpenCL C"})
    EXPECT_NE(r.out.find(key), std::string::npos) << key;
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

// crowdskin_kernel_ab, the paired A/B tool: a real comparison of the built-in kernels with
// themselves and the vertex-major layout, and its bad arguments.
TEST(KernelAb, ComparesVariantsAndRejectsBadArguments) {
  const std::string ab = CROWDSKIN_KERNEL_AB_BINARY;
  auto r = run("--instances 16 --rounds 3 - -@vertex-major", "", ab);
  if (r.code != 0 && r.out.find("no OpenCL platform") != std::string::npos)
    GTEST_SKIP() << "no OpenCL platform on this machine: " << r.out;
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("dlb f32 N=16, 3 paired rounds"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("speed vs the first: 1.000"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("-@vertex-major"), std::string::npos) << r.out;
  r = run("--instances 13 --rounds 2 -%16 -%8", "", ab);  // float16 against float8 work-items
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("-%8"), std::string::npos) << r.out;
  r = run("--instances 16 --rounds 2 - -#shared -#uniform -#general", "", ab);  // the scale paths' kernels
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("-#general"), std::string::npos) << r.out;
  r = run("--instances 16 --rounds 2 --model synthetic:300,20,2 -", "", ab);
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("synthetic:300,20,2 dlb f32 N=16, 2 paired rounds"), std::string::npos) << r.out;

  // Usage errors exit 2; a kernel directory without kernels is a build failure, exit 1.
  const struct {
    const char* args;
    int code;
    const char* message;
  } bad[] = {
      {"", 2, "no variants given"},
      {"--rounds 0 -", 2, "must be positive"},
      {"--bogus -", 2, "unknown or incomplete option --bogus"},
      {"@vertex-major", 2, "names no kernel directory"},
      {"- -@sideways", 2, "unknown layout 'sideways'"},
      {"- -%4", 2, "lanes must be 8 or 16"},
      {"- -#bogus", 2, "unknown scale path 'bogus' (rigid, shared, uniform or general)"},
      {"--method nope -", 2, "unknown method 'nope'"},
      {"--instances many -", 2, "usage:"},
      {"--model walker.glb -", 2, "only synthetic:V,J,K models"},
      {"--model synthetic:10,2,3 -", 2, "synthetic:10,2,3"},
      {"--instances 16 --rounds 1 /nonexistent/kernels", 1, "/nonexistent/kernels/skin.cl cannot be read"},
  };
  for (const auto& b : bad) {
    r = run(b.args, "", ab);
    EXPECT_EQ(r.code, b.code) << b.args << ": " << r.out;
    EXPECT_NE(r.out.find(b.message), std::string::npos) << b.args << ": " << r.out;
  }
}
