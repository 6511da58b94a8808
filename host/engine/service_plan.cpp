#include "engine/service_impl.h"

#include "io/bytes.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <numeric>
#include <stdexcept>

namespace crowdskin {

auto Service::Impl::buffer(int dev, std::size_t bytes, cl_mem_flags flags, bool output) -> ::cl::Buffer {
  if (fail_alloc_above && bytes > fail_alloc_above) throw ::cl::Error(CL_MEM_OBJECT_ALLOCATION_FAILURE, "clCreateBuffer (injected)");
  if (output) return rts[std::size_t(dev)]->output_buffer(bytes, flags);
  return ::cl::Buffer(rts[std::size_t(dev)]->context(), flags | CL_MEM_ALLOC_HOST_PTR, bytes);
}

void Service::Impl::unmap_all() {
  for (auto& a : arenas) a.unmap_all(rt(a.dev));
}

auto Service::Impl::split(std::uint32_t n) const -> std::vector<std::uint32_t> {
  std::vector<std::uint32_t> parts(rts.size(), 0);
  std::uint32_t left = n;
  for (std::size_t d = 0; d + 1 < rts.size(); ++d) {
    std::uint32_t k = std::uint32_t(std::lround(weight[d] * n));
    if (k < n) k = k / CS_LANES * CS_LANES;
    parts[d] = std::min(k, left);
    left -= parts[d];
  }
  parts.back() = left;
  return parts;
}

auto Service::Impl::memory_limit() const -> cs::engine::MemoryLimit {
  cs::engine::MemoryLimit l{opt.memory_cap, opt.memory_share, {}};
  for (const auto& r : rts) l.devices.push_back(&r->info());
  return l;
}

void Service::Impl::check_limit(const std::vector<Need>& need) const {
  std::size_t instances = 0;
  for (const auto& c : chars) instances += c.instances.size();
  memory_limit().check(need, instances, chars.size());
}

auto Service::Impl::batch_need(const cs::sched::Batch& p, std::size_t d, bool caller) const -> Need {
  Need n;
  n.palettes = 2 * (std::uint64_t(p.palette_bytes) + std::uint64_t(p.stride) * sizeof(std::uint32_t) + sizeof(cs_chunk));
  if (!rts[d]->info().host_unified_memory) n.palettes *= 2;
  if (!caller) n.outputs = std::uint64_t(opt.keep_previous ? 2 : 1) * p.output_bytes;
  return n;
}

auto Service::Impl::instance_need(const Character& c, std::size_t d) const -> Need {
  const std::uint64_t pal = std::uint64_t(cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()))) * sizeof(float);
  Need n;
  for (const auto& m : c.meshes) {
    n.palettes += 2 * (pal + sizeof(std::uint32_t)) * (rts[d]->info().host_unified_memory ? 1 : 2);
    if (!m.user_out) n.outputs += std::uint64_t(opt.keep_previous ? 2 : 1) * cs::skin::instance_stride(m.vertex_count(), stream_floats()) * sizeof(float);
  }
  return n;
}

