#include "app/validate.h"

#include "app/run.h"
#include "anim/pose.h"
#include "asset/lod.h"
#include "cl/devices.h"
#include "engine/service.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"
#include "skin/decode.h"
#include "skin/reference.h"
#include "skin/skinner.h"
#include "io/json.h"
#include "asset/bounds.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <cstdio>
#include <sstream>

namespace cs::app {

Tolerance tolerance_for(skin::Method m, skin::Format f) {
  Tolerance t;
  if (m == skin::Method::kDlbScale) t.position_rel = 2e-5;  // two blends chained
  if (f == skin::Format::kOct16) t.normal_deg = 0.02;      // snorm16 octahedral quantisation (about 0.005 deg)
  // Half rounding: at most 2^-11 of each coordinate, so sqrt(3) 2^-11 = 8.5e-4 of the largest one
  // for the vector; validate's instances are in model space, where no coordinate exceeds the
  // diagonal (a crowd placed far from the origin loses more: see README).
  if (f == skin::Format::kF16) t.position_rel = 1e-3;
  return t;
}

double skinned_extent(const std::vector<glm::dvec3>& positions) {
  double far = 0;
  for (const auto& p : positions) far = std::max(far, glm::length(p));
  return std::max({asset::bounds_of(positions).diagonal(), far, 1e-30});
}

std::string kernel_label(const KernelReport& k) {
  std::string s = k.kernel + " (" + skin::scale_path_name(k.path) + (k.small ? ", small-batch" : "") + "; batches of";
  for (std::size_t i = 0; i < k.batch_sizes.size(); ++i) s += (i ? ", " : " ") + std::to_string(k.batch_sizes[i]);
  s += "; LOD";
  for (std::size_t i = 0; i < k.lods.size(); ++i) s += (i ? ", " : " ") + std::to_string(k.lods[i]);
  return s + ")";
}

std::string MethodReport::failure() const {
  char buf[256];
  std::string why;
  if (non_finite) why += std::to_string(non_finite) + " non-finite vertices; ";
  if (max_rel > tolerance.position_rel) {
    std::snprintf(buf, sizeof buf, "position %.3g of the skinned extent from the reference (tolerance %.0e); ", max_rel, tolerance.position_rel);
    why += buf;
  }
  if (hidden_max_rel > tolerance.position_rel) {
    std::snprintf(buf, sizeof buf, "hidden instances' kept output %.3g of the skinned extent from the frame they were last skinned at; ", hidden_max_rel);
    why += buf;
  }
  if (max_normal_deg > tolerance.normal_deg) {
    std::snprintf(buf, sizeof buf, "normal %.3g deg from the reference (tolerance %.2f); ", max_normal_deg, tolerance.normal_deg);
    why += buf;
  }
  if (rigid_vs_lbs > tolerance.position_rel) {
    std::snprintf(buf, sizeof buf, "vertices with one matrix %.3g of the diagonal from glTF's LBS (tolerance %.0e); ", rigid_vs_lbs,
                  tolerance.position_rel);
    why += buf;
  }
  if (scaled_blend_vs_lbs > tolerance.blend_rel) {
    std::snprintf(buf, sizeof buf,
                  "blended vertices with a scaled joint %.3g of the diagonal from glTF's LBS beyond DLB's rotational difference (limit %.3g): ",
                  scaled_blend_vs_lbs, tolerance.blend_rel);
    why += buf + worst_blend + "; ";
  }
  const KernelReport* worst = nullptr;  // the kernel the reference check failed in
  for (const auto& k : kernels)
    if ((k.non_finite || k.max_rel > tolerance.position_rel) && (!worst || k.non_finite > worst->non_finite || k.max_rel > worst->max_rel)) worst = &k;
  if (worst) why += "worst kernel: " + kernel_label(*worst) + "; ";
  if (why.size() >= 2) why.resize(why.size() - 2);
  return why;
}

namespace {

// What every method's run shares: the LODs, their reference meshes, the bind and the joints that
// influence vertices.
struct Setup {
  std::vector<asset::Character> lods;
  std::vector<ref::Mesh> meshes;
  anim::TwoPhaseBind bind;
  std::vector<char> influencing;
  std::string joint_name(std::size_t j) const { return asset::joint_name(lods[0], j); }
};

// `c` with each part's vertices in reverse order: a second rest mesh of the same skeleton.
asset::Character reversed_parts(asset::Character c) {
  asset::RestMesh& m = c.mesh;
  std::vector<std::uint32_t> to(m.vertex_count());
  for (std::uint32_t v = 0; v < to.size(); ++v) to[v] = v;
  for (const auto& p : c.parts)
    for (std::uint32_t k = 0; k < p.vertex_count; ++k) to[p.vertex_offset + k] = p.vertex_offset + p.vertex_count - 1 - k;
  auto permute = [&](auto& a) {
    if (a.empty()) return;
    auto b = a;
    for (std::size_t v = 0; v < to.size(); ++v) b[to[v]] = a[v];
    a = std::move(b);
  };
  permute(m.positions);
  permute(m.normals);
  permute(m.tangents);
  permute(m.uvs);
  permute(m.influence_count);
  permute(m.joints);
  permute(m.weights);
  for (auto& i : c.indices) i = to[i];
  return c;
}

Setup make_setup(const asset::Character& c) {
  Setup s;
  s.lods = asset::split_lods(c);
  if (s.lods.size() < 2) s.lods.push_back(reversed_parts(s.lods[0]));
  for (const auto& l : s.lods) s.meshes.push_back(ref::to_ref_mesh(l));
  s.bind = anim::two_phase_bind(s.lods[0]);
  s.influencing.assign(s.lods[0].joints.size(), 0);
  for (const auto& m : s.meshes)
    for (const auto& in : m.influences)
      for (int k = 0; k < in.count; ++k) s.influencing[in.joint[std::size_t(k)]] = 1;
  return s;
}

enum class GroupKind { kClips, kSharedRoot, kFedUniform, kFedGeneral };
// A batch the Service skins: a character of its own (the LODs again) with its instances.
struct Group {
  int character{-1};
  std::vector<int> ids;
  std::vector<anim::InstanceSpec> specs;  // as the reference evaluates them (fed: set each frame)
  int scaled_joint{-1};                   // fed groups: the joint whose local scale is `scale`
  glm::dvec3 scale{1.0};
  GroupKind kind{GroupKind::kClips};
};
// The scale-path groups' size: past the small-batch kernels, so every method runs its 16-lane
// kernels whatever --instances is.
constexpr std::uint32_t kPathGroup = CS_SMALL_BATCH + 1;

Group add_group(crowdskin::Service& svc, const Setup& s, skin::Method m, std::uint32_t n, GroupKind kind, std::uint64_t seed) {
  Group g;
  g.kind = kind;
  g.character = crowdskin::add_character(svc, s.lods);
  svc.set_method(g.character, m);
  auto descs = anim::varied_descs(s.lods[0], g.character, n, seed, true, m == skin::Method::kDlbScale);
  if (kind == GroupKind::kFedUniform || kind == GroupKind::kFedGeneral) {  // the last joint that moves vertices (a leaf, usually)
    for (std::size_t j = 0; j < s.influencing.size(); ++j)
      if (s.influencing[j]) g.scaled_joint = int(j);
    g.scale = kind == GroupKind::kFedUniform ? glm::dvec3(1.25) : glm::dvec3(1.25, 1.0, 0.8);  // the uniform path; the general one
  }
  for (auto& d : descs) {  // the Service takes the description; the reference its one conversion
    if (kind == GroupKind::kSharedRoot) d.root = crowdskin::Mat4::from(glm::dmat4(glm::dmat3(2.0)));
    g.ids.push_back(svc.add_instance(d));
    g.specs.push_back(anim::spec_of(s.lods[0], d, "validate"));
  }
  return g;
}

// A fed group's poses at service time t: the clip's joint locals with one joint's scale times g.scale,
// rounded to float as the Service takes them, handed to the Service and kept for the reference.
void feed(crowdskin::Service& svc, const Setup& s, Group& g, double t) {
  std::vector<asset::Trs> locals;
  std::vector<float> trs;
  for (std::size_t k = 0; k < g.ids.size(); ++k) {
    anim::InstanceSpec clip = g.specs[k];
    clip.fed = nullptr;
    anim::pose_locals(s.lods[0], clip, t, locals);
    auto fed = std::make_shared<anim::FedPose>();
    trs.clear();
    for (std::size_t j = 0; j < s.lods[0].joints.size(); ++j) {
      asset::Trs l = locals[std::size_t(s.lods[0].joints[j].node)];
      if (int(j) == g.scaled_joint) l.scale *= g.scale;
      const float f[10] = {float(l.translation.x), float(l.translation.y), float(l.translation.z), float(l.rotation.x), float(l.rotation.y),
                           float(l.rotation.z), float(l.rotation.w), float(l.scale.x), float(l.scale.y), float(l.scale.z)};
      trs.insert(trs.end(), f, f + 10);
      l.translation = glm::dvec3(f[0], f[1], f[2]);
      l.rotation = glm::normalize(glm::dquat(f[6], f[3], f[4], f[5]));
      l.scale = glm::dvec3(f[7], f[8], f[9]);
      fed->locals.push_back(l);
    }
    svc.set_pose_locals(g.ids[k], trs.data(), s.lods[0].joints.size());
    g.specs[k].fed = fed;
  }
}

// Every instance's output words (V * S floats, in vertex order), whatever the layout.
std::map<int, std::vector<float>> read_outputs(cl::Runtime& rt, crowdskin::Service& svc, const ValidateOptions& opt, std::uint32_t S) {
  std::map<int, std::vector<float>> out;
  std::vector<float> host;
  for (const auto& b : svc.outputs()) {
    const std::uint32_t V = svc.vertex_count(b.character, b.lod);
    if (opt.layout == skin::Layout::kInstanceMajor) {
      for (int id : b.instances) {
        if (svc.lod(id) != b.lod) continue;
        const float* w = svc.vertices(id);
        out[id].assign(w, w + std::size_t(V) * S);
      }
      continue;
    }
    ::cl::Buffer buffer(b.buffer, true);
    host.resize(buffer.getInfo<CL_MEM_SIZE>() / sizeof(float));
    rt.queue().enqueueReadBuffer(buffer, CL_TRUE, 0, host.size() * sizeof(float), host.data());
    for (std::size_t row = 0; row < b.instances.size(); ++row) {  // vertex-major: the lanes, this LOD's instances only
      auto& w = out[b.instances[row]];
      w.resize(std::size_t(V) * S);
      for (std::uint32_t v = 0; v < V; ++v)
        for (std::uint32_t k = 0; k < S; ++k) w[std::size_t(v) * S + k] = host.at(skin::output_index(opt.layout, std::uint32_t(row), v, k, V, S));
    }
  }
  return out;
}

// The truth's per-joint facts for the blend allowance: scaled or not, rotation, posed position.
struct JointFacts {
  std::vector<char> scaled;
  std::vector<glm::dquat> rotation;
  std::vector<glm::dvec3> position;
};
JointFacts joint_facts(const Setup& s, const std::vector<glm::dmat4>& truth, MethodReport& r) {
  JointFacts f;
  f.scaled.assign(truth.size(), 0);
  f.rotation.resize(truth.size());
  f.position.resize(truth.size());
  for (std::size_t j = 0; j < truth.size(); ++j) {
    if (!s.influencing[j]) continue;
    const auto js = skin::split_joint(truth[j], s.bind.bind_position[j]);
    f.scaled[j] = js.path != skin::ScalePath::kRigid;
    f.rotation[j] = js.rigid.r;
    f.position[j] = glm::dvec3(truth[j] * glm::dvec4(s.bind.bind_position[j], 1.0));
    if (r.singular_joint.empty() && js.degenerate) r.singular_joint = s.joint_name(j);
  }
  return f;
}

// The worst blended vertex, named with its joints and their scales.
std::string describe_blend(const Setup& s, const ref::Influences& in, const std::vector<glm::dmat4>& truth, std::uint32_t v, int id, double t) {
  std::string w = "vertex " + std::to_string(v) + " of instance " + std::to_string(id) + " at t " + std::to_string(t).substr(0, 5) + ", joints";
  for (int k = 0; k < in.count; ++k) {
    const std::size_t j = in.joint[std::size_t(k)];
    const auto js = skin::split_joint(truth[j], s.bind.bind_position[j]);
    char buf[160];
    std::snprintf(buf, sizeof buf, " '%s' (weight %.3g, scale %.4g %.4g %.4g%s)", s.joint_name(j).c_str(), in.weight[std::size_t(k)], js.singular.x,
                  js.singular.y, js.singular.z, js.mirrored ? ", mirrored" : "");
    w += buf;
  }
  return w;
}

// One vertex against glTF's LBS: one matrix (rule 1) or a blend, the blend beyond DLB's rotational
// allowance r (1 - cos(theta / 2)) (r the farthest posed joint position, theta the largest relative
// rotation between the vertex's joints) where a joint has scale.
void check_truth(const Setup& s, MethodReport& r, const ref::Influences& in, const std::vector<glm::dmat4>& truth, const JointFacts& f,
                 const glm::dvec3& p, const glm::dvec3& lbs, double extent, std::uint32_t v, int id, double t, bool blends) {
  bool one = true;
  for (int k = 1; k < in.count && one; ++k) one = truth[in.joint[std::size_t(k)]] == truth[in.joint[0]];
  const double g = glm::length(p - lbs) / extent;
  if (one) {
    ++r.rigid_vertices;
    r.rigid_vs_lbs = std::max(r.rigid_vs_lbs, g);
    return;
  }
  if (!blends) return;
  ++r.blend_vertices;
  r.blend_vs_lbs = std::max(r.blend_vs_lbs, g);
  bool scaled = false;
  double radius = 0, theta = 0;
  for (int k = 0; k < in.count; ++k) {
    const std::size_t j = in.joint[std::size_t(k)];
    scaled = scaled || f.scaled[j];
    radius = std::max(radius, glm::length(lbs - f.position[j]));
    for (int l = 0; l < k; ++l) {
      const double dot = std::abs(dq::dot4(f.rotation[in.joint[std::size_t(l)]], f.rotation[j]));
      theta = std::max(theta, 2.0 * std::acos(std::min(1.0, dot)));
    }
  }
  if (!scaled) return;
  ++r.scaled_blend_vertices;
  const double excess = std::max(0.0, glm::length(p - lbs) - radius * (1.0 - std::cos(theta / 2))) / extent;
  if (excess > r.scaled_blend_vs_lbs) {
    r.scaled_blend_vs_lbs = excess;
    r.worst_blend = describe_blend(s, in, truth, v, id, t);
  }
}

// One instance's output (`words`, skinned at time t at `lod`) against the reference and glTF's LBS
// (its blends only where `blends`: the scale-path groups' scales are validate's, not the rig's).
// Returns its worst position error against the reference, of the skinned extent, and adds its
// non-finite vertices to `non_finite`.
double check_instance(const Setup& s, MethodReport& r, skin::Method m, const ValidateOptions& opt, const std::vector<float>& words, int lod,
                      const anim::InstanceSpec& spec, double t, int id, bool blends, double& sum, std::size_t& non_finite) {
  const ref::Mesh& mesh = s.meshes[std::size_t(lod)];
  const auto want = skin::reference_skin(m, mesh, anim::instance_palette(s.lods[0], spec, t, m));
  std::vector<glm::dmat4> truth;
  anim::truth_matrices(s.lods[0], spec, t, m, &s.bind, truth);
  const auto gltf = ref::skin_lbs(mesh, truth);
  const JointFacts f = joint_facts(s, truth, r);
  const double extent = skinned_extent(want.positions), truth_extent = skinned_extent(gltf.positions);
  const std::uint32_t S = skin::stream_floats(opt.format, false);
  double worst = 0;
  for (std::uint32_t v = 0; v < mesh.vertex_count(); ++v) {
    const auto d = skin::decode_vertex(opt.format, &words[std::size_t(v) * S]);
    const glm::dvec3 p(d.position), n(d.normal);
    if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && std::isfinite(n.x) && std::isfinite(n.y) && std::isfinite(n.z))) {
      ++non_finite;
      continue;
    }
    const double e = glm::length(p - want.positions[v]);
    r.max_abs = std::max(r.max_abs, e);
    worst = std::max(worst, e / extent);
    sum += e;
    const double ang = glm::degrees(std::atan2(glm::length(glm::cross(n, want.normals[v])), glm::dot(n, want.normals[v])));
    r.max_normal_deg = std::max(r.max_normal_deg, ang);
    ++r.vertices_checked;
    check_truth(s, r, mesh.influences[v], truth, f, p, gltf.positions[v], truth_extent, v, id, t, blends);
  }
  return worst;
}

