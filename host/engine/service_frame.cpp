#include "engine/service_impl.h"

#include "skin/decode.h"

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

auto Service::Impl::output(int id, bool previous) -> const float* {
  Instance& i = live(id, previous ? "previous_vertices" : "vertices");
  if (frame < 0 || repacked)
    throw std::logic_error(repacked ? "instances were removed since the last frame: call skin() before reading results"
                                    : "no frame has been skinned yet");
  if (i.last_lod < 0) throw std::logic_error("instance " + std::to_string(id) + " has not been skinned yet (it has been invisible)");
  if (opt.layout != Layout::kInstanceMajor) throw std::logic_error("vertices() needs the instance-major layout");
  const int latest = i.written[1] > i.written[0] ? 1 : 0;
  int s = latest;
  if (previous) {
    s = 1 - latest;
    if (i.written[s] < 0 || i.written[s] != i.written[latest] - 1) return nullptr;
  }
  auto& m = chars[std::size_t(i.character)].meshes[std::size_t(i.last_lod)];
  std::uint32_t row = 0;
  Batch& b = batch_of(m, i.slot, &row);
  if (b.done[s]()) b.done[s].wait();
  const float* base = arenas[b.arena].read(rt(b.dev), s) + b.at.out_bytes / sizeof(float);
  return base + std::size_t(row) * cs::skin::instance_stride(m.vertex_count(), stream_floats());
}

void Service::Impl::begin_frame() {
  repacked = false;
  started = Clock::now();
  ++frame;
  for (auto& a : arenas) a.release_output(rt(a.dev), out_set(frame));
  outputs.clear();
  ran.clear();
  stats = FrameStats{};
  for (auto& c : chars)
    for (int id : c.instances) {
      auto& i = inst[std::size_t(id)];
      if (i.fade.active) advance_fade(i);
      i.lod = lod_of(c, i);
    }
}

void Service::Impl::advance_fade(Instance& i) {
  i.spec = spec_of(fading(i, t), "cross_fade");
  i.spec.fed = i.fed;
  if (t < i.fade.start + i.fade.duration) return;
  i.desc.clip = i.fade.to.clip;
  i.desc.time_offset = i.fade.to.time_offset;
  i.desc.speed = i.fade.to.speed;
  i.desc.loop = i.fade.to.loop;
  i.desc.layers.clear();
  if (i.fade.to.weight != 1 || !i.fade.to.joint_weights.empty()) i.desc.layers.push_back(i.fade.to);
  i.spec = spec_of(i.desc, "cross_fade");
  i.spec.fed = i.fed;
  i.fade.active = false;
}

void Service::Impl::lanes_of(const Character& c, const Batch& b, int lod, bool restore, std::vector<std::uint32_t>& slots, std::vector<double>& when) const {
  for (std::uint32_t k = b.plan.first; k < b.plan.first + b.plan.count; ++k) {
    const auto& i = inst[std::size_t(c.instances[k])];
    if (i.visible && i.lod == lod) {
      slots.push_back(k);
      when.push_back(t);
    } else if (restore && !i.visible && i.last_lod == lod) {
      slots.push_back(k);
      when.push_back(i.last_time);
    }
  }
}

void Service::Impl::add_work(FrameWork& w, Character& c, Mesh& m, Batch& b, int lod, const std::vector<std::uint32_t>& slots, std::vector<double> when) {
  float* host = arenas[b.arena].begin_write(rt(b.dev), set());
  std::vector<std::uint32_t> rows(slots.size());
  for (std::size_t k = 0; k < slots.size(); ++k) rows[k] = slots[k] - b.plan.first;
  std::memcpy(host + b.at.rows, rows.data(), rows.size() * sizeof(std::uint32_t));
  cs::engine::PaletteBatch p;
  p.character = &c.data;
  p.bind = &c.bind;
  p.reach = &c.reach;
  p.method = c.method;
  for (std::uint32_t k : slots) {
    p.specs.push_back(&inst[std::size_t(c.instances[k])].spec);
    p.ids.push_back(c.instances[k]);
  }
  p.when = std::move(when);
  p.path = b.path;
  p.palette = host + b.at.palette;
  // Vertex-major output keeps every lane (set_visible refuses invisibility there); instance-major
  // output skins the active lanes only, writing their rows.
  p.stride = opt.layout == Layout::kVertexMajor ? b.plan.stride : cs::skin::palette_stride(std::uint32_t(slots.size()));
  w.palettes.push_back(std::move(p));
  w.batches.push_back(&b);
  w.meshes.push_back(&m);
  w.lods.push_back(lod);
}