auto Service::Impl::batches_for(std::uint32_t max_batch) -> std::vector<Planned> {
  std::vector<std::vector<std::uint64_t>> weight_of(chars.size());
  std::uint64_t weight_total = 0;
  for (std::size_t k = 0; k < chars.size(); ++k)
    for (const auto& m : chars[k].meshes) {
      const auto& c = chars[k];
      weight_of[k].push_back(std::uint64_t(c.instances.size()) *
                             (std::uint64_t(cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()))) +
                              std::uint64_t(m.vertex_count()) * stream_floats()) * 4);
      weight_total += weight_of[k].back();
    }
  const auto mem = memory_limit();
  std::vector<Planned> out;
  std::fill(share.begin(), share.end(), 0);
  for (std::size_t d = 0; d < rts.size(); ++d) {
    const std::uint64_t cap = opt.memory_cap ? opt.memory_cap : mem.share_of(d);
    for (std::size_t k = 0; k < chars.size(); ++k) {
      auto& c = chars[k];
      const auto parts = split(std::uint32_t(c.instances.size()));
      const std::uint32_t begin = std::accumulate(parts.begin(), parts.begin() + std::ptrdiff_t(d), 0u);
      if (parts[d] == 0) continue;
      for (std::size_t l = 0; l < c.meshes.size(); ++l) {
        cs::sched::PlanInput in;
        in.instances = parts[d];
        in.vertex_count = c.meshes[l].vertex_count();
        in.palette_floats_per_lane = cs::skin::max_palette_floats(c.method, std::uint32_t(c.data.joints.size()));
        in.stream_floats = stream_floats();
        in.vertex_major = opt.layout == Layout::kVertexMajor;
        in.max_alloc_bytes = rts[d]->info().max_alloc_bytes;
        in.budget_bytes = weight_total ? std::uint64_t(double(cap) * double(weight_of[k][l]) / double(weight_total)) : cap;
        in.buffers = 2;
        in.max_batch = max_batch;
        in.split_rest = !opt.tangents;  // the rest for the small-batch kernel (it has no tangents)
        for (auto p : cs::sched::plan_batches(in)) {
          p.first += begin;
          out.push_back({d, k, l, p});
        }
      }
      share[d] += parts[d];
    }
  }
  return out;
}

void Service::Impl::place_batches(const std::vector<Planned>& planned, bool separate) {
  std::vector<std::ptrdiff_t> open(rts.size(), -1);
  std::vector<std::uint64_t> body;  // per arena: words of rows and palettes
  for (const auto& [d, k, l, p] : planned) {
    auto& m = chars[k].meshes[l];
    const auto& info = rts[d]->info();
    const std::uint64_t align = std::max<std::uint64_t>(64, info.base_align_bytes);
    const std::uint64_t words = p.stride + (p.palette_bytes / sizeof(float) + 15) / 16 * 16;
    std::ptrdiff_t a = open[d];
    const bool fits = a >= 0 && (arenas[std::size_t(a)].out_bytes + align + p.output_bytes <= info.max_alloc_bytes) &&
                      (body[std::size_t(a)] + words + 16 * (arenas[std::size_t(a)].chunk_capacity + 1)) * sizeof(float) <= info.max_alloc_bytes;
    if (m.user_out || separate || !fits) {
      arenas.emplace_back();
      body.push_back(0);
      a = std::ptrdiff_t(arenas.size()) - 1;
      arenas.back().dev = int(d);
      arenas.back().caller_memory = m.user_out != nullptr;
      if (!m.user_out) open[d] = a;
    }
    Arena& ar = arenas[std::size_t(a)];
    Batch b;
    b.plan = p;
    b.dev = int(d);
    b.arena = std::size_t(a);
    b.at.out_bytes = (ar.out_bytes + align - 1) / align * align;
    ar.out_bytes = b.at.out_bytes + p.output_bytes;
    b.at.rows = std::uint32_t(body[b.arena]);  // the chunk table's size is added below
    b.at.palette = body[b.arena] + p.stride;
    body[b.arena] += words;
    ++ar.chunk_capacity;
    m.batches.push_back(std::move(b));
  }
  for (auto& ar : arenas) ar.frame_words = (std::uint64_t(ar.chunk_capacity) * cs::engine::kChunkWords + 15) / 16 * 16;
  each_batch([&](Character&, Mesh&, Batch& b) {
    b.at.rows += std::uint32_t(arenas[b.arena].frame_words);
    b.at.palette += arenas[b.arena].frame_words;
  });
  for (std::size_t a = 0; a < arenas.size(); ++a) arenas[a].frame_words += body[a];
}

