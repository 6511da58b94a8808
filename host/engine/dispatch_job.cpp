#include "engine/dispatch_job.h"

#include <algorithm>
#include <cstring>
#include <numeric>
#include <stdexcept>
#include <string>
#include <tuple>

namespace cs::engine {

void DispatchJob::validate() const {
  if (!rt || !kernels || !rest || !arena || !chunks) throw std::invalid_argument("DispatchJob: no device, kernels, rest data, arena or chunks");
  if (chunks->size() > arena->chunk_capacity)
    throw std::invalid_argument("DispatchJob: " + std::to_string(chunks->size()) + " chunks for an arena of " +
                                std::to_string(arena->chunk_capacity));
  if (!arena->frame_host[set] && arena->mapped_frame) throw std::invalid_argument("DispatchJob: the frame buffer is not being written");
  for (const auto& c : *chunks) c.spec.validate();
}

namespace {
auto key(const skin::KernelVariant& v) {
  return std::make_tuple(int(v.method), int(skin::kernel_path(v.method, v.path)), v.small, v.slots, int(v.layout), int(v.format), v.tangents, v.lanes);
}
}  // namespace

std::vector<Launch> DispatchJob::run() {
  validate();
  const auto& cs_ = *chunks;
  std::vector<std::size_t> order(cs_.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key(cs_[a].variant) < key(cs_[b].variant); });
  float* host = arena->mapped_frame ? arena->frame_host[set] : arena->staging[set].data();
  std::vector<Launch> launches;
  std::vector<skin::LaunchSpec> specs;
  for (std::size_t k = 0; k < order.size(); ++k) {
    const DispatchChunk& c = cs_[order[k]];
    if (launches.empty() || key(specs.back().variant) != key(c.variant)) {
      specs.push_back({c.variant, std::uint32_t(k), 0, 0});
      launches.push_back({::cl::Event(), c.variant, {}, 0});
    }
    skin::LaunchSpec& l = specs.back();
    std::uint32_t items = 0;
    const cs_chunk chunk = skin::make_chunk(c.spec, c.variant, l.items, &items);
    std::memcpy(host + std::size_t(k) * kChunkWords, &chunk, sizeof chunk);
    l.items += items;
    ++l.count;
    launches.back().batches.push_back(c.batch);
    launches.back().vertices += double(c.spec.instances) * c.spec.vertex_count;
  }
  arena->end_write(*rt, set);
  for (std::size_t k = 0; k < specs.size(); ++k)
    launches[k].done = skin::enqueue_launch(*rt, *kernels, *rest, specs[k], arena->frame[set], arena->frame[set], arena->frame[set],
                                            arena->out[out_set]);
  rt->queue().flush();
  return launches;
}

}  // namespace cs::engine
