// Batch planning: every instance once, in order, in batches that fit the device's allocation limit
// and the memory budget, multiples of 16 but the last.
#include "sched/plan.h"
#include "skin/contract.h"

#include <gtest/gtest.h>

#include <stdexcept>

namespace {

cs::sched::PlanInput input(std::uint32_t instances, std::uint64_t max_alloc, std::uint64_t budget) {
  cs::sched::PlanInput in;
  in.instances = instances;
  in.vertex_count = 5002;
  in.palette_floats_per_lane = 54 * CS_DQ_FLOATS;
  in.stream_floats = CS_STREAM_FLOATS;
  in.max_alloc_bytes = max_alloc;
  in.budget_bytes = budget;
  return in;
}

void expect_valid(const cs::sched::PlanInput& in, const std::vector<cs::sched::Batch>& plan) {
  std::uint32_t next = 0;
  for (std::size_t k = 0; k < plan.size(); ++k) {
    const auto& b = plan[k];
    EXPECT_EQ(b.first, next) << "batch " << k;
    EXPECT_GT(b.count, 0u);
    if (k + 1 < plan.size()) {
      EXPECT_EQ(b.count % CS_LANES, 0u) << "batch " << k;
    }
    EXPECT_EQ(b.stride, cs::skin::palette_stride(b.count));
    EXPECT_LE(b.palette_bytes, in.max_alloc_bytes);
    EXPECT_LE(b.output_bytes, in.max_alloc_bytes);
    EXPECT_LE(std::uint64_t(in.buffers) * (b.palette_bytes + b.output_bytes), in.budget_bytes);
    EXPECT_EQ(b.output_bytes, std::size_t(b.count) * cs::skin::instance_stride(in.vertex_count, in.stream_floats) * sizeof(float));
    next += b.count;
  }
  EXPECT_EQ(next, in.instances);
}

}  // namespace

TEST(Plan, OneBatchWhenEverythingFits) {
  const auto in = input(1000, 1ull << 40, 1ull << 42);
  const auto plan = cs::sched::plan_batches(in);
  ASSERT_EQ(plan.size(), 1u);
  EXPECT_EQ(plan[0].count, 1000u);
  EXPECT_EQ(plan[0].stride, 1008u);
  expect_valid(in, plan);
}

TEST(Plan, TheAllocationLimitAndTheBudgetSplitTheCrowd) {
  const std::uint64_t per_instance = cs::skin::instance_stride(5002, CS_STREAM_FLOATS) * 4;  // output bytes
  for (std::uint64_t alloc : {per_instance * 100, per_instance * 333, per_instance * 4096}) {
    for (std::uint64_t budget : {per_instance * 64 * 2 * 2, per_instance * 1000, std::uint64_t(~0ull)}) {
      auto in = input(4096, alloc, budget);
      const auto plan = cs::sched::plan_batches(in);
      expect_valid(in, plan);
      const std::uint64_t most = std::min(alloc, budget / 2) / per_instance;  // instances one batch's output can hold
      EXPECT_GE(plan.size(), (4096 + most - 1) / most) << alloc << " " << budget;
    }
  }
  auto in = input(4096, per_instance * 100, std::uint64_t(~0ull));
  const auto plan = cs::sched::plan_batches(in);
  EXPECT_GE(plan.size(), 41u);  // no batch above 100 instances' output
  EXPECT_LE(plan[0].count, 100u);
  EXPECT_GE(plan[0].count, 64u);  // grown back towards the limit, not left at a halving
}

TEST(Plan, MaxBatchCapsAndVertexMajorCountsPaddingLanes) {
  auto in = input(100, 1ull << 40, 1ull << 42);
  in.max_batch = 32;
  auto plan = cs::sched::plan_batches(in);
  expect_valid(in, plan);
  ASSERT_EQ(plan.size(), 4u);
  EXPECT_EQ(plan[3].count, 4u);
  in.max_batch = 0;
  in.vertex_major = true;
  plan = cs::sched::plan_batches(in);
  ASSERT_EQ(plan.size(), 1u);
  EXPECT_EQ(plan[0].output_bytes, std::size_t(112) * 5002 * CS_STREAM_FLOATS * sizeof(float));  // 100 instances in 112 lanes
}

