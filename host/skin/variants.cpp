#include "skin/variants.h"

#include <cstdlib>
#include <stdexcept>

namespace cs::skin {

const KernelEntry& kernel_entry(Method m, ScalePath path) {
  path = kernel_path(m, path);
  for (const auto& e : kKernelEntries)
    if (e.method == m && e.path == path) return e;
  throw std::logic_error(std::string("no kernel for ") + method_name(m) + " on the " + scale_path_name(path) + " path");
}

const KernelEntry* small_kernel_entry(Method m, ScalePath path) {
  path = kernel_path(m, path);
  for (const auto& e : kSmallKernelEntries)
    if (e.method == m && e.path == path) return &e;
  return nullptr;
}

bool takes_small_kernel(Method m, ScalePath path, Layout layout, bool tangents, std::uint32_t instances) {
  if (const char* e = std::getenv("CROWDSKIN_SMALL_BATCH"); e && std::string(e) == "0") return false;  // A/B: the lane kernels only
  return instances <= CS_SMALL_BATCH && layout == Layout::kInstanceMajor && !tangents && small_kernel_entry(m, path);
}

std::uint32_t kernel_lanes() {
  if (const char* e = std::getenv("CROWDSKIN_KERNEL_LANES"); e && *e) {
    const std::string s = e;
    if (s == "8") return 8u;
    if (s == "16") return 16u;
    throw std::invalid_argument("CROWDSKIN_KERNEL_LANES is '" + s + "': use 8 or 16");
  }
  return 16u;
}

KernelBuild kernel_build(const KernelVariant& v) {
  if (v.tangents && v.format != Format::kF32)
    throw std::invalid_argument(std::string("the ") + format_name(v.format) + " output format has no tangents");
  if (v.slots != 4 && v.slots != 8) throw std::invalid_argument("influence slots are 4 or 8, not " + std::to_string(v.slots));
  if (v.lanes != 8 && v.lanes != 16) throw std::invalid_argument("lanes per work-item are 8 or 16, not " + std::to_string(v.lanes));
  if (v.small) {
    const KernelEntry* e = small_kernel_entry(v.method, v.path);
    if (!e || v.tangents || v.layout != Layout::kInstanceMajor)
      throw std::invalid_argument(std::string("no small-batch kernel for ") + method_name(v.method) + " on the " +
                                  scale_path_name(kernel_path(v.method, v.path)) + " path" + (v.tangents ? " with tangents" : "") +
                                  (v.layout != Layout::kInstanceMajor ? " in the vertex-major layout" : ""));
    std::string o = "-DCS_MAXINF=" + std::to_string(v.slots);
    if (v.format != Format::kF32) o += " -DCS_FORMAT=" + std::to_string(int(v.format));
    return {"skin_small", e, o};
  }
  std::string o = "-DCS_VEC=" + std::to_string(v.lanes) + " -DCS_MAXINF=" + std::to_string(v.slots) +
                  " -DCS_LAYOUT=" + std::to_string(int(v.layout));
  if (v.format != Format::kF32) o += " -DCS_FORMAT=" + std::to_string(int(v.format));
  if (v.tangents) o += " -DCS_TANGENTS=1";
  return {"skin", &kernel_entry(v.method, v.path), o};
}

}  // namespace cs::skin