// The report entry of the kernel that skinned instance `id` this frame (added when first seen).
KernelReport& kernel_of(MethodReport& r, const crowdskin::ServiceAccess::BatchKernel& b) {
  for (auto& k : r.kernels)
    if (k.kernel == b.kernel && k.path == b.path && k.small == b.small) return k;
  KernelReport k;
  k.kernel = b.kernel;
  k.path = b.path;
  k.small = b.small;
  r.kernels.push_back(k);
  return r.kernels.back();
}

void add_sorted(std::vector<std::uint32_t>& v, std::uint32_t x) {
  if (std::find(v.begin(), v.end(), x) == v.end()) v.insert(std::upper_bound(v.begin(), v.end(), x), x);
}

// One frame's outputs checked: each skinned instance against its time and kernel, each hidden one
// against the time it was last skinned at.
void check_frame(cl::Runtime& rt, crowdskin::Service& svc, const Setup& s, MethodReport& r, skin::Method m, const ValidateOptions& opt,
                 const std::vector<Group>& groups, std::map<int, std::pair<double, anim::InstanceSpec>>& last, double t, double& sum) {
  const auto words = read_outputs(rt, svc, opt, skin::stream_floats(opt.format, false));
  const auto kernels = crowdskin::ServiceAccess::batch_kernels(svc);
  std::map<int, const crowdskin::ServiceAccess::BatchKernel*> ran;
  for (const auto& b : kernels)
    for (int id : b.instances) ran[id] = &b;
  for (const Group& g : groups)
    for (std::size_t k = 0; k < g.ids.size(); ++k) {
      const int id = g.ids[k];
      const auto it = ran.find(id);
      if (it != ran.end()) last[id] = {t, g.specs[k]};
      const auto& [when, spec] = last.at(id);
      std::size_t bad = 0;
      const double e = check_instance(s, r, m, opt, words.at(id), svc.lod(id), spec, when, id, g.kind == GroupKind::kClips, sum, bad);
      r.max_rel = std::max(r.max_rel, e);
      r.non_finite += bad;
      if (it == ran.end()) {
        ++r.hidden_checked;
        r.hidden_max_rel = std::max(r.hidden_max_rel, e);
        continue;
      }
      KernelReport& kr = kernel_of(r, *it->second);
      add_sorted(kr.batch_sizes, std::uint32_t(it->second->instances.size()));
      if (std::find(kr.lods.begin(), kr.lods.end(), it->second->lod) == kr.lods.end()) kr.lods.push_back(it->second->lod);
      std::sort(kr.lods.begin(), kr.lods.end());
      ++kr.instances_checked;
      kr.max_rel = std::max(kr.max_rel, e);
      kr.non_finite += bad;
    }
}