auto Service::Impl::collect(bool restore) -> FrameWork {
  FrameWork w;
  const int os = out_set(frame);
  for (std::size_t ci = 0; ci < chars.size(); ++ci) {
    auto& c = chars[ci];
    for (std::size_t lod = 0; lod < c.meshes.size(); ++lod)
      for (auto& b : c.meshes[lod].batches) {
        std::vector<std::uint32_t> slots;
        std::vector<double> when;
        lanes_of(c, b, int(lod), restore, slots, when);
        BatchOutput o;
        o.character = int(ci);
        o.lod = int(lod);
        o.buffer = b.out[os]();
        // Vertex-major lanes hold the active instances in order (no row list): with instances at
        // another LOD they are not the range's rows, so the batch names them as the lanes hold them.
        if (opt.layout == Layout::kVertexMajor)
          for (std::uint32_t k : slots) o.instances.push_back(c.instances[k]);
        else
          o.instances.assign(c.instances.begin() + b.plan.first, c.instances.begin() + b.plan.first + b.plan.count);
        if (!slots.empty()) {
          w.output.push_back(outputs.size());
          add_work(w, c, c.meshes[lod], b, int(lod), slots, std::move(when));
        }
        outputs.push_back(std::move(o));
      }
  }
  return w;
}

auto Service::Impl::dispatch(const FrameWork& w) -> std::vector<::cl::Event> {
  std::vector<std::vector<cs::engine::DispatchChunk>> per(arenas.size());
  for (std::size_t k = 0; k < w.palettes.size(); ++k) {
    const auto& p = w.palettes[k];
    const Batch& b = *w.batches[k];
    const Mesh& m = *w.meshes[k];
    Device& dev = *devs[std::size_t(b.dev)];
    if (!dev.lanes) dev.lanes = cs::skin::kernel_lanes();
    cs::engine::DispatchChunk c;
    c.variant = {p.method, p.path, opt.layout, opt.format, opt.tangents, m.slots, dev.lanes, p.small};
    c.spec.vertex_count = m.vertices;
    c.spec.rest_base = dev.rest.base(m.rest[std::size_t(b.dev)]);
    c.spec.instances = p.lanes();
    c.spec.stride = p.stride;
    c.spec.joints = cs::skin::palette_entries(p.method, p.path, std::uint32_t(p.character->joints.size()));
    c.spec.instance_stride = std::uint32_t(cs::skin::instance_stride(m.vertices, stream_floats()));
    c.spec.rows_base = b.at.rows;
    c.spec.palette_base = b.at.palette;
    c.spec.out_base = b.at.out_bytes / sizeof(float);
    c.batch = k;
    per[b.arena].push_back(c);
  }
  launches.clear();
  launch_dev.clear();
  std::vector<::cl::Event> done(w.palettes.size());
  for (std::size_t a = 0; a < arenas.size(); ++a) {
    if (per[a].empty()) continue;
    const int d = arenas[a].dev;
    cs::engine::DispatchJob job{&rt(d), &devs[std::size_t(d)]->kernels, &devs[std::size_t(d)]->rest, &arenas[a], set(), out_set(frame), &per[a]};
    for (auto& l : job.run()) {
      for (std::size_t k : l.batches) done[k] = l.done;
      launches.push_back(std::move(l));
      launch_dev.push_back(d);
    }
  }
  stats.launches = launches.size();
  return done;
}

void Service::Impl::record(FrameWork& w, std::size_t k, const ::cl::Event& done) {
  const int os = out_set(frame);
  auto& p = w.palettes[k];
  Batch& b = *w.batches[k];
  BatchOutput& o = outputs[w.output[k]];
  b.done[os] = done;
  o.done = done();
  for (std::size_t m = 0; m < p.ids.size(); ++m) {
    auto& i = inst[std::size_t(p.ids[m])];
    o.skinned.push_back(p.ids[m]);
    i.written[os] = frame;
    i.last_lod = w.lods[k];
    i.last_time = p.when[m];
  }
  ran.push_back({w.output[k], p.small ? cs::skin::small_kernel_entry(p.method, p.path)->name : cs::skin::kernel_name(p.method, p.path), p.path, p.small});
  b.ran_frame = frame;
  b.ran_count = p.lanes();
  b.path = p.needed;
  b.decided = std::move(p.decided);
  ++stats.batches;
}