void Service::Impl::allocate() {
  for (auto& ar : arenas) {
    const int d = ar.dev;
    ar.mapped_frame = rt(d).info().host_unified_memory;
    for (int s = 0; s < 2; ++s) {
      ar.frame[s] = buffer(d, ar.frame_words * sizeof(float), CL_MEM_READ_ONLY);
      if (!ar.mapped_frame) ar.staging[s].assign(ar.frame_words, 0.f);
    }
    if (!ar.caller_memory)
      for (int s = 0; s < (opt.keep_previous ? 2 : 1); ++s) ar.out[s] = buffer(d, ar.out_bytes, CL_MEM_READ_WRITE, true);
  }
  each_batch([&](Character&, Mesh& m, Batch& b) {
    Arena& ar = arenas[b.arena];
    if (ar.caller_memory) {
      float* at = m.user_out + std::size_t(b.plan.first) * cs::skin::instance_stride(m.vertex_count(), stream_floats());
      ar.out[0] = ::cl::Buffer(rt(b.dev).context(), CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR, b.plan.output_bytes, at);
    }
    for (int s = 0; s < 2; ++s) {
      if (!ar.out[s]()) continue;
      if (b.at.out_bytes == 0 && b.plan.output_bytes == ar.out_bytes) {
        b.out[s] = ar.out[s];
        continue;
      }
      const cl_buffer_region region{std::size_t(b.at.out_bytes), std::size_t(b.plan.output_bytes)};
      b.out[s] = ar.out[s].createSubBuffer(CL_MEM_READ_WRITE, CL_BUFFER_CREATE_TYPE_REGION, &region);
    }
  });
}

void Service::Impl::plan() {
  unmap_all();
  for (auto& r : rts) r->queue().finish();
  std::vector<Need> need(rts.size());  // per device, estimated from the instances before planning
  for (std::size_t d = 0; d < rts.size(); ++d)
    for (const auto& c : chars) {
      const std::uint32_t n = split(std::uint32_t(c.instances.size()))[d];
      Need per = instance_need(c, d);
      need[d].outputs += n * per.outputs;
      need[d].palettes += n * per.palettes;
      for (const auto& m : c.meshes) need[d].rest += m.rest_bytes;
    }
  check_limit(need);
  std::uint32_t max_batch = opt.max_batch;
  bool separate = false;
  for (;;) {
    try {
      arenas.clear();
      for (auto& c : chars)
        for (auto& m : c.meshes) m.batches.clear();
      const auto planned_batches = batches_for(max_batch);
      std::vector<Need> exact(rts.size());
      for (std::size_t d = 0; d < rts.size(); ++d) exact[d].rest = need[d].rest;
      for (const auto& pb : planned_batches) exact[pb.d].add(batch_need(pb.p, pb.d, chars[pb.k].meshes[pb.l].user_out != nullptr));
      check_limit(exact);
      used = 0;
      for (const auto& n : exact) used += n.total();
      place_batches(planned_batches, separate);
      allocate();
      break;
    } catch (const ::cl::Error& e) {
      if (!is_allocation_failure(e.err())) rts[0]->fail(e, "allocating batch buffers");
      std::uint32_t largest = 0;
      each_batch([&](Character&, Mesh&, Batch& b) { largest = std::max(largest, b.plan.count); });
      const std::uint32_t current = max_batch ? max_batch : std::max<std::uint32_t>(largest, CS_LANES * 2);
      if (separate && current <= CS_LANES) {
        used = 0;
        arenas.clear();
        throw std::runtime_error("allocating batch buffers failed even for " + std::to_string(CS_LANES) + " instances: " +
                                 cs::cl::error_name(e.err()) + "; the crowd's buffers total " + cs::io::format_bytes(std::accumulate(need.begin(), need.end(), std::uint64_t(0), [](std::uint64_t a, const Need& n) { return a + n.total(); })) +
                                 " and the limit is " + cs::io::format_bytes(this->limit()) +
                                 ", more than the device could allocate: lower ServiceOptions::memory_cap (--memory-cap) to what the device has");
      }
      if (separate) max_batch = std::max<std::uint32_t>(CS_LANES, current / 2 / CS_LANES * CS_LANES);
      separate = true;  // first the arenas apart, then smaller batches
      ++retries;
    }
  }
  planned = true;
  for (auto& c : chars) c.planned_method = c.method;
  for (auto& i : inst) i.written[0] = i.written[1] = -1;  // new buffers: every row is empty
  frame = -1;
}

}  // namespace crowdskin
