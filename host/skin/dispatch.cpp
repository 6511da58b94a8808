#include "skin/dispatch.h"

#include <stdexcept>
#include <string>

namespace cs::skin {

::cl::Kernel KernelCache::get(const KernelVariant& variant) {
  KernelVariant v = variant;
  v.path = kernel_path(v.method, v.path);
  const auto key = std::make_tuple(int(v.method), int(v.layout), int(v.format), v.tangents, int(v.path), v.small, v.slots, v.lanes);
  if (auto it = kernels_.find(key); it != kernels_.end()) return it->second;
  const KernelBuild b = kernel_build(v);
  ::cl::Program p = rt_.program(b.program, b.options);
  try {
    ::cl::Kernel k(p, b.entry->name);
    kernels_[key] = k;
    return k;
  } catch (const ::cl::Error& e) {
    rt_.fail(e, std::string("creating kernel ") + b.entry->name);
  }
}

void ChunkSpec::validate() const {
  if (joints == 0) throw std::invalid_argument("a palette needs at least one joint");
  if (instances == 0) throw std::invalid_argument("a batch needs at least one instance");
  if (stride < instances || stride % CS_LANES != 0)
    throw std::invalid_argument("palette stride " + std::to_string(stride) + " must be a multiple of " + std::to_string(CS_LANES) +
                                " and at least the instance count " + std::to_string(instances));
  if (vertex_count == 0) throw std::invalid_argument("a batch's mesh needs at least one vertex");
}

cs_chunk make_chunk(const ChunkSpec& s, const KernelVariant& v, std::uint32_t item_begin, std::uint32_t* items) {
  s.validate();
  cs_chunk c{};
  c.prm.vertex_count = s.vertex_count;
  c.prm.instance_count = s.instances;
  c.prm.joint_count = s.joints;
  c.prm.instance_stride = s.instance_stride;
  c.item_begin = item_begin;
  c.rest_base = s.rest_base;
  c.rows_base = s.rows_base;
  c.palette_base = s.palette_base;
  c.out_base = s.out_base;
  std::uint32_t blocks = 0;
  if (v.small) {  // one work-item per CS_SMALL_VERTICES vertices of one instance
    c.vertex_chunks = (s.vertex_count + CS_SMALL_VERTICES - 1) / CS_SMALL_VERTICES;
    blocks = s.instances;
  } else {
    c.vertex_chunks = (s.vertex_count + CS_WORK_GROUP_VERTICES - 1) / CS_WORK_GROUP_VERTICES;
    // Instance-major output has rows for the real instances only: with 8 lanes, a block's upper half
    // may hold none of them and is not launched. Vertex-major output keeps the padding lanes.
    blocks = v.layout == Layout::kInstanceMajor ? (s.instances + v.lanes - 1) / v.lanes : s.stride / v.lanes;
  }
  *items = c.vertex_chunks * blocks;
  return c;
}

::cl::Event enqueue_launch(cl::Runtime& rt, KernelCache& kernels, RestPool& rest, const LaunchSpec& l, const ::cl::Buffer& palette,
                           const ::cl::Buffer& chunks, const ::cl::Buffer& rows, const ::cl::Buffer& out, const std::vector<::cl::Event>* wait) {
  ::cl::Kernel k = kernels.get(l.variant);  // throws first for a variant there is no kernel for
  const KernelEntry& entry = l.variant.small ? *small_kernel_entry(l.variant.method, l.variant.path) : kernel_entry(l.variant.method, l.variant.path);
  const RestPool::Streams& s = rest.streams(l.variant.slots);
  try {
    k.setArg(0, s.geom);
    k.setArg(1, s.joints);
    k.setArg(2, entry.weights == CS_WEIGHTS_RELATIVE ? s.relative_weights : s.weights);
    k.setArg(3, s.tangents);
    k.setArg(4, palette);
    k.setArg(5, out);
    k.setArg(6, chunks);
    k.setArg(7, l.first);
    k.setArg(8, l.count);
    k.setArg(9, rows);
    ::cl::Event ev;
    rt.queue().enqueueNDRangeKernel(k, ::cl::NullRange, ::cl::NDRange(l.items), ::cl::NDRange(1), wait, &ev);
    return ev;
  } catch (const ::cl::Error& e) {
    rt.fail(e, std::string("enqueueing ") + entry.name);
  }
}

}  // namespace cs::skin
