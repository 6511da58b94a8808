#include "sched/plan.h"

#include "skin/contract.h"

#include <algorithm>
#include <stdexcept>

namespace cs::sched {
namespace {

Batch sized(const PlanInput& in, std::uint32_t first, std::uint32_t count) {
  Batch b;
  b.first = first;
  b.count = count;
  b.stride = skin::palette_stride(count);
  b.palette_bytes = std::size_t(in.palette_floats_per_lane) * b.stride * sizeof(float);
  const auto layout = in.vertex_major ? skin::Layout::kVertexMajor : skin::Layout::kInstanceMajor;
  b.output_bytes = skin::output_floats(layout, in.vertex_count, count, b.stride, in.stream_floats) * sizeof(float);
  return b;
}

bool fits(const PlanInput& in, const Batch& b) {
  if (b.palette_bytes > in.max_alloc_bytes || b.output_bytes > in.max_alloc_bytes) return false;
  return std::uint64_t(in.buffers) * (b.palette_bytes + b.output_bytes) <= in.budget_bytes;
}

}  // namespace

std::vector<Batch> replan(const PlanInput& in, std::uint32_t count) {
  std::vector<Batch> out;
  for (std::uint32_t first = 0; first < in.instances; first += count) out.push_back(sized(in, first, std::min(count, in.instances - first)));
  return out;
}

std::vector<Batch> plan_batches(const PlanInput& in) {
  if (in.instances == 0) return {};
  std::uint32_t count = in.instances;
  if (in.max_batch) count = std::min(count, in.max_batch);
  if (count > CS_LANES) count = count / CS_LANES * CS_LANES;
  // Largest count that fits, halving (keeping multiples of 16), then grown back to use the budget.
  while (!fits(in, sized(in, 0, count))) {
    if (count <= CS_LANES) {
      const Batch b = sized(in, 0, count);
      throw std::runtime_error("a batch of " + std::to_string(count) + " instances needs " + std::to_string(b.palette_bytes) +
                               " bytes of palette and " + std::to_string(b.output_bytes) + " bytes of output (x" +
                               std::to_string(in.buffers) + " buffers), more than the device allows (max allocation " +
                               std::to_string(in.max_alloc_bytes) + ", budget " + std::to_string(in.budget_bytes) + " bytes)");
    }
    count = std::max<std::uint32_t>(CS_LANES, count / 2 / CS_LANES * CS_LANES);
  }
  for (std::uint32_t step = std::max<std::uint32_t>(CS_LANES, count / 8 / CS_LANES * CS_LANES); step >= CS_LANES && count < in.instances;) {
    const std::uint32_t next = std::min(in.instances, count + step);
    if ((in.max_batch && next > in.max_batch) || !fits(in, sized(in, 0, next))) {
      if (step == CS_LANES) break;
      step = std::max<std::uint32_t>(CS_LANES, step / 2 / CS_LANES * CS_LANES);
    } else {
      count = next == in.instances ? next : next / CS_LANES * CS_LANES;
      if (next == in.instances) break;
    }
  }
  auto plan = replan(in, count);
  const std::uint32_t rest = plan.back().count % CS_LANES;
  if (in.split_rest && !in.vertex_major && plan.back().count > CS_LANES && rest > 0 && rest <= CS_SMALL_BATCH) {
    const Batch last = plan.back();
    plan.back() = sized(in, last.first, last.count - rest);
    plan.push_back(sized(in, last.first + last.count - rest, rest));
  }
  return plan;
}

}  // namespace cs::sched
