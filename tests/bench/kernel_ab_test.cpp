// crowdskin_kernel_ab, the paired A/B tool of bench/ab/, run as a kernel developer runs it.
#include "support/cli.h"

#include <gtest/gtest.h>

#include <string>

namespace {
using cs::test::run;
}  // namespace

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
      {"- -#bogus", 2, "unknown scale path 'bogus' (use rigid, shared, uniform or general)"},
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