void Service::Impl::rebalance() {
  if (rts.size() < 2 || rebalances >= 3) return;
  double total = 0;
  bool all = true;
  for (double m : measured) {
    total += m;
    all &= m > 0;
  }
  if (!all || !(total > 0)) return;
  double change = 0;
  std::vector<double> w(rts.size());
  for (std::size_t d = 0; d < w.size(); ++d) {
    w[d] = measured[d] / total;
    change = std::max(change, std::abs(w[d] - weight[d]));
  }
  if (change > 0.05) {
    weight = w;
    planned = false;  // the next skin() replans with the new split
    ++rebalances;
  }
}

FrameStats Service::skin(Method method) {
  for (auto& c : impl_->chars) c.method = method;
  return skin();
}

void Service::set_method(int character, Method method) { impl_->character(character, "set_method").method = method; }
Method Service::method(int character) const { return impl_->character(character, "method").method; }

FrameStats Service::skin() {
  Impl& I = *impl_;
  bool replan = !I.planned;
  for (const auto& c : I.chars) replan |= c.method != c.planned_method;
  if (replan) {
    I.fail_alloc_above = 0;
    if (const char* e = std::getenv("CROWDSKIN_FAIL_ALLOC_ABOVE"); e && *e) {  // a test hook: fail allocations above this many bytes
      const std::string v = e;
      if (v.find_first_not_of("0123456789") != std::string::npos || v.size() > 19)
        throw std::invalid_argument("CROWDSKIN_FAIL_ALLOC_ABOVE='" + v + "': a byte count (digits only), or unset");
      I.fail_alloc_above = std::strtoull(e, nullptr, 10);
    }
    I.plan();
  }
  I.begin_frame();
  try {
    Impl::FrameWork work = I.collect(I.frame == 0);  // new buffers: invisible instances are skinned once at their last time
    const auto t0 = Clock::now();
    cs::engine::PaletteJob{&work.palettes, &I.pool, I.opt.layout, I.opt.tangents}.run();
    I.stats.pose_ms = ms_since(t0);
    const auto done = I.dispatch(work);
    for (std::size_t k = 0; k < done.size(); ++k) I.record(work, k, done[k]);
  } catch (const ::cl::Error& e) {
    I.rts[0]->fail(e, "skinning a frame");
  }
  return I.stats;
}

FrameStats Service::finish() {
  Impl& I = *impl_;
  if (I.frame < 0) return I.stats;
  const int os = I.out_set(I.frame);
  std::vector<double> dev_ms(I.rts.size(), 0.0), dev_verts(I.rts.size(), 0.0);
  double kernel = 0;
  for (std::size_t k = 0; k < I.launches.size(); ++k) {
    auto& l = I.launches[k];
    const std::size_t d = std::size_t(I.launch_dev[k]);
    l.done.wait();
    if (!I.rts[d]->profiling()) continue;
    const double ms = double(l.done.getProfilingInfo<CL_PROFILING_COMMAND_END>() - l.done.getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-6;
    kernel += ms;
    dev_ms[d] += ms;
    dev_verts[d] += l.vertices;
  }
  for (auto& a : I.arenas)  // caller memory: mapped, so that the caller's copy is current
    if (a.caller_memory) a.read(I.rt(a.dev), os);
  I.stats.kernel_ms = kernel;
  I.stats.wall_ms = ms_since(I.started);
  for (std::size_t d = 0; d < I.rts.size(); ++d)
    if (dev_ms[d] > 0) I.measured[d] = dev_verts[d] / (dev_ms[d] * 1e-3);
  I.rebalance();
  return I.stats;
}

const float* Service::vertices(int instance) { return impl_->output(instance, false); }

const float* Service::previous_vertices(int instance) {
  if (!impl_->opt.keep_previous) throw std::logic_error("previous_vertices() needs ServiceOptions::keep_previous");
  if (impl_->frame < 1) return nullptr;
  return impl_->output(instance, true);
}

Bounds Service::bounds(int instance) {
  const float* v = vertices(instance);
  const auto& i = impl_->inst[std::size_t(instance)];
  const std::uint32_t n = vertex_count(i.character, i.last_lod), S = stream_floats();
  glm::vec3 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
  for (std::uint32_t k = 0; k < n; ++k) {
    const glm::vec3 p = cs::skin::decode_vertex(impl_->opt.format, v + std::size_t(k) * S).position;
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  Bounds b;
  for (int k = 0; k < 3; ++k) {
    b.min[k] = lo[k];
    b.max[k] = hi[k];
  }
  return b;
}

}  // namespace crowdskin
