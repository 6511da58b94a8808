// kernels/abi.h is compiled by the host and by the kernels: both sides must place every palette
// entry and output word in the same spot.
#include "skin/contract.h"

#include "support/opencl.h"
#include "support/random.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

namespace {

// The device's results for argument rows (j, c, i, comps, joints, V, S, k).
std::vector<cl_ulong> device_indices(cs::cl::Runtime& rt, const std::vector<cl_uint>& in) {
  const std::size_t n = in.size() / 8;
  ::cl::Buffer a(rt.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, in.size() * sizeof(cl_uint), const_cast<cl_uint*>(in.data()));
  ::cl::Buffer out(rt.context(), CL_MEM_WRITE_ONLY, n * 6 * sizeof(cl_ulong));
  ::cl::Kernel k(rt.program("abi_check", ""), "abi_check");
  k.setArg(0, a);
  k.setArg(1, out);
  rt.queue().enqueueNDRangeKernel(k, ::cl::NullRange, ::cl::NDRange(n), ::cl::NullRange);
  std::vector<cl_ulong> r(n * 6);
  rt.queue().enqueueReadBuffer(out, CL_TRUE, 0, r.size() * sizeof(cl_ulong), r.data());
  return r;
}

}  // namespace

TEST(Abi, HostAndKernelsAgreeOnEveryIndexFormula) {
  CROWDSKIN_REQUIRE_OPENCL();
  std::mt19937 rng(5);
  auto pick = [&](std::uint32_t lo, std::uint32_t hi) { return std::uniform_int_distribution<std::uint32_t>(lo, hi)(rng); };
  std::vector<cl_uint> in;
  for (int row = 0; row < 512; ++row) {
    const std::uint32_t comps = std::vector<std::uint32_t>{CS_LBS_FLOATS, CS_DQ_FLOATS, CS_DQ_UNIFORM_FLOATS, CS_TWO_PHASE_FLOATS}[row % 4];
    const std::uint32_t joints = pick(1, 300), V = pick(1, 70000), S = std::vector<std::uint32_t>{3, 4, 6, 10}[row / 4 % 4];
    // Large lanes and vertices too: the products must not wrap in 32 bits on either side.
    const std::uint32_t i = row % 8 == 0 ? pick(1u << 20, 1u << 24) : pick(0, 5000);
    in.insert(in.end(), {pick(0, joints - 1), pick(0, comps - 1), i, comps, joints, V, S, pick(0, S - 1)});
    in[in.size() - 8] = std::min(in[in.size() - 8], V - 1);  // j doubles as the vertex
  }
  const auto dev = device_indices(*rt, in);
  for (std::size_t r = 0; r < in.size() / 8; ++r) {
    const cl_uint* a = &in[r * 8];
    const auto layout_i = cs::skin::Layout::kInstanceMajor, layout_v = cs::skin::Layout::kVertexMajor;
    const std::uint64_t host[6] = {cs::skin::palette_index(a[0], a[1], a[2], a[3], a[4]), cs::skin::instance_stride(a[5], a[6]),
                                   cs::skin::output_index(layout_i, a[2], a[0], a[7], a[5], a[6]),
                                   cs::skin::output_index(layout_v, a[2], a[0], a[7], a[5], a[6]), cs::skin::palette_stride(a[2]),
                                   sizeof(cs_skin_params)};
    for (int k = 0; k < 6; ++k) ASSERT_EQ(dev[r * 6 + std::size_t(k)], host[k]) << "row " << r << ", formula " << k;
  }
}

// The formulas themselves, against the layout's definition: blocks of CS_LANES lanes, joint-major,
// lanes innermost; instances an odd number of whole 16-float lines apart.
TEST(Abi, IndexFormulasFollowTheLayout) {
  EXPECT_EQ(cs::skin::palette_index(0, 0, 0, 8, 3), 0u);
  EXPECT_EQ(cs::skin::palette_index(0, 0, 1, 8, 3), 1u);                     // lanes innermost
  EXPECT_EQ(cs::skin::palette_index(0, 1, 0, 8, 3), std::size_t(CS_LANES));  // then components
  EXPECT_EQ(cs::skin::palette_index(1, 0, 0, 8, 3), std::size_t(8 * CS_LANES));
  EXPECT_EQ(cs::skin::palette_index(0, 0, CS_LANES, 8, 3), std::size_t(3 * 8 * CS_LANES));  // the next block
  for (std::uint32_t V : {1u, 7u, 5002u})
    for (std::uint32_t S : {3u, 4u, 6u, 10u}) {
      const std::size_t st = cs::skin::instance_stride(V, S);
      EXPECT_GE(st, std::size_t(V) * S);
      EXPECT_EQ(st % 16, 0u);
      EXPECT_EQ(st / 16 % 2, 1u);
      EXPECT_LT(st, std::size_t(V) * S + 32);
    }
  EXPECT_EQ(cs::skin::palette_stride(1), 16u);
  EXPECT_EQ(cs::skin::palette_stride(16), 16u);
  EXPECT_EQ(cs::skin::palette_stride(17), 32u);
}
