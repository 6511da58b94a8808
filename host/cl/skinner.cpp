#include "cl/skinner.h"

#include "cl/errors.h"

#include <glm/gtc/packing.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <span>
#include <stdexcept>

namespace cs::cl {

static_assert(sizeof(cs_skin_params) == 32, "cs_skin_params must match the OpenCL C struct");
static_assert(offsetof(cs_skin_params, palette_stride) == 8, "cs_skin_params layout");
static_assert(offsetof(cs_skin_params, stream_floats) == 16, "cs_skin_params layout");
static_assert(CS_LANES == 16, "palette blocks of 16 lanes: a work-item takes all 16 (float16) or one half (float8)");
static_assert(CS_TWO_PHASE_FLOATS == CS_LBS_FLOATS + CS_DQ_FLOATS, "two-phase palette = scale rows + dq");

const char* method_name(Method m) {
  switch (m) {
    case Method::kLbs: return "lbs";
    case Method::kDlb: return "dlb";
    case Method::kDlbPrecomputed: return "dlb-precomputed";
    case Method::kDlbScale: return "dlb-scale";
  }
  return "?";
}

Method parse_method(const std::string& s) {
  for (Method m : kAllMethods)
    if (s == method_name(m)) return m;
  throw std::invalid_argument("unknown method '" + s + "' (use lbs, dlb, dlb-precomputed, dlb-scale or all)");
}

ScalePath kernel_path(Method m, ScalePath path) {
  switch (m) {
    case Method::kLbs: return ScalePath::kRigid;
    case Method::kDlbScale: return ScalePath::kGeneral;
    default: return path;
  }
}

std::uint32_t max_palette_components(Method m) { return m == Method::kLbs ? CS_LBS_FLOATS : CS_TWO_PHASE_FLOATS; }

std::uint32_t palette_entries(Method m, ScalePath path, std::uint32_t joints) {
  return joints + (kernel_path(m, path) == ScalePath::kShared ? 1u : 0u);
}

std::string kernel_name(Method m, ScalePath path) {
  switch (m) {
    case Method::kLbs: return "skin_lbs";
    case Method::kDlbScale: return "skin_dlb_scale";
    default: {
      const std::string base = m == Method::kDlb ? "skin_dlb" : "skin_dlb_precomputed";
      switch (path) {
        case ScalePath::kRigid: return base;
        case ScalePath::kShared: return base + "_shared";
        case ScalePath::kUniform: return base + "_uniform";
        case ScalePath::kGeneral: return m == Method::kDlb ? "skin_dlb_scale" : "skin_dlb_scale_precomputed";
      }
    }
  }
  return "?";
}

std::uint32_t palette_components(Method m, ScalePath path) {
  if (m == Method::kLbs) return CS_LBS_FLOATS;
  switch (kernel_path(m, path)) {
    case ScalePath::kRigid:
    case ScalePath::kShared: return CS_DQ_FLOATS;
    case ScalePath::kUniform: return CS_DQ_UNIFORM_FLOATS;
    default: return CS_TWO_PHASE_FLOATS;
  }
}

const char* layout_name(Layout l) { return l == Layout::kInstanceMajor ? "instance-major" : "vertex-major"; }

const char* format_name(Format f) { return f == Format::kOct16 ? "oct16" : f == Format::kF16 ? "f16" : "f32"; }

Format parse_format(const std::string& s) {
  if (s == "f32") return Format::kF32;
  if (s == "oct16") return Format::kOct16;
  if (s == "f16") return Format::kF16;
  throw std::invalid_argument("unknown output format '" + s + "' (use f32, oct16 or f16)");
}

DecodedVertex decode_vertex(Format f, const float* w) {
  switch (f) {
    case Format::kOct16:
      return {glm::vec3(w[0], w[1], w[2]), decode_oct16(w[3])};
    case Format::kF16: {
      std::uint32_t u[3];
      std::memcpy(u, w, sizeof u);
      const glm::vec2 a = glm::unpackHalf2x16(u[0]), b = glm::unpackHalf2x16(u[1]), c = glm::unpackHalf2x16(u[2]);
      return {glm::vec3(a.x, a.y, b.x), glm::vec3(b.y, c.x, c.y)};
    }
    case Format::kF32:
      break;
  }
  return {glm::vec3(w[0], w[1], w[2]), glm::vec3(w[3], w[4], w[5])};
}

glm::vec3 decode_oct16(float word) {
  std::uint32_t u;
  std::memcpy(&u, &word, 4);
  const float x = std::max(float(std::int16_t(u & 0xffff)) / 32767.f, -1.f), y = std::max(float(std::int16_t(u >> 16)) / 32767.f, -1.f);
  glm::vec3 n(x, y, 1.f - std::abs(x) - std::abs(y));
  if (n.z < 0) {
    const float ox = n.x;
    n.x = (1.f - std::abs(n.y)) * (ox >= 0 ? 1.f : -1.f);
    n.y = (1.f - std::abs(ox)) * (n.y >= 0 ? 1.f : -1.f);
  }
  return glm::normalize(n);
}

std::uint32_t palette_stride(std::uint32_t instances) {
  return std::max<std::uint32_t>(CS_LANES, (instances + CS_LANES - 1) / CS_LANES * CS_LANES);
}

void sort_by_magnitude(ref::Mesh& mesh) {
  for (auto& in : mesh.influences) {
    std::array<int, ref::kMaxInfluences> order{};
    for (int k = 0; k < in.count; ++k) order[std::size_t(k)] = k;
    std::stable_sort(order.begin(), order.begin() + in.count,
                     [&](int a, int b) { return std::abs(in.weight[std::size_t(a)]) > std::abs(in.weight[std::size_t(b)]); });
    ref::Influences s = in;
    for (int k = 0; k < in.count; ++k) {
      s.joint[std::size_t(k)] = in.joint[std::size_t(order[std::size_t(k)])];
      s.weight[std::size_t(k)] = in.weight[std::size_t(order[std::size_t(k)])];
    }
    in = s;
  }
}

namespace {
// The DLB kernels' degenerate-blend threshold on |b0|^2 (abi.h: geom's t2), summed in float in slot
// order, as the kernels did before it moved here; the relative weights w_k / w_0 and the threshold
// for their blend, t2 / w_0^2 (0 where w_0 is 0: every weight is then 0, and slot 0's transform,
// which the degenerate fallback would give, is what the relative blend gives).
void write_dq_blend(RestData& r) {
  r.relative_weights.assign(r.weights.size(), 0.f);
  for (std::size_t v = 0; v < r.vertex_count; ++v) {
    const float* w = &r.weights[v * r.slots];
    float sum = 0.f;
    for (std::uint32_t k = 0; k < r.slots; ++k) sum += std::abs(w[k]);
    const float t = CS_DEGENERATE_BLEND * sum;
    float* g = &r.geom[v * CS_GEOM_FLOATS];
    g[CS_GEOM_THRESHOLD] = t * t;
    g[CS_GEOM_THRESHOLD_RELATIVE] = 0.f;
    if (w[0] == 0.f) continue;
    for (std::uint32_t k = 0; k < r.slots; ++k) r.relative_weights[v * r.slots + k] = k == 0 ? w[0] : w[k] / w[0];
    const float tr = t / std::abs(w[0]);
    g[CS_GEOM_THRESHOLD_RELATIVE] = tr * tr;
  }
}
}  // namespace

RestData pack_rest(const ref::Mesh& mesh) {
  RestData r;
  r.vertex_count = std::uint32_t(mesh.vertex_count());
  int most = 1;
  for (const auto& in : mesh.influences) most = std::max(most, int(in.count));
  r.slots = most <= 4 ? 4 : 8;
  r.has_tangents = !mesh.tangents.empty();
  r.geom.resize(std::size_t(r.vertex_count) * CS_GEOM_FLOATS);
  r.joints.assign(std::size_t(r.vertex_count) * r.slots, 0);
  r.weights.assign(std::size_t(r.vertex_count) * r.slots, 0.f);
  if (r.has_tangents) r.tangents.resize(std::size_t(r.vertex_count) * 4);
  for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
    const auto& p = mesh.positions[v];
    const glm::dvec3 n = mesh.normals.empty() ? glm::dvec3(0, 0, 1) : mesh.normals[v];
    const float g[6] = {float(p.x), float(p.y), float(p.z), float(n.x), float(n.y), float(n.z)};
    std::copy(g, g + 6, r.geom.begin() + std::ptrdiff_t(v * CS_GEOM_FLOATS));
    if (r.has_tangents)
      for (int k = 0; k < 4; ++k) r.tangents[v * 4 + std::size_t(k)] = float(mesh.tangents[v][k]);
    const auto& in = mesh.influences[v];
    for (int k = 0; k < in.count; ++k) {
      if (k > 0 && std::abs(in.weight[std::size_t(k)]) > std::abs(in.weight[std::size_t(k - 1)]))
        throw std::invalid_argument("vertex " + std::to_string(v) + ": influences are not sorted by |weight| (call sort_by_magnitude)");
      r.joints[v * r.slots + std::size_t(k)] = in.joint[std::size_t(k)];
      r.weights[v * r.slots + std::size_t(k)] = float(in.weight[std::size_t(k)]);
    }
  }
  write_dq_blend(r);
  return r;
}

