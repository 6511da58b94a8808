// Device errors, each with its clear message; the program cache.
#include "cl/runtime.h"
#include "cl/probe.h"
#include "skin/skinner.h"

#include "support/opencl.h"
#include "support/shared_assets.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>

TEST(Runtime, SelectorThatMatchesNoDevice) {
  CROWDSKIN_REQUIRE_OPENCL();
  try {
    cs::cl::Runtime bad("no-such-device-xyz");
    FAIL() << "expected NoDevice";
  } catch (const cs::cl::NoDevice& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("--device 'no-such-device-xyz' matches no OpenCL device"), std::string::npos) << m;
    EXPECT_NE(m.find(rt->info().name), std::string::npos) << "the message lists the devices there are: " << m;
  }
  EXPECT_THROW(cs::cl::Runtime("99"), cs::cl::NoDevice);
}

TEST(Runtime, SelectorByIndexAndName) {
  CROWDSKIN_REQUIRE_OPENCL();
  EXPECT_EQ(cs::cl::select_device(std::to_string(rt->info().global_index)).name, rt->info().name);
  EXPECT_EQ(cs::cl::select_device(rt->info().platform_name.substr(0, 8)).platform_name, rt->info().platform_name);
  setenv("CROWDSKIN_DEVICE", "no-such-device-xyz", 1);
  EXPECT_THROW(cs::cl::select_device(""), cs::cl::NoDevice);
  unsetenv("CROWDSKIN_DEVICE");
}

// A kernel with a syntax error through the override directory: the build log is in the message.
TEST(Runtime, SyntaxErrorShowsTheBuildLog) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::string dir = cs::test::temp_dir("badkernel");
  std::ofstream(dir + "/skin.cl") << "kernel void skin_dlb(global float* x) { x[0] = 1.0f +; }\n";
  setenv("CROWDSKIN_KERNEL_DIR", dir.c_str(), 1);
  cs::cl::Runtime fresh("");
  try {
    fresh.program("skin", "-DCS_MAXINF=4");
    FAIL() << "expected BuildError";
  } catch (const cs::cl::BuildError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("building kernels/skin.cl for"), std::string::npos) << m;
    EXPECT_NE(m.find("build log:"), std::string::npos) << m;
    EXPECT_NE(m.find("error"), std::string::npos) << m;  // the compiler's own words
  }
  unsetenv("CROWDSKIN_KERNEL_DIR");
  std::filesystem::remove_all(dir);
}

