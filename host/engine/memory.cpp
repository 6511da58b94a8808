#include "engine/memory.h"

#include "crowdskin/crowdskin.h"
#include "io/bytes.h"

#include <cmath>
#include <string>

namespace cs::engine {

std::uint64_t MemoryLimit::total() const {
  if (cap) return cap;
  std::uint64_t l = 0;
  for (std::size_t d = 0; d < devices.size(); ++d) l += share_of(d);
  return l;
}

void MemoryLimit::check(const std::vector<Need>& need, std::size_t instances, std::size_t characters) const {
  Need all;
  for (const auto& n : need) all.add(n);
  std::size_t over = devices.size();
  if (cap) {
    if (all.total() <= cap) return;
  } else {
    for (std::size_t d = 0; d < devices.size() && over == devices.size(); ++d)
      if (need[d].total() > share_of(d)) over = d;
    if (over == devices.size()) return;
  }
  const Need& n = cap ? all : need[over];
  const std::uint64_t allowed = cap ? cap : share_of(over);
  const std::string allows = cap ? "ServiceOptions::memory_cap allows " + io::format_bytes(allowed)
                                 : std::to_string(int(std::lround(share * 100))) + "% of " + devices[over]->name + "'s " +
                                       io::format_bytes(devices[over]->global_mem_bytes) + " of global memory allows " + io::format_bytes(allowed) +
                                       " (ServiceOptions::memory_share, or memory_cap)";
  throw crowdskin::MemoryLimitError(
      "skin: " + std::to_string(instances) + " instances of " + std::to_string(characters) + (characters == 1 ? " character" : " characters") +
          " need " + io::format_bytes(n.total()) + " of buffers (outputs " + io::format_bytes(n.outputs) + ", palettes " +
          io::format_bytes(n.palettes) + ", rest meshes " + io::format_bytes(n.rest) + "), more than " + allows +
          ": raise the limit, skin fewer instances per Service, or skin them in groups (crowdskin bake streams such crowds by itself)",
      n.total(), allowed);
}

}  // namespace cs::engine