RestData pack_rest(const asset::Character& c) {
  const asset::RestMesh& m = c.mesh;
  RestData r;
  r.vertex_count = std::uint32_t(m.vertex_count());
  r.slots = c.max_influences() <= 4 ? 4 : 8;
  r.has_tangents = c.has_tangents();
  r.geom.resize(std::size_t(r.vertex_count) * CS_GEOM_FLOATS);
  r.joints.assign(std::size_t(r.vertex_count) * r.slots, 0);
  r.weights.assign(std::size_t(r.vertex_count) * r.slots, 0.f);
  if (r.has_tangents) r.tangents.resize(std::size_t(r.vertex_count) * 4);
  for (std::size_t v = 0; v < m.vertex_count(); ++v) {
    const float g[6] = {m.positions[v].x, m.positions[v].y, m.positions[v].z, m.normals[v].x, m.normals[v].y, m.normals[v].z};
    std::copy(g, g + 6, r.geom.begin() + std::ptrdiff_t(v * CS_GEOM_FLOATS));
    if (r.has_tangents)
      for (int k = 0; k < 4; ++k) r.tangents[v * 4 + std::size_t(k)] = m.tangents[v][k];
    for (int k = 0; k < m.influence_count[v]; ++k) {
      r.joints[v * r.slots + std::size_t(k)] = m.joints[v][std::size_t(k)];
      r.weights[v * r.slots + std::size_t(k)] = m.weights[v][std::size_t(k)];
    }
  }
  write_dq_blend(r);
  return r;
}