// The path the Service reports for the groups' characters (the most general over them and the frames).
void take_path(const crowdskin::Service& svc, std::span<const Group> groups, MethodReport& r) {
  const auto paths = svc.scale_paths();
  for (const Group& g : groups) {
    const auto& p = paths.at(std::size_t(g.character));
    if (r.path_reason.empty() || p.path > r.path) {
      r.path = p.path;
      r.path_reason = p.reason;
    }
    if (r.singular_joint.empty()) r.singular_joint = p.singular_joint;
  }
}

// The method's variants (every path, and the small-batch kernel where the layout takes it) that
// none of the batches ran: a rig and --instances that do not reach them leave them unchecked.
std::vector<std::string> variants_not_run(skin::Method m, const ValidateOptions& opt, const std::vector<KernelReport>& ran) {
  std::vector<std::string> out;
  auto check = [&](const char* name, skin::ScalePath path, bool small) {
    for (const auto& k : ran)
      if (k.kernel == name && k.small == small) return;
    const std::string label = std::string(name) + " (" + skin::scale_path_name(path) + (small ? ", small-batch" : "") + ")";
    if (std::find(out.begin(), out.end(), label) == out.end()) out.push_back(label);
  };
  for (skin::ScalePath p : {skin::ScalePath::kRigid, skin::ScalePath::kShared, skin::ScalePath::kUniform, skin::ScalePath::kGeneral}) {
    const skin::ScalePath kp = skin::kernel_path(m, p);
    check(skin::kernel_name(m, kp), kp, false);
    if (const auto* e = skin::small_kernel_entry(m, kp); e && opt.layout == skin::Layout::kInstanceMajor) check(e->name, kp, true);
  }
  return out;
}