// Kernel sources are inlined with their #include files, each once, from the override directory; a
// file that cannot be read is named with the file that included it.
TEST(Runtime, KernelIncludesAreInlinedAndAMissingOneIsNamed) {
  const std::string dir = cs::test::temp_dir("includes");
  std::ofstream(dir + "/a.h") << "#ifndef A_H\n#define A_H\nint a_value;\n#endif\n";
  std::ofstream(dir + "/b.h") << "#include \"a.h\"\nint b_value;\n";
  std::ofstream(dir + "/main.cl") << "#include \"a.h\"\n  #include \"b.h\"\nkernel void k() {}\n";
  std::ofstream(dir + "/broken.cl") << "#include \"b.h\"\n#include \"missing.h\"\n";
  setenv("CROWDSKIN_KERNEL_DIR", dir.c_str(), 1);
  const std::string src = cs::cl::kernel_source("main");
  EXPECT_EQ(src, "#ifndef A_H\n#define A_H\nint a_value;\n#endif\nint b_value;\nkernel void k() {}\n");
  try {
    cs::cl::kernel_source("broken");
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/missing.h cannot be read (included from broken.cl)"), std::string::npos) << e.what();
  }
  unsetenv("CROWDSKIN_KERNEL_DIR");
  // The embedded kernels are self-contained after inlining: no include of a kernel file is left (abi.h's
  // <cstddef> is for C++ only).
  const std::string skin = cs::cl::kernel_source("skin");
  EXPECT_EQ(skin.find("#include \""), std::string::npos);
  EXPECT_NE(skin.find("kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb("), std::string::npos);
  EXPECT_NE(skin.find("#define CS_LANES 16"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(Runtime, SecondBuildComesFromTheCache) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::string dir = cs::test::temp_dir("cache");
  setenv("CROWDSKIN_CACHE_DIR", dir.c_str(), 1);
  {
    cs::cl::Runtime a("");
    a.program("skin", "-DCS_MAXINF=4 -DCS_LAYOUT=1");
    EXPECT_FALSE(a.last_program_cached());
    a.program("skin", "-DCS_MAXINF=4 -DCS_LAYOUT=1");
    EXPECT_TRUE(a.last_program_cached());  // in memory
  }
  cs::cl::Runtime b("");  // a new process would look the same: only the disk cache is left
  b.program("skin", "-DCS_MAXINF=4 -DCS_LAYOUT=1");
  EXPECT_TRUE(b.last_program_cached());
  unsetenv("CROWDSKIN_CACHE_DIR");
  std::filesystem::remove_all(dir);
}

TEST(Runtime, InteropWithTheCallersContextAndQueue) {
  CROWDSKIN_REQUIRE_OPENCL();
  cs::cl::Runtime shared(rt->context()(), rt->queue()());
  EXPECT_EQ(shared.info().name, rt->info().name);
  EXPECT_TRUE(shared.profiling());
  shared.program("skin", "-DCS_MAXINF=4 -DCS_LAYOUT=0");
}

// Large outputs on a device that shares host memory live in 2 MiB-aligned host memory advised for
// huge pages (CL_MEM_USE_HOST_PTR); small ones and other devices get CL_MEM_ALLOC_HOST_PTR. Either
// way the buffer works as a buffer.
TEST(Runtime, OutputBuffersInHugePageHostMemory) {
  CROWDSKIN_REQUIRE_OPENCL();
  const std::size_t big = (std::size_t(5) << 20) + 12;
  for (std::size_t bytes : {big, std::size_t(4096)}) {
    ::cl::Buffer b = rt->output_buffer(bytes);
    const cl_mem_flags flags = b.getInfo<CL_MEM_FLAGS>();
    if (rt->info().host_unified_memory && bytes == big) {
      EXPECT_NE(flags & CL_MEM_USE_HOST_PTR, 0u);
      EXPECT_EQ(reinterpret_cast<std::uintptr_t>(b.getInfo<CL_MEM_HOST_PTR>()) % (std::uintptr_t(2) << 20), 0u);
    } else {
      EXPECT_NE(flags & CL_MEM_ALLOC_HOST_PTR, 0u);
    }
    EXPECT_EQ(b.getInfo<CL_MEM_SIZE>(), bytes);
    const float value = 3.5f;
    rt->queue().enqueueFillBuffer(b, value, 0, bytes / 4 * 4);
    std::vector<float> back(bytes / 4);
    rt->queue().enqueueReadBuffer(b, CL_TRUE, 0, back.size() * 4, back.data());
    EXPECT_EQ(std::count(back.begin(), back.end(), value), std::ptrdiff_t(back.size()));
  }
}

// The roofline probes (kernels/probe.cl) on a small buffer: every figure measured, finite and in a
// range a real device gives.
TEST(Runtime, RooflineProbesMeasureEveryFigure) {
  CROWDSKIN_REQUIRE_OPENCL();
  const cs::cl::Roofline r = cs::cl::measure_roofline(*rt, std::size_t(64) << 20, 1);
  for (double x : {r.write_bytes_per_s, r.write_nt_bytes_per_s, r.write_nt_lanes_bytes_per_s, r.write_nt_lanes_even_bytes_per_s}) {
    EXPECT_TRUE(std::isfinite(x));
    EXPECT_GT(x, 1e8);   // more than 0.1 GB/s
    EXPECT_LT(x, 1e13);  // less than 10 TB/s
  }
  EXPECT_TRUE(std::isfinite(r.flops_per_s));
  EXPECT_GT(r.flops_per_s, 1e9);
  EXPECT_LT(r.flops_per_s, 1e15);
  EXPECT_TRUE(r.fma_chains == 3 || r.fma_chains == 6 || r.fma_chains == 12) << r.fma_chains;  // the fastest probe variant
  EXPECT_GT(cs::cl::roofline_vertices_per_s(r, 24, cs::skin::flops_per_vertex(cs::skin::Method::kDlb)), 0.0);
}