namespace {
constexpr std::uint32_t kMaxPaletteComponents = CS_TWO_PHASE_FLOATS;  // the widest palette entry
static_assert(kMaxPaletteComponents >= CS_LBS_FLOATS && kMaxPaletteComponents >= CS_DQ_FLOATS);
}  // namespace

glm::dmat4 InstancePalette::scale_matrix(std::size_t j) const {
  switch (path) {
    case ScalePath::kRigid: return glm::dmat4(1.0);
    case ScalePath::kShared: return glm::dmat4(glm::dmat3(shared));
    case ScalePath::kUniform: return anim::uniform_matrix(uniform.at(j));
    default: return matrices.at(j);
  }
}

ScalePath batch_path(Method method, std::span<const InstancePalette> instances) {
  ScalePath p = ScalePath::kRigid;
  for (const auto& x : instances) p = std::max(p, x.path);
  return kernel_path(method, p);
}

namespace {
// Checks one lane's palette against the batch's: sizes for `joints` entries, and a path the batch's covers.
void check_lane(Method method, ScalePath path, const InstancePalette& p, std::size_t joints, const std::string& where) {
  bool ok = method == Method::kLbs ? p.matrices.size() == joints : p.dqs.size() == joints;
  if (method == Method::kDlbScale) ok = ok && p.matrices.size() == joints;
  if (ok && method != Method::kLbs && method != Method::kDlbScale) {
    if (kernel_path(method, p.path) > path) {
      throw std::invalid_argument(where + " needs the " + anim::scale_path_name(p.path) + " path, the batch is packed for " +
                                  anim::scale_path_name(path));
    }
    ok = (p.path != ScalePath::kUniform || p.uniform.size() == joints) && (p.path != ScalePath::kGeneral || p.matrices.size() == joints) &&
         (p.path != ScalePath::kShared || p.shared > 0);
  }
  if (!ok)
    throw std::invalid_argument(where + " has a palette of another size (" + std::to_string(joints) + " joints expected for " +
                                method_name(method) + ")");
}
std::size_t palette_joints(Method method, const InstancePalette& p) { return method == Method::kLbs ? p.matrices.size() : p.dqs.size(); }
}  // namespace

