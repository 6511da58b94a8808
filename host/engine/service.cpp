#include "engine/service_impl.h"

#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "asset/lod.h"
#include "io/bytes.h"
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


namespace {
std::vector<std::unique_ptr<cs::cl::Runtime>> open_devices(const ServiceOptions& o) {
  std::vector<std::unique_ptr<cs::cl::Runtime>> r;
  if (o.devices.empty()) {
    r.push_back(std::make_unique<cs::cl::Runtime>(o.device));
    return r;
  }
  for (const auto& sel : o.devices) {
    auto rt = std::make_unique<cs::cl::Runtime>(sel);
    for (const auto& other : r)
      if (other->info().global_index == rt->info().global_index)
        throw std::invalid_argument("device '" + sel + "' is given twice (" + rt->info().name + ")");
    r.push_back(std::move(rt));
  }
  return r;
}
}  // namespace

Service::Service(const ServiceOptions& options) : impl_(std::make_unique<Impl>(options, open_devices(options))) {}
Service::Service(cl_context context, cl_command_queue queue, const ServiceOptions& options) {
  std::vector<std::unique_ptr<cs::cl::Runtime>> r;
  r.push_back(std::make_unique<cs::cl::Runtime>(context, queue));
  impl_ = std::make_unique<Impl>(options, std::move(r));
}
Service::~Service() {
  try {
    impl_->unmap_all();
    for (auto& r : impl_->rts) r->queue().finish();
  } catch (...) {
  }
}

int Service::add_character(const std::string& model) { return ServiceAccess::add_character(*this, cs::asset::load_model(model)); }

int Service::add_character(const std::vector<std::string>& lods) {
  if (lods.empty()) throw std::invalid_argument("add_character: the list of LODs is empty");
  if (lods.size() == 1) return add_character(lods[0]);
  std::vector<cs::asset::Character> meshes;
  meshes.push_back(cs::asset::load_model(lods[0]));
  for (std::size_t k = 1; k < lods.size(); ++k) meshes.push_back(cs::asset::with_mesh_of(meshes[0], cs::asset::load_model(lods[k])));
  return ServiceAccess::add_character(*this, std::move(meshes));
}

const cs::cl::DeviceInfo& ServiceAccess::device(const Service& s) { return s.impl_->rts[0]->info(); }
std::vector<ServiceAccess::BatchKernel> ServiceAccess::batch_kernels(const Service& s) {
  std::vector<BatchKernel> out;
  for (const auto& r : s.impl_->ran) {
    const BatchOutput& o = s.impl_->outputs.at(r.output);
    out.push_back({o.character, o.lod, o.skinned, r.kernel, r.path, r.small});
  }
  return out;
}

void ServiceAccess::read_output(Service& s, const BatchOutput& b, float* out, std::size_t floats) {
  int dev = -1;  // the device whose batch it is
  s.impl_->each_batch([&](Service::Impl::Character&, Service::Impl::Mesh&, Service::Impl::Batch& x) {
    for (const auto& o : x.out)
      if (o() && o() == b.buffer) dev = x.dev;
  });
  if (dev < 0) throw std::invalid_argument("read_output: the buffer is no batch's output of this Service");
  try {
    if (b.done) clWaitForEvents(1, &b.done);
    const cl_int err = clEnqueueReadBuffer(s.impl_->queue(dev)(), b.buffer, CL_TRUE, 0, floats * sizeof(float), out, 0, nullptr, nullptr);
    if (err != CL_SUCCESS) throw ::cl::Error(err, "clEnqueueReadBuffer");
  } catch (const ::cl::Error& e) {
    s.impl_->rts[0]->fail(e, "reading a batch's output");
  }
}

int ServiceAccess::add_character(Service& s, cs::asset::Character c) { return add_character(s, cs::asset::split_lods(c)); }

int ServiceAccess::add_character(Service& s, std::vector<cs::asset::Character> lods) {
  auto& impl_ = s.impl_;
  if (lods.empty()) throw std::invalid_argument("add_character: the list of LODs is empty");
  Service::Impl::Character ch;
  for (const auto& c : lods) {
    if (impl_->opt.tangents && !c.has_tangents()) throw std::invalid_argument("tangents requested but the character has none");
    Service::Impl::Mesh m;
    const auto rest = cs::skin::pack_rest(c);
    m.vertices = rest.vertex_count;
    m.slots = rest.slots;
    for (auto& d : impl_->devs) m.rest.push_back(d->rest.add(rest));
    m.rest_bytes = impl_->devs[0]->rest.device_bytes(m.rest[0]);
    ch.meshes.push_back(std::move(m));
  }
  ch.bind = cs::anim::two_phase_bind(lods[0]);
  auto& radius = ch.reach.radius;
  auto& far_vertex = ch.reach.far_vertex;
  radius.assign(lods[0].joints.size(), -1.0);
  far_vertex.assign(lods[0].joints.size(), 0);
  for (const auto& c : lods) {
    const auto& mesh = c.mesh;
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
      const double r = glm::length(glm::dvec3(mesh.positions[v]));
      for (std::size_t k = 0; k < mesh.influence_count[v]; ++k) {
        const std::size_t j = mesh.joints[v][k];
        if (mesh.weights[v][k] > 0 && j < radius.size() && (r > radius[j] || !std::isfinite(r))) {
          if (&c == &lods[0] || radius[j] < 0) far_vertex[j] = std::uint32_t(v);
          radius[j] = r;
        }
      }
    }
  }
  ch.data = std::move(lods[0]);
  ch.lod_distances.assign(ch.meshes.size() - 1, std::numeric_limits<double>::infinity());
  impl_->chars.push_back(std::move(ch));
  impl_->planned = false;
  return int(impl_->chars.size()) - 1;
}