MethodReport validate_method(cl::Runtime& rt, const Setup& s, skin::Method m, const ValidateOptions& opt) {
  MethodReport r;
  r.method = m;
  r.tolerance = tolerance_for(m, opt.format);
  r.tolerance.blend_rel = opt.blend_rel;
  crowdskin::ServiceOptions so;
  so.layout = opt.layout;
  so.format = opt.format;
  crowdskin::Service svc(rt.context()(), rt.queue()(), so);
  std::vector<Group> groups;
  for (std::uint32_t n = 1; n <= std::min<std::uint32_t>(CS_SMALL_BATCH, opt.instances); ++n)
    groups.push_back(add_group(svc, s, m, n, GroupKind::kClips, opt.seed + n));
  if (opt.instances > CS_SMALL_BATCH) groups.push_back(add_group(svc, s, m, opt.instances, GroupKind::kClips, opt.seed));
  const std::vector<int> big = groups.back().ids;  // the largest batch: one instance at LOD 1, one hidden
  if (big.size() > 2) svc.set_lod(big[2], 1);
  // Hidden every other frame (instance-major only: vertex-major keeps every lane).
  const int hidden = opt.layout == skin::Layout::kInstanceMajor && big.size() > 1 ? big[1] : -1;
  const std::size_t clip_groups = groups.size();
  for (GroupKind kind : {GroupKind::kSharedRoot, GroupKind::kFedUniform, GroupKind::kFedGeneral})
    groups.push_back(add_group(svc, s, m, kPathGroup, kind, opt.seed + 100 + std::uint64_t(kind)));
  std::map<int, std::pair<double, anim::InstanceSpec>> last;
  double sum = 0;
  for (std::uint32_t f = 0; f < opt.frames; ++f) {
    const double t = f / opt.fps;
    svc.set_time(t);
    for (Group& g : groups)
      if (g.scaled_joint >= 0) feed(svc, s, g, t);
    if (hidden >= 0) svc.set_visible(hidden, f % 2 == 0);
    svc.skin();
    svc.finish();
    check_frame(rt, svc, s, r, m, opt, groups, last, t, sum);
    if (m != skin::Method::kLbs) take_path(svc, std::span(groups).first(clip_groups), r);  // the rig's own path
  }
  r.mean_abs = r.vertices_checked ? sum / double(r.vertices_checked) : 0.0;
  r.not_run = variants_not_run(m, opt, r.kernels);
  if (m == skin::Method::kLbs) r.path_reason = "lbs";
  return r;
}

}  // namespace

