// What a Service's buffers take (ServiceOptions::memory_cap), by kind, and the check against the
// limit: memory_cap for all devices together, else each device's memory_share of its memory.
#pragma once

#include "cl/devices.h"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace cs::engine {

struct Need {
  std::uint64_t outputs{0}, palettes{0}, rest{0};  // outputs; frame buffers (palettes, rows, chunk tables) and their staging; rest meshes
  std::uint64_t total() const { return outputs + palettes + rest; }
  void add(const Need& o) {
    outputs += o.outputs;
    palettes += o.palettes;
    rest += o.rest;
  }
};

struct MemoryLimit {
  std::uint64_t cap{0};   // ServiceOptions::memory_cap (0: each device's share)
  double share{0.75};     // ServiceOptions::memory_share
  std::vector<const cl::DeviceInfo*> devices;
  // The most device d's buffers may take without a cap: `share` of its global memory.
  std::uint64_t share_of(std::size_t d) const { return std::uint64_t(double(devices[d]->global_mem_bytes) * share); }
  // The cap, or the devices' shares together.
  std::uint64_t total() const;
  // Throws crowdskin::MemoryLimitError when the buffers `need` (per device) pass the limit, naming
  // the crowd (`instances` of `characters`), each kind's bytes and what allows how much.
  void check(const std::vector<Need>& need, std::size_t instances, std::size_t characters) const;
};

}  // namespace cs::engine
