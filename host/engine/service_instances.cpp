#include "engine/service_impl.h"

#include "asset/character.h"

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

auto Service::Impl::character(int id, const char* call) -> Character& {
  if (id < 0 || std::size_t(id) >= chars.size())
    throw std::invalid_argument(std::string(call) + ": character " + std::to_string(id) + " is not registered (" +
                                std::to_string(chars.size()) + " characters)");
  return chars[std::size_t(id)];
}

auto Service::Impl::mesh(int character_id, int lod, const char* call) -> Mesh& {
  auto& c = character(character_id, call);
  if (lod < 0 || std::size_t(lod) >= c.meshes.size())
    throw std::invalid_argument(std::string(call) + ": character " + std::to_string(character_id) + " has no LOD " + std::to_string(lod) +
                                " (it has " + std::to_string(c.meshes.size()) + ")");
  return c.meshes[std::size_t(lod)];
}

auto Service::Impl::live(int id, const char* call) -> Instance& {
  if (id < 0 || std::size_t(id) >= inst.size())
    throw std::out_of_range(std::string(call) + ": instance " + std::to_string(id) + " does not exist");
  if (inst[std::size_t(id)].character < 0) throw std::out_of_range(std::string(call) + ": instance " + std::to_string(id) + " was removed");
  return inst[std::size_t(id)];
}

auto Service::Impl::spec_of(const InstanceDesc& d, const char* call) -> cs::anim::InstanceSpec {
  return cs::anim::spec_of(character(d.character, call).data, d, call);
}

auto Service::Impl::fading(const Instance& i, double now) const -> InstanceDesc {
  InstanceDesc d = i.desc;
  const double a = std::clamp((now - i.fade.start) / i.fade.duration, 0.0, 1.0);
  d.layers = i.fade.from;
  for (auto& l : d.layers) l.weight *= 1 - a;
  d.layers.push_back(i.fade.to);
  d.layers.back().weight *= a;
  if (a <= 0) d.layers.pop_back();  // the sum stays positive at both ends
  if (a >= 1) d.layers.erase(d.layers.begin(), d.layers.end() - 1);
  return d;
}

auto Service::Impl::lod_of(const Character& c, const Instance& i) const -> int {
  if (i.lod_pin >= 0) return i.lod_pin;
  if (c.meshes.size() < 2) return 0;
  const glm::dvec3 at(i.desc.root.m[12], i.desc.root.m[13], i.desc.root.m[14]);
  const double dist = glm::length(at - camera);
  int l = 0;
  while (std::size_t(l) < c.lod_distances.size() && dist >= c.lod_distances[std::size_t(l)]) ++l;
  return l;
}

auto Service::Impl::batch_of(Mesh& m, std::uint32_t k, std::uint32_t* row) -> Batch& {
  for (auto& b : m.batches)
    if (k >= b.plan.first && k < b.plan.first + b.plan.count) {
      *row = k - b.plan.first;
      return b;
    }
  throw std::logic_error("instance slot " + std::to_string(k) + " is in no batch");
}

void Service::set_lod(int id, int lod) {
  auto& i = impl_->live(id, "set_lod");
  if (lod != -1) impl_->mesh(i.character, lod, "set_lod");
  i.lod_pin = lod;
}

int Service::lod(int id) const {
  const auto& i = impl_->live(id, "lod");
  return i.last_lod < 0 ? impl_->lod_of(impl_->chars[std::size_t(i.character)], i) : i.last_lod;
}

int Service::add_instance(const InstanceDesc& d) {
  Impl::Instance i;
  i.spec = impl_->spec_of(d, "instance");
  auto& ch = impl_->chars[std::size_t(d.character)];
  for (const auto& m : ch.meshes)
    if (m.user_out)
      throw std::invalid_argument("instance: character " + std::to_string(d.character) + " writes into caller memory sized for its instances; "
                                  "call set_output_memory again after adding instances");
  i.desc = d;
  i.character = d.character;
  i.slot = std::uint32_t(ch.instances.size());
  impl_->inst.push_back(std::move(i));
  ch.instances.push_back(int(impl_->inst.size()) - 1);
  impl_->planned = false;
  return int(impl_->inst.size()) - 1;
}

void Service::remove_instance(int id) {
  auto& i = impl_->live(id, "remove_instance");
  auto& ch = impl_->chars[std::size_t(i.character)];
  for (const auto& m : ch.meshes)
    if (m.user_out)
      throw std::invalid_argument("remove_instance: character " + std::to_string(i.character) +
                                  " writes into caller memory laid out by its instances; call set_output_memory(" +
                                  std::to_string(i.character) + ", nullptr, 0) first");
  ch.instances.erase(ch.instances.begin() + std::ptrdiff_t(i.slot));
  for (std::size_t n = i.slot; n < ch.instances.size(); ++n) impl_->inst[std::size_t(ch.instances[n])].slot = std::uint32_t(n);
  i.character = -1;  // removed: the id is never given again
  i.fed.reset();
  i.spec = {};
  impl_->planned = false;
  impl_->repacked = true;
}