std::vector<MethodReport> validate(cl::Runtime& rt, const asset::Character& c, const ValidateOptions& opt) {
  const Setup s = make_setup(c);
  std::vector<MethodReport> out;
  for (skin::Method m : opt.methods) out.push_back(validate_method(rt, s, m, opt));
  return out;
}

namespace {

std::string strings_json(const std::vector<std::string>& v) {
  std::string o = "[";
  for (std::size_t i = 0; i < v.size(); ++i) o += (i ? ", \"" : "\"") + io::json_escape(v[i]) + "\"";
  return o + "]";
}

std::string kernels_json(const std::vector<KernelReport>& ks) {
  std::ostringstream o;
  o.precision(9);
  o << "[";
  for (std::size_t i = 0; i < ks.size(); ++i) {
    const auto& k = ks[i];
    o << (i ? ", " : "") << "{\"kernel\": \"" << k.kernel << "\", \"scale_path\": \"" << skin::scale_path_name(k.path) << "\", \"small_batch\": "
      << (k.small ? "true" : "false") << ", \"batch_sizes\": [";
    for (std::size_t b = 0; b < k.batch_sizes.size(); ++b) o << (b ? ", " : "") << k.batch_sizes[b];
    o << "], \"lods\": [";
    for (std::size_t b = 0; b < k.lods.size(); ++b) o << (b ? ", " : "") << k.lods[b];
    o << "], \"instances_checked\": " << k.instances_checked << ", \"max_rel_position_error\": " << k.max_rel << ", \"non_finite\": " << k.non_finite
      << "}";
  }
  return o.str() + "]";
}

}  // namespace