void write_lanes(Method method, ScalePath path, std::span<const InstancePalette> p, std::uint32_t lane, float* out) {
  if (p.empty()) return;
  if (lane % CS_LANES + p.size() > CS_LANES)
    throw std::invalid_argument("write_lanes: lanes " + std::to_string(lane) + " to " + std::to_string(lane + p.size() - 1) +
                                " cross a tile of " + std::to_string(CS_LANES));
  path = kernel_path(method, path);
  const std::uint32_t comps = palette_components(method, path);
  const std::size_t joints = palette_joints(method, p[0]);
  for (std::size_t l = 0; l < p.size(); ++l) check_lane(method, path, p[l], joints, "write_lanes: lane " + std::to_string(lane + l));
  const bool rows = method == Method::kLbs || path == ScalePath::kGeneral;  // 12 matrix rows first
  // Component c of joint j is CS_LANES floats after component c - 1, and joint j + 1 follows joint j's
  // last component: one pointer walks the tile's rows.
  float* o = out + palette_index(0, 0, lane, comps, palette_entries(method, path, std::uint32_t(joints)));
  float row[kMaxPaletteComponents][CS_LANES];  // one joint's rows for these lanes
  for (std::size_t j = 0; j < joints; ++j) {
    for (std::size_t l = 0; l < p.size(); ++l) {
      std::uint32_t c = 0;
      if (rows) {
        const glm::dmat4 m = method == Method::kLbs || method == Method::kDlbScale ? p[l].matrices[j] : p[l].scale_matrix(j);
        for (int r = 0; r < 3; ++r)
          for (int col = 0; col < 4; ++col) row[c++][l] = float(m[col][r]);
      }
      if (method != Method::kLbs) {
        const dq::dualquatd& q = p[l].dqs[j];
        // Shared: [R | t / s], the scale factored out (dual part / s); the kernel scales the position.
        const double d = path == ScalePath::kShared ? 1.0 / p[l].shared : 1.0;
        for (double x : {q.real.x, q.real.y, q.real.z, q.real.w, d * q.dual.x, d * q.dual.y, d * q.dual.z, d * q.dual.w}) row[c++][l] = float(x);
      }
      if (path == ScalePath::kUniform) {
        const glm::dvec4 u = p[l].path == ScalePath::kUniform ? p[l].uniform[j]
                             : p[l].path == ScalePath::kShared ? glm::dvec4(p[l].shared, 0.0, 0.0, 0.0)
                                                               : glm::dvec4(1.0, 0.0, 0.0, 0.0);
        for (int k = 0; k < 4; ++k) row[c++][l] = float(u[k]);
      }
    }
    for (std::uint32_t c = 0; c < comps; ++c, o += CS_LANES) std::copy_n(row[c], p.size(), o);
  }
  if (path == ScalePath::kShared) {  // the last entry: each lane's scale
    for (std::uint32_t c = 0; c < comps; ++c) {
      for (std::size_t l = 0; l < p.size(); ++l) row[c][l] = c == 0 ? float(p[l].shared) : 0.f;
      std::copy_n(row[c], p.size(), o + c * CS_LANES);
    }
  }
}

std::vector<float> pack_palettes(Method method, const std::vector<InstancePalette>& instances, std::uint32_t stride) {
  return pack_palettes(method, instances, stride, batch_path(method, instances));
}

std::vector<float> pack_palettes(Method method, const std::vector<InstancePalette>& instances, std::uint32_t stride, ScalePath path) {
  if (instances.empty()) throw std::invalid_argument("pack_palettes: no instances");
  if (stride < instances.size()) throw std::invalid_argument("pack_palettes: stride smaller than the instance count");
  path = kernel_path(method, path);
  const std::size_t joints = palette_joints(method, instances[0]);
  for (std::size_t i = 0; i < instances.size(); ++i) check_lane(method, path, instances[i], joints, "pack_palettes: instance " + std::to_string(i));
  std::vector<float> out(std::size_t(palette_entries(method, path, std::uint32_t(joints))) * palette_components(method, path) * stride);
  const std::span<const InstancePalette> all(instances);
  for (std::size_t i = 0; i < instances.size(); i += CS_LANES)
    write_lanes(method, path, all.subspan(i, std::min<std::size_t>(CS_LANES, instances.size() - i)), std::uint32_t(i), out.data());
  for (auto i = std::uint32_t(instances.size()); i < stride; ++i) write_lanes(method, path, all.first(1), i, out.data());
  return out;
}