TEST(Plan, ReplanKeepsOrderAndNoInstancesNoBatches) {
  const auto in = input(70, 1ull << 40, 1ull << 42);
  const auto plan = cs::sched::replan(in, 32);
  ASSERT_EQ(plan.size(), 3u);
  EXPECT_EQ(plan[2].first, 64u);
  EXPECT_EQ(plan[2].count, 6u);
  EXPECT_TRUE(cs::sched::plan_batches(input(0, 1, 1)).empty());
}

TEST(Plan, TooLittleMemoryForSixteenInstancesIsAnErrorNamingTheSizes) {
  const auto in = input(4096, 1000, 1ull << 40);
  try {
    cs::sched::plan_batches(in);
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("a batch of 16 instances needs"), std::string::npos) << m;
    EXPECT_NE(m.find("max allocation 1000"), std::string::npos) << m;
  }
}

TEST(Plan, BatchesCoverEveryInstanceOnce) {
  for (std::uint32_t n : {1u, 15u, 16u, 17u, 100u, 1000u, 4097u}) {
    for (std::uint64_t budget : {std::uint64_t(1) << 40, std::uint64_t(4) << 20, std::uint64_t(1) << 22}) {
      cs::sched::PlanInput in;
      in.instances = n;
      in.vertex_count = 500;
      in.palette_floats_per_lane = 52 * 8;
      in.max_alloc_bytes = 1 << 30;
      in.budget_bytes = budget;
      const auto plan = cs::sched::plan_batches(in);
      std::uint32_t next = 0;
      for (std::size_t k = 0; k < plan.size(); ++k) {
        const auto& b = plan[k];
        EXPECT_EQ(b.first, next);
        EXPECT_GT(b.count, 0u);
        if (k + 1 < plan.size()) {
          EXPECT_EQ(b.count % 16, 0u);
        }
        EXPECT_GE(b.stride, b.count);
        EXPECT_EQ(b.stride % 16, 0u);
        EXPECT_EQ(b.output_bytes, std::size_t(b.count) * 3024 * 4);  // 500 * 6 floats rounded up to an odd number of 16-float lines (189)
        EXPECT_EQ(b.palette_bytes, std::size_t(52) * 8 * b.stride * 4);
        EXPECT_LE(2 * (b.palette_bytes + b.output_bytes), budget);
        next += b.count;
      }
      EXPECT_EQ(next, n);
    }
  }
  cs::sched::PlanInput tiny;
  tiny.instances = 100;
  tiny.vertex_count = 5000;
  tiny.palette_floats_per_lane = 400;
  tiny.max_alloc_bytes = 1 << 30;
  tiny.budget_bytes = 1000;  // not even one batch of 16
  EXPECT_THROW(cs::sched::plan_batches(tiny), std::runtime_error);
}

// With split_rest, a last tile of at most 8 instances becomes a batch of its own (the small-batch
// kernel's); 9 or more, a single batch, vertex-major or 16 instances stay as they are.
TEST(Plan, SplitRestGivesTheLastFewInstancesTheirOwnBatch) {
  auto in = input(50, 1ull << 40, 1ull << 42);
  in.split_rest = true;
  auto plan = cs::sched::plan_batches(in);
  ASSERT_EQ(plan.size(), 2u);
  EXPECT_EQ(plan[0].count, 48u);
  EXPECT_EQ(plan[1].count, 2u);
  EXPECT_EQ(plan[1].first, 48u);
  for (std::uint32_t n : {16u, 8u, 1u, 57u, 64u}) {
    in.instances = n;
    EXPECT_EQ(cs::sched::plan_batches(in).size(), 1u) << n;  // 57: a rest of 9 stays with its batch
  }
  in.instances = 50;
  in.vertex_major = true;
  EXPECT_EQ(cs::sched::plan_batches(in).size(), 1u);
  in.vertex_major = false;
  in.instances = 1000;
  in.max_batch = 512;
  plan = cs::sched::plan_batches(in);
  ASSERT_EQ(plan.size(), 3u);  // 512, 480, 8
  EXPECT_EQ(plan[2].count, 8u);
}