std::string validate_json(const cl::Runtime& rt, const std::string& model, const ValidateOptions& opt,
                          const std::vector<MethodReport>& reports) {
  std::ostringstream o;
  o.precision(9);
  o << "{\"schema_version\": " << io::kJsonSchemaVersion << ", \"device\": \"" << io::json_escape(rt.info().name) << "\", \"platform\": \"" << io::json_escape(rt.info().platform_name)
    << "\", \"model\": \"" << io::json_escape(model) << "\", \"instances\": " << opt.instances << ", \"frames\": " << opt.frames
    << ", \"layout\": \"" << skin::layout_name(opt.layout) << "\", \"vertex_format\": \"" << skin::format_name(opt.format)
    << "\", \"methods\": {";
  bool all = true;
  for (std::size_t k = 0; k < reports.size(); ++k) {
    const auto& r = reports[k];
    all &= r.pass();
    o << (k ? ", " : "") << "\"" << skin::method_name(r.method) << "\": {\"max_abs_position_error\": " << r.max_abs
      << ", \"mean_abs_position_error\": " << r.mean_abs << ", \"max_rel_position_error\": " << r.max_rel
      << ", \"max_normal_angle_deg\": " << r.max_normal_deg << ", \"non_finite\": " << r.non_finite
      << ", \"vertices_checked\": " << r.vertices_checked << ", \"rigid_vs_lbs\": " << r.rigid_vs_lbs << ", \"blend_vs_lbs\": " << r.blend_vs_lbs
      << ", \"scaled_blend_vs_lbs\": " << r.scaled_blend_vs_lbs << ", \"rigid_vertices\": " << r.rigid_vertices << ", \"blend_vertices\": "
      << r.blend_vertices << ", \"scaled_blend_vertices\": " << r.scaled_blend_vertices << ", \"worst_blend\": \""
      << io::json_escape(r.worst_blend) << "\", \"scale_path\": \"" << skin::scale_path_name(r.path) << "\", \"scale_path_reason\": \""
      << io::json_escape(r.path_reason) << "\", \"singular_joint\": \"" << io::json_escape(r.singular_joint) << "\", \"kernels\": " << kernels_json(r.kernels) << ", \"kernels_not_run\": " << strings_json(r.not_run)
      << ", \"hidden_checked\": " << r.hidden_checked << ", \"hidden_max_rel_position_error\": " << r.hidden_max_rel
      << ", \"tolerance\": {\"max_rel_position_error\": " << r.tolerance.position_rel << ", \"max_normal_angle_deg\": " << r.tolerance.normal_deg
      << ", \"rigid_vs_lbs\": " << r.tolerance.position_rel << ", \"scaled_blend_vs_lbs\": " << r.tolerance.blend_rel << "}, \"pass\": "
      << (r.pass() ? "true" : "false") << ", \"failure\": \"" << io::json_escape(r.failure()) << "\"}";
  }
  o << "}, \"pass\": " << (all ? "true" : "false") << "}\n";
  return o.str();
}