std::uint32_t Service::lod_count(int character) const { return std::uint32_t(impl_->character(character, "lod_count").meshes.size()); }

void Service::set_lod_distances(int character, const std::vector<double>& distances) {
  auto& c = impl_->character(character, "set_lod_distances");
  if (distances.size() + 1 != c.meshes.size())
    throw std::invalid_argument("set_lod_distances: character " + std::to_string(character) + " has " + std::to_string(c.meshes.size()) +
                                " LODs, so " + std::to_string(c.meshes.size() - 1) + " distances, not " + std::to_string(distances.size()));
  for (std::size_t k = 0; k < distances.size(); ++k)
    if (!(distances[k] >= 0) || (k > 0 && !(distances[k] > distances[k - 1])))
      throw std::invalid_argument("set_lod_distances: the distances must be >= 0 and ascending (distance " + std::to_string(k) + " is " +
                                  std::to_string(distances[k]) + ")");
  c.lod_distances = distances;
}

void Service::set_camera(double x, double y, double z) {
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) throw std::invalid_argument("set_camera: the position must be finite");
  impl_->camera = glm::dvec3(x, y, z);
}

std::size_t Service::instance_count() const {
  std::size_t n = 0;
  for (const auto& c : impl_->chars) n += c.instances.size();  // removed instances are in no list
  return n;
}

std::size_t Service::instance_stride(int character, int lod) const {
  return cs::skin::instance_stride(vertex_count(character, lod), stream_floats());
}

void Service::set_output_memory(int character, float* memory, std::size_t floats, int lod) {
  auto& m = impl_->mesh(character, lod, "set_output_memory");
  const auto& c = impl_->chars[std::size_t(character)];
  if (memory) {
    if (impl_->opt.keep_previous) throw std::invalid_argument("set_output_memory: not with keep_previous");
    if (impl_->opt.layout != Layout::kInstanceMajor) throw std::invalid_argument("set_output_memory: needs the instance-major layout");
    if (reinterpret_cast<std::uintptr_t>(memory) % 64 != 0) throw std::invalid_argument("set_output_memory: memory must be 64-byte aligned");
    const std::size_t need = c.instances.size() * instance_stride(character, lod);
    if (floats < need)
      throw std::invalid_argument("set_output_memory: " + std::to_string(floats) + " floats given, " + std::to_string(need) + " needed (" +
                                  std::to_string(c.instances.size()) + " instances x " + std::to_string(instance_stride(character, lod)) + ")");
  }
  impl_->unmap_all();
  for (auto& r : impl_->rts) r->queue().finish();
  m.user_out = memory;
  impl_->planned = false;
}
std::uint32_t Service::vertex_count(int character, int lod) const { return impl_->mesh(character, lod, "vertex_count").vertex_count(); }
std::uint32_t Service::joint_count(int character) const { return std::uint32_t(impl_->character(character, "joint_count").data.joints.size()); }
std::vector<std::string> Service::clip_names(int character) const {
  std::vector<std::string> names;
  for (const auto& c : impl_->character(character, "clip_names").data.clips) names.push_back(c.name);
  return names;
}
std::uint32_t Service::stream_floats() const { return impl_->stream_floats(); }
void Service::set_time(double t) {
  if (!std::isfinite(t)) throw std::invalid_argument("set_time: " + std::to_string(t) + " is not a finite time; the clock stays at " + std::to_string(impl_->t) + " s");
  impl_->t = t;
}
void Service::advance(double dt) {
  if (!std::isfinite(dt) || !std::isfinite(impl_->t + dt))
    throw std::invalid_argument("advance: " + std::to_string(dt) + " s does not leave a finite clock; it stays at " + std::to_string(impl_->t) + " s");
  impl_->t += dt;
}
double Service::time() const { return impl_->t; }
int Service::allocation_retries() const { return impl_->retries; }
std::size_t Service::memory_used() const { return impl_->used; }
std::size_t Service::memory_limit() const { return impl_->limit(); }
std::size_t Service::instance_bytes(int character) const {
  const auto n = impl_->instance_need(impl_->character(character, "instance_bytes"), 0);
  return n.outputs + n.palettes;
}
std::size_t Service::rest_bytes() const {
  std::size_t n = 0;
  for (const auto& c : impl_->chars)
    for (const auto& m : c.meshes) n += m.rest_bytes * impl_->rts.size();
  return n;
}