void Service::set_instance(int id, const InstanceDesc& d) {
  auto& i = impl_->live(id, "set_instance");
  if (d.character != i.character)
    throw std::invalid_argument("set_instance: instance " + std::to_string(id) + " is of character " + std::to_string(i.character) + ", not " +
                                std::to_string(d.character) + " (remove it and add one of the other character)");
  i.spec = impl_->spec_of(d, "set_instance");
  i.spec.fed = i.fed;
  i.desc = d;
  i.fade.active = false;
}

void Service::set_root(int id, const Mat4& root) {
  auto& i = impl_->live(id, "set_root");
  for (double x : root.m)
    if (!std::isfinite(x)) throw std::invalid_argument("set_root: instance " + std::to_string(id) + ": the root transform is not finite");
  i.desc.root = root;
  i.spec.root = to_glm(root);
}

const InstanceDesc& Service::instance(int id) const { return impl_->live(id, "instance").desc; }

void Service::cross_fade(int id, int clip, double seconds) {
  ClipLayer to;
  to.clip = clip;
  to.time_offset = -impl_->t;  // starts now, at the clip's beginning
  cross_fade(id, to, seconds);
}

void Service::cross_fade(int id, const ClipLayer& to, double seconds) {
  auto& i = impl_->live(id, "cross_fade");
  if (!(seconds > 0) || !std::isfinite(seconds))
    throw std::invalid_argument("cross_fade: the fade must last more than 0 seconds, not " + std::to_string(seconds));
  Impl::Fade f;
  const InstanceDesc now = i.fade.active ? impl_->fading(i, impl_->t) : i.desc;
  f.from = now.layers;
  if (f.from.empty()) {
    ClipLayer l;
    l.clip = now.clip;
    l.time_offset = now.time_offset;
    l.speed = now.speed;
    l.loop = now.loop;
    f.from.push_back(l);
  }
  f.to = to;
  f.start = impl_->t;
  f.duration = seconds;
  f.active = true;
  InstanceDesc check = i.desc;
  check.layers = f.from;
  check.layers.push_back(to);
  impl_->spec_of(check, "cross_fade");  // the target layer is checked now
  i.fade = std::move(f);
}

void Service::set_pose_matrices(int id, const float* matrices, std::size_t count, std::size_t stride_bytes) {
  impl_->feed(id, matrices, count, stride_bytes, 16, "set_pose_matrices", [](cs::anim::FedPose& p, const float* e, const auto& at) {
    glm::dmat4 m;
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) m[c][r] = double(e[4 * c + r]);
    if (std::abs(m[0][3]) + std::abs(m[1][3]) + std::abs(m[2][3]) + std::abs(m[3][3] - 1.0) > 1e-5)
      throw std::invalid_argument(at() + ": the matrix's last row is not 0 0 0 1 (an affine transform)");
    p.model.push_back(m);
  });
}

void Service::set_pose_locals(int id, const float* trs, std::size_t count, std::size_t stride_bytes) {
  impl_->feed(id, trs, count, stride_bytes, 10, "set_pose_locals", [](cs::anim::FedPose& p, const float* e, const auto& at) {
    cs::asset::Trs l;
    l.translation = glm::dvec3(e[0], e[1], e[2]);
    l.rotation = glm::dquat(double(e[6]), double(e[3]), double(e[4]), double(e[5]));  // (w, x, y, z)
    const double len = glm::length(l.rotation);
    if (!(len > 1e-6)) throw std::invalid_argument(at() + ": the rotation quaternion is zero");
    l.rotation /= len;
    l.scale = glm::dvec3(e[7], e[8], e[9]);
    p.locals.push_back(l);
  });
}

void Service::clear_pose(int id) {
  auto& i = impl_->live(id, "clear_pose");
  i.fed.reset();
  i.spec.fed.reset();
}

void Service::set_visible(int id, bool visible) {
  auto& i = impl_->live(id, "set_visible");
  if (!visible && impl_->opt.layout != Layout::kInstanceMajor)
    throw std::invalid_argument("set_visible: needs the instance-major layout (vertex-major batches skin every lane)");
  i.visible = visible;
}
bool Service::visible(int id) const { return impl_->live(id, "visible").visible; }

}  // namespace crowdskin