std::string validate_table(const cl::Runtime& rt, const std::string& model, const ValidateOptions& opt,
                           const std::vector<MethodReport>& reports) {
  std::ostringstream o;
  char line[512];
  o << "model " << model << "\ndevice " << rt.info().name << " (" << rt.info().platform_name << ")\n"
    << opt.instances << " instances x " << opt.frames << " frames, " << skin::layout_name(opt.layout) << " output, "
    << skin::format_name(opt.format) << "; the Service skins batches of 1.." << std::min<std::uint32_t>(CS_SMALL_BATCH, opt.instances)
    << (opt.instances > CS_SMALL_BATCH ? " and " + std::to_string(opt.instances) : std::string())
    << " (one instance hidden every other frame, one at LOD 1) and a group per scale path; the reference skins the model-matrix palettes\n";
  std::snprintf(line, sizeof line, "%-16s %10s %10s %10s %9s %9s %10s %10s %10s %8s  %s\n", "method", "max |dp|", "mean |dp|", "max/ext",
                "normal deg", "non-fin.", "1-mat/lbs", "blend/lbs", "scaled/lbs", "path", "verdict (tolerances)");
  o << line;
  for (const auto& r : reports) {
    std::snprintf(line, sizeof line, "%-16s %10.3e %10.3e %10.3e %9.4f %9zu %10.3e %10.3e %10.3e %8s  %s (%.0e, %.2f deg; scaled blends %.3g)\n",
                  skin::method_name(r.method), r.max_abs, r.mean_abs, r.max_rel, r.max_normal_deg, r.non_finite, r.rigid_vs_lbs, r.blend_vs_lbs,
                  r.scaled_blend_vs_lbs, skin::scale_path_name(r.path), r.pass() ? "pass" : "FAIL", r.tolerance.position_rel, r.tolerance.normal_deg,
                  r.tolerance.blend_rel);
    o << line;
  }
  o << "max/ext: against the double reference of the same method, of the skinned result's extent (its diagonal or its largest\n"
       "|position|, the larger). Against glTF's LBS (double), of the same extent of glTF's result: 1-mat = vertices\n"
       "with one matrix (must match), blend = the others (DLB differs there by design), scaled = blended vertices with a scaled joint,\n"
       "beyond DLB's rotational difference r (1 - cos(theta / 2)) (must be within the blend limit)\n";
  for (const auto& r : reports) {
    for (const auto& k : r.kernels) {
      std::snprintf(line, sizeof line, "%s ran %s: %zu instance-frames, max/extent %.3e\n", skin::method_name(r.method), kernel_label(k).c_str(),
                    k.instances_checked, k.max_rel);
      o << line;
    }
    for (const auto& k : r.not_run)
      o << skin::method_name(r.method) << " did not run " << k << ": not checked (no batch took it: a rig on a more general path takes no cheaper one, and the 16-lane kernels of the rig's own path need --instances 11 or more)\n";
    if (r.hidden_checked) {
      std::snprintf(line, sizeof line, "%s kept the output of %zu hidden instance-frames: max/extent %.3e against the frame last skinned\n",
                    skin::method_name(r.method), r.hidden_checked, r.hidden_max_rel);
      o << line;
    }
    if (r.method != skin::Method::kLbs) o << skin::method_name(r.method) << " path " << skin::scale_path_name(r.path) << ": " << r.path_reason << "\n";
    if (!r.singular_joint.empty()) o << skin::method_name(r.method) << ": singular matrix (zero scale) on joint '" << r.singular_joint << "'\n";
    if (!r.pass()) o << skin::method_name(r.method) << " FAILED: " << r.failure() << "\n";
  }
  return o.str();
}

}  // namespace cs::app