std::vector<std::uint32_t> Service::group_sizes(const std::vector<int>& chs, const std::vector<std::uint32_t>& instances) const {
  if (chs.size() != instances.size())
    throw std::invalid_argument("group_sizes: " + std::to_string(chs.size()) + " characters and " + std::to_string(instances.size()) + " counts");
  const std::uint64_t base = rest_bytes(), limit = memory_limit();
  std::vector<std::uint64_t> per(chs.size());   // each character's bytes per instance
  std::uint64_t all = 0, most = 0, sixteen = 0;  // every instance's bytes; the largest per instance; 16 of each
  for (std::size_t k = 0; k < chs.size(); ++k) {
    per[k] = instance_bytes(chs[k]);
    all += per[k] * instances[k];
    most = std::max(most, per[k]);
    sixteen += CS_LANES * per[k];
  }
  // Batches round their palettes up to whole tiles of 16 lanes: room is kept for that.
  const std::uint64_t spare = std::min<std::uint64_t>(2 * CS_LANES * most * chs.size(), limit / 16);
  if (base + all + spare <= limit) return instances;
  const std::uint64_t room = limit > base + spare ? limit - base - spare : 0;
  if (room < sixteen) {
    const bool one = chs.size() == 1;
    throw MemoryLimitError("the memory limit " + cs::io::format_bytes(limit) + " does not hold " + std::to_string(CS_LANES) + " " +
                               (one ? "instances of the character" : "instances of each of its " + std::to_string(chs.size()) + " characters") +
                               ": they need " + cs::io::format_bytes(base + spare + sixteen) + " (" + (one ? "its rest mesh " : "the rest meshes ") +
                               cs::io::format_bytes(base) + ", " + cs::io::format_bytes(sixteen / CS_LANES) + " per instance" + (one ? "" : " of each") + ")",
                           base + spare + sixteen, limit);
  }
  for (std::uint32_t groups = 2;; ++groups) {  // the fewest groups whose sizes fit the room
    std::vector<std::uint32_t> size(chs.size());
    std::uint64_t need = 0;
    for (std::size_t k = 0; k < chs.size(); ++k) {
      const std::uint32_t n = (instances[k] + groups - 1) / groups;
      size[k] = std::min(instances[k], (n + CS_LANES - 1) / CS_LANES * CS_LANES);
      need += per[k] * size[k];
    }
    if (need <= room) return size;
  }
}

const std::vector<BatchOutput>& Service::outputs() const { return impl_->outputs; }

DeviceInfo Service::device() const {
  const auto& i = impl_->rts[0]->info();
  DeviceInfo d;
  d.name = i.name;
  d.vendor = i.vendor;
  d.type = i.type;
  d.version = i.device_version;
  d.compute_units = i.compute_units;
  d.global_mem_bytes = i.global_mem_bytes;
  d.host_unified_memory = i.host_unified_memory;
  return d;
}

std::vector<Service::DeviceShare> Service::device_shares() const {
  std::vector<DeviceShare> v;
  for (std::size_t d = 0; d < impl_->rts.size(); ++d) v.push_back({impl_->rts[d]->info().name, impl_->share[d], impl_->measured[d]});
  return v;
}

std::vector<Service::ScaleReport> Service::scale_paths() const {
  std::vector<ScaleReport> out;
  for (const auto& c : impl_->chars) {
    ScaleReport r;
    auto name = [&](int j) { return cs::asset::joint_name(c.data, std::size_t(j)); };
    const Method method = c.planned_method;
    if (method == Method::kLbs) r.reason = "lbs";
    const cs::skin::InstancePalette* decided = nullptr;
    for (const auto& m : c.meshes)
      for (const auto& b : m.batches) {
        if (!decided || b.path > r.path) {
          r.path = b.path;
          decided = &b.decided;
        }
        if (b.decided.singular_joint >= 0 && r.singular_joint.empty()) r.singular_joint = name(b.decided.singular_joint);
      }
    if (decided && method != Method::kLbs) {
      r.reason = cs::skin::path_reason(decided->deciding_joint, decided->deciding, decided->deciding_joint < 0 ? "" : name(decided->deciding_joint));
      if (method == Method::kDlbScale) r.reason = "dlb-scale always takes the two-phase path; " + r.reason;
    }
    out.push_back(std::move(r));
  }
  return out;
}

std::vector<std::vector<std::uint32_t>> Service::batch_sizes() const {
  std::vector<std::vector<std::uint32_t>> out;
  for (const auto& c : impl_->chars) {
    out.emplace_back();
    for (const auto& m : c.meshes)
      for (const auto& b : m.batches) out.back().push_back(b.plan.count);
  }
  return out;
}

const char* version() { return CROWDSKIN_VERSION; }
std::string assets_dir() { return cs::asset::assets_dir(); }
std::string default_model() { return cs::asset::default_model_path(); }
const char* to_string(Method m) { return cs::skin::method_name(m); }
Vertex decode_vertex(Format f, const float* words) {
  const auto d = cs::skin::decode_vertex(f, words);
  Vertex v;
  for (int k = 0; k < 3; ++k) {
    v.position[k] = d.position[k];
    v.normal[k] = d.normal[k];
  }
  return v;
}

}  // namespace crowdskin

