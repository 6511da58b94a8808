// Packing a crowd's instances of one character into batches that fit the device.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace cs::sched {

struct Batch {
  std::uint32_t first{0};   // first instance (index into the character's instance list)
  std::uint32_t count{0};   // instances in the batch
  std::uint32_t stride{0};  // palette stride (skin::palette_stride(count))
  std::size_t palette_bytes{0};
  std::size_t output_bytes{0};
};

struct PlanInput {
  std::uint32_t instances{0};
  std::uint32_t vertex_count{0};
  std::uint32_t palette_floats_per_lane{0};  // joints * components
  std::uint32_t stream_floats{6};
  bool vertex_major{false};
  std::uint64_t max_alloc_bytes{0};  // CL_DEVICE_MAX_MEM_ALLOC_SIZE
  std::uint64_t budget_bytes{0};     // what this character's buffers may use in all (global memory or the cap)
  std::uint32_t buffers{2};          // copies of each buffer (double buffering)
  std::uint32_t max_batch{0};        // upper bound on instances per batch (0: none)
  // Instance-major: a last batch of more than 16 whose last tile holds at most CS_SMALL_BATCH
  // instances is split into its whole tiles and that rest (the small-batch kernel's), so that the
  // 16-lane kernel runs no mostly empty tile.
  bool split_rest{false};
};

// Batches covering instances [0, instances) exactly once, in order; every batch but the last holds a
// multiple of 16 instances (with split_rest, but the last two). Each batch's palette and output fit max_alloc_bytes, and `buffers`
// copies of the largest batch fit the budget. Throws std::runtime_error when not even 16 instances
// (or the only instance) fit, naming the sizes.
std::vector<Batch> plan_batches(const PlanInput& in);

// The same plan with every batch at most `count` instances (used after an allocation failure halves
// the batch size).
std::vector<Batch> replan(const PlanInput& in, std::uint32_t count);

}  // namespace cs::sched