Skinner::Skinner(Runtime& rt, const RestData& rest) : rt_(rt), rest_(rest) {
  if (rest.vertex_count == 0) throw std::invalid_argument("Skinner: the character has no vertices");
  try {
    auto upload = [&](const auto& v) {
      using T = typename std::decay_t<decltype(v)>::value_type;
      return ::cl::Buffer(rt_.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, std::max<std::size_t>(1, v.size()) * sizeof(T),
                          const_cast<T*>(v.empty() ? nullptr : v.data()));
    };
    geom_ = upload(rest_.geom);
    joints_ = upload(rest_.joints);
    weights_ = upload(rest_.weights);
    relative_weights_ = upload(rest_.relative_weights);
    tangents_ = rest_.has_tangents ? upload(rest_.tangents) : ::cl::Buffer(rt_.context(), CL_MEM_READ_ONLY, 16);
  } catch (const ::cl::Error& e) {
    rt_.fail(e, "uploading the rest data");
  }
}

std::size_t Skinner::output_floats(Layout layout, std::uint32_t instances, std::uint32_t stride, bool tangents, Format f) const {
  const std::size_t s = stream_floats(tangents, f);
  return layout == Layout::kInstanceMajor ? std::size_t(instances) * instance_stride(rest_.vertex_count, std::uint32_t(s))
                                          : std::size_t(stride) * rest_.vertex_count * s;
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

::cl::Kernel Skinner::kernel(Method method, Layout layout, Format format, bool tangents, ScalePath path) {
  path = kernel_path(method, path);
  const auto key = std::make_tuple(int(method), int(layout), int(format), tangents, int(path));
  if (auto it = kernels_.find(key); it != kernels_.end()) return it->second;
  if (!lanes_) lanes_ = kernel_lanes();
  const std::string opts = "-DCS_VEC=" + std::to_string(lanes_) + " -DCS_MAXINF=" + std::to_string(rest_.slots) + " -DCS_LAYOUT=" + std::to_string(int(layout)) +
                           (format == Format::kF32 ? std::string() : " -DCS_FORMAT=" + std::to_string(int(format))) +
                           (tangents ? " -DCS_TANGENTS=1" : "");
  ::cl::Program p = rt_.program("skin", opts);
  const std::string name = kernel_name(method, path);
  try {
    ::cl::Kernel k(p, name.c_str());
    kernels_[key] = k;
    return k;
  } catch (const ::cl::Error& e) {
    rt_.fail(e, "creating kernel " + name);
  }
}

cs_skin_params Skinner::params(std::uint32_t joints, std::uint32_t instances, std::uint32_t stride, bool tangents, Format format) const {
  if (joints == 0) throw std::invalid_argument("a palette needs at least one joint");
  if (instances == 0) throw std::invalid_argument("a batch needs at least one instance");
  if (stride < instances || stride % CS_LANES != 0)
    throw std::invalid_argument("palette stride " + std::to_string(stride) + " must be a multiple of " + std::to_string(CS_LANES) +
                                " and at least the instance count " + std::to_string(instances));
  if (tangents && !rest_.has_tangents) throw std::invalid_argument("tangents requested but the character has none");
  cs_skin_params prm{};
  prm.vertex_count = rest_.vertex_count;
  prm.instance_count = instances;
  prm.palette_stride = stride;
  prm.flags = tangents ? CS_FLAG_TANGENTS : 0u;
  prm.stream_floats = stream_floats(tangents, format);
  prm.joint_count = joints;
  prm.instance_stride = std::uint32_t(instance_stride(rest_.vertex_count, prm.stream_floats));
  return prm;
}

void Skinner::set_args(::cl::Kernel& k, const ::cl::Buffer& weights, const ::cl::Buffer& palette, const ::cl::Buffer& out) {
  k.setArg(0, geom_);
  k.setArg(1, joints_);
  k.setArg(2, weights);
  k.setArg(3, tangents_);
  k.setArg(4, palette);
  k.setArg(5, out);
}

::cl::Event Skinner::enqueue(Method method, Layout layout, const ::cl::Buffer& palette, std::uint32_t joints, std::uint32_t instances,
                             std::uint32_t stride, const ::cl::Buffer& out, bool tangents, const std::vector<::cl::Event>* wait,
                             Format format, ScalePath path) {
  if (tangents && format != Format::kF32) throw std::invalid_argument(std::string("the ") + format_name(format) + " output format has no tangents");
  const cs_skin_params prm = params(joints, instances, stride, tangents, format);
  path = kernel_path(method, path);
  ::cl::Kernel k = kernel(method, layout, format, tangents, path);
  try {
    // The rigid and uniform DLB kernels blend relative weights (abi.h); LBS and the two-phase ones the weights.
    const bool relative = (method == Method::kDlb || method == Method::kDlbPrecomputed) && path != ScalePath::kGeneral;
    set_args(k, relative ? relative_weights_ : weights_, palette, out);
    k.setArg(6, sizeof(prm), &prm);
    const std::size_t chunks = (std::size_t(rest_.vertex_count) + CS_WORK_GROUP_VERTICES - 1) / CS_WORK_GROUP_VERTICES;
    // Instance-major output has rows for the real instances only: with 8 lanes, a block's upper half
    // may hold none of them and is not launched. Vertex-major output keeps the padding lanes.
    const std::size_t items = layout == Layout::kInstanceMajor ? (std::size_t(instances) + lanes_ - 1) / lanes_ : stride / lanes_;
    ::cl::Event ev;
    rt_.queue().enqueueNDRangeKernel(k, ::cl::NullRange, ::cl::NDRange(chunks, items), ::cl::NDRange(1, 1), wait, &ev);
    return ev;
  } catch (const ::cl::Error& e) {
    rt_.fail(e, "enqueueing " + kernel_name(method, path));
  }
}

::cl::Event Skinner::enqueue_implicit_dlb(const ::cl::Buffer& palette, std::uint32_t joints, std::uint32_t instances, std::uint32_t stride,
                                          const ::cl::Buffer& out) {
  const cs_skin_params prm = params(joints, instances, stride, false, Format::kF32);
  if (!implicit_()) {
    ::cl::Program p = rt_.program("skin_implicit", "-DCS_MAXINF=" + std::to_string(rest_.slots));
    try {
      implicit_ = ::cl::Kernel(p, "skin_dlb_implicit");
    } catch (const ::cl::Error& e) {
      rt_.fail(e, "creating kernel skin_dlb_implicit");
    }
  }
  try {
    set_args(implicit_, weights_, palette, out);
    implicit_.setArg(6, prm.vertex_count);
    implicit_.setArg(7, prm.joint_count);
    ::cl::Event ev;
    rt_.queue().enqueueNDRangeKernel(implicit_, ::cl::NullRange, ::cl::NDRange(CS_LANES, rest_.vertex_count, stride / CS_LANES),
                                     ::cl::NDRange(CS_LANES, 1, 1), nullptr, &ev);
    return ev;
  } catch (const ::cl::Error& e) {
    rt_.fail(e, "enqueueing skin_dlb_implicit");
  }
}

std::vector<float> Skinner::skin(Method method, Layout layout, const std::vector<float>& palette, std::uint32_t instances,
                                 std::uint32_t stride, bool tangents, double* kernel_ms, Format format, ScalePath path) {
  const std::size_t pal_bytes = palette.size() * sizeof(float);
  const std::size_t out_bytes = output_floats(layout, instances, stride, tangents, format) * sizeof(float);
  const std::size_t want_pal = std::size_t(palette_components(method, path)) * stride * sizeof(float);
  if (pal_bytes == 0 || pal_bytes % want_pal != 0)
    throw std::invalid_argument("palette has " + std::to_string(palette.size()) + " floats, not a multiple of " +
                                std::to_string(want_pal / sizeof(float)) + " (components x stride)");
  for (std::size_t bytes : {pal_bytes, out_bytes})
    if (bytes > rt_.info().max_alloc_bytes) {
      ClError e("a batch of " + std::to_string(instances) + " instances needs a buffer of " + std::to_string(bytes) + " bytes, but " +
                rt_.info().name + " allows at most " + std::to_string(rt_.info().max_alloc_bytes) +
                " per allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE): CL_INVALID_BUFFER_SIZE; split the batch");
      e.code = CL_INVALID_BUFFER_SIZE;
      throw e;
    }
  std::vector<float> result(out_bytes / sizeof(float));
  try {
    ::cl::Buffer pal(rt_.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, pal_bytes, const_cast<float*>(palette.data()));
    ::cl::Buffer out(rt_.context(), CL_MEM_WRITE_ONLY, out_bytes);
    ::cl::Event ev = enqueue(method, layout, pal, std::uint32_t(pal_bytes / want_pal), instances, stride, out, tangents, nullptr, format, path);
    rt_.queue().enqueueReadBuffer(out, CL_TRUE, 0, out_bytes, result.data());
    if (kernel_ms && rt_.profiling())
      *kernel_ms = double(ev.getProfilingInfo<CL_PROFILING_COMMAND_END>() - ev.getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-6;
  } catch (const ::cl::Error& e) {
    rt_.fail(e, "skinning a batch with " + kernel_name(method, path));
  }
  return result;
}

}  // namespace cs::cl
