#include "app/run.h"

#include "anim/crowd.h"
#include "asset/gltf_import.h"
#include "asset/synthetic.h"
#include "cl/devices.h"
#include "cl/runtime.h"
#include "io/bytes.h"
#include "io/json.h"
#include "skin/variants.h"

#include <algorithm>
#include <cstdio>
#include <memory>
#include <sstream>

namespace cs::app {


crowdskin::InstanceDesc desc_of(int ch, const anim::InstanceSpec& s) {
  crowdskin::InstanceDesc d;
  d.character = ch;
  d.clip = s.clip;
  d.time_offset = s.time_offset;
  d.speed = s.speed;
  d.loop = s.wrap == asset::Wrap::kLoop;
  d.root = crowdskin::Mat4::from(s.root);
  d.proportions = crowdskin::to_mat3s(s.proportion);
  return d;
}

int add_instances(crowdskin::Service& svc, int ch, const std::vector<anim::InstanceSpec>& specs) {
  int first = -1;
  for (const auto& s : specs) {
    const int id = svc.add_instance(desc_of(ch, s));
    if (first < 0) first = id;
  }
  return first;
}

std::uint32_t group_size(crowdskin::Service& svc, int ch, std::uint32_t instances, bool require) {
  svc.skin();  // plans the buffers without instances: the rest meshes
  svc.finish();
  const std::uint64_t base = svc.memory_used(), limit = svc.memory_limit(), per = svc.instance_bytes(ch);
  // Batches round their palettes up to whole tiles of 16 lanes: room is kept for that.
  const std::uint64_t spare = std::min<std::uint64_t>(2 * CS_LANES * per, limit / 16);
  if (base + std::uint64_t(instances) * per + spare <= limit) return instances;
  const std::uint64_t fit = limit > base + spare ? (limit - base - spare) / per / CS_LANES * CS_LANES : 0;
  if (fit < CS_LANES && !require) return 0;
  if (fit < CS_LANES)
    throw crowdskin::MemoryLimitError("the memory limit " + io::format_bytes(limit) + " does not hold " + std::to_string(CS_LANES) +
                                          " instances of the character: they need " + io::format_bytes(base + spare + CS_LANES * per) +
                                          " (its rest mesh " + io::format_bytes(base) + ", " + io::format_bytes(per) + " per instance)",
                                      base + spare + CS_LANES * per, limit);
  return std::uint32_t(std::min<std::uint64_t>(fit, instances));
}

GroupedCrowd::GroupedCrowd(crowdskin::Service& svc, int ch, std::vector<anim::InstanceSpec> specs, std::uint32_t size, bool hide_spare)
    : svc_(svc), ch_(ch), specs_(std::move(specs)), size_(std::max<std::uint32_t>(1, std::min<std::uint32_t>(size, std::uint32_t(specs_.size())))),
      hide_spare_(hide_spare) {
  first_ = add_instances(svc, ch, std::vector<anim::InstanceSpec>(specs_.begin(), specs_.begin() + size_));
}

std::uint32_t GroupedCrowd::assign(std::uint32_t g) {
  const std::uint32_t begin = g * size_, n = count(g);
  if (g != current_)
    for (std::uint32_t k = 0; k < size_; ++k) {
      if (k < n || !hide_spare_) svc_.set_instance(id(k), desc_of(ch_, specs_[begin + std::min(k, n - 1)]));
      if (hide_spare_) svc_.set_visible(id(k), k < n);
    }
  current_ = g;
  return begin;
}

std::vector<std::string> split_devices(const std::string& sel) {
  std::vector<std::string> out;
  if (sel.find(',') == std::string::npos) return out;
  std::size_t start = 0;
  for (;;) {
    const auto comma = sel.find(',', start);
    const std::string part = sel.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (part.empty()) throw std::invalid_argument("--device '" + sel + "': an empty selector between commas");
    out.push_back(part);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

namespace {
double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
}  // namespace

RunResult run_crowd(const RunOptions& opt) {
  asset::LoadOptions lo;
  lo.access = opt.access;
  const asset::Character c = asset::load_model(opt.model, lo);
  RunResult res;
  res.model = opt.model;
  res.vertices = std::uint32_t(c.mesh.vertex_count());
  res.joints = std::uint32_t(c.joints.size());
  res.instances = opt.instances;
  res.frames = opt.frames;
  res.format = opt.format;
  const auto several = split_devices(opt.device);
  if (opt.roofline) {
    cl::Runtime probe_rt(several.empty() ? opt.device : several.front());
    res.roofline = cl::measure_roofline(probe_rt, std::size_t(256) << 20, 5);
  }
  // The Services below live side by side, so they share the memory one Service would take, in equal
  // parts: the given cap, or (per device) the default share of its global memory.
  const std::size_t n = std::max<std::size_t>(1, opt.methods.size());
  std::uint32_t max_batch = 0;
  if (opt.max_batch) {
    max_batch = *opt.max_batch;
  } else {
    for (const std::string& sel : several.empty() ? std::vector<std::string>{opt.device} : several)
      if (cl::select_device(sel).type != "CPU") max_batch = 256;
  }
  res.max_batch = max_batch;
  // One Service per method, all built first; then every frame skins with each method in turn, so
  // that the machine's swings hit all methods of a frame alike and the ratio to LBS can be taken per
  // frame (the median of the per-frame ratios), as BM_DlbLbsRatio pairs its launches.
  struct PerMethod {
    skin::Method m;
    std::unique_ptr<crowdskin::Service> svc;
    std::unique_ptr<GroupedCrowd> crowd;
    std::vector<double> wall, kernel, pose, overlap;
    double sum_wall{0}, sum_kernel{0};
    std::uint32_t batches{0};
  };
  std::vector<PerMethod> runs;
  for (skin::Method m : opt.methods) {
    crowdskin::ServiceOptions so;
    so.device = opt.device;
    so.devices = several;
    so.memory_cap = opt.memory_cap / n;
    so.memory_share /= double(n);
    so.layout = opt.layout;
    so.format = opt.format;
    so.max_batch = max_batch;
    PerMethod pm;
    pm.m = m;
    pm.svc = std::make_unique<crowdskin::Service>(so);
    res.device = pm.svc->device().name;
    const int ch = crowdskin::add_character(*pm.svc, c);
    pm.svc->set_method(ch, m);
    pm.crowd = std::make_unique<GroupedCrowd>(*pm.svc, ch, anim::varied_instances(c, opt.instances, opt.seed, true, m == skin::Method::kDlbScale),
                                              group_size(*pm.svc, ch, opt.instances),
                                              opt.layout == skin::Layout::kInstanceMajor);
    pm.svc->skin(m);  // warm-up: builds (or loads) the kernels, touches the buffers
    pm.svc->finish();
    runs.push_back(std::move(pm));
  }
  Progress progress(opt.progress, "run", "frames", opt.frames);
  for (std::uint32_t f = 0; f < opt.frames; ++f) {
    for (PerMethod& pm : runs) {
      pm.svc->set_time(f / opt.fps);
      crowdskin::FrameStats st;
      for (std::uint32_t g = 0; g < pm.crowd->groups(); ++g) {  // one group unless the crowd does not fit
        pm.crowd->assign(g);
        pm.svc->skin(pm.m);
        const auto gs = pm.svc->finish();
        st.wall_ms += gs.wall_ms;
        st.kernel_ms += gs.kernel_ms;
        st.pose_ms += gs.pose_ms;
        st.batches += gs.batches;
      }
      pm.wall.push_back(st.wall_ms);
      pm.kernel.push_back(st.kernel_ms);
      pm.pose.push_back(st.pose_ms);
      pm.overlap.push_back(std::max(0.0, st.pose_ms + st.kernel_ms - st.wall_ms));
      pm.sum_wall += st.wall_ms;
      pm.sum_kernel += st.kernel_ms;
      pm.batches = st.batches;
    }
    progress.update(f + 1, 0, 0);
  }
  progress.finish(opt.frames, 0, 0);
  const PerMethod* lbs = nullptr;
  for (const PerMethod& pm : runs)
    if (pm.m == skin::Method::kLbs) lbs = &pm;
  for (const PerMethod& pm : runs) {
    RunReport r;
    r.method = pm.m;
    r.batches = pm.batches;
    r.groups = pm.crowd->groups();
    const double verts = double(res.vertices) * opt.instances * opt.frames;
    r.kernel_vps = pm.sum_kernel > 0 ? verts / (pm.sum_kernel * 1e-3) : 0;
    r.end_to_end_vps = pm.sum_wall > 0 ? verts / (pm.sum_wall * 1e-3) : 0;
    r.ms_per_frame = median(pm.wall);
    r.kernel_ms_per_frame = median(pm.kernel);
    r.pose_ms_per_frame = median(pm.pose);
    r.overlap_ms_per_frame = median(pm.overlap);
    r.devices = pm.svc->device_shares();
    r.scale = pm.svc->scale_paths().at(0);
    if (res.roofline.flops_per_s > 0) {
      const double bytes = 4.0 * pm.svc->stream_floats();
      r.roofline_vps = cl::roofline_vertices_per_s(res.roofline, bytes, skin::flops_per_vertex(pm.m, r.scale.path));
      r.fraction_of_roofline = r.kernel_vps / r.roofline_vps;
    }
    if (lbs) {
      std::vector<double> ratio;
      for (std::size_t f = 0; f < pm.kernel.size(); ++f)
        if (lbs->kernel[f] > 0) ratio.push_back(pm.kernel[f] / lbs->kernel[f]);
      r.ratio_to_lbs = median(ratio);
    }
    res.reports.push_back(r);
  }
  return res;
}

std::string run_json(const RunResult& r) {
  std::ostringstream o;
  o.precision(6);
  o << "{\"schema_version\": " << io::kJsonSchemaVersion << ", \"device\": \"" << io::json_escape(r.device) << "\", \"workload\": {\"model\": \"" << io::json_escape(r.model)
    << "\", \"vertices\": " << r.vertices << ", \"joints\": " << r.joints << ", \"instances\": " << r.instances
    << ", \"frames\": " << r.frames << ", \"vertex_format\": \"" << skin::format_name(r.format) << "\", \"max_batch\": " << r.max_batch
    << "}, \"roofline\": {\"write_bytes_per_s\": " << r.roofline.write_bytes_per_s
    << ", \"write_nt_bytes_per_s\": " << r.roofline.write_nt_bytes_per_s
    << ", \"write_nt_lanes_bytes_per_s\": " << r.roofline.write_nt_lanes_bytes_per_s
    << ", \"write_nt_lanes_even_bytes_per_s\": " << r.roofline.write_nt_lanes_even_bytes_per_s << ", \"flops_per_s\": " << r.roofline.flops_per_s
    << ", \"fma_chains\": " << r.roofline.fma_chains << "}, \"methods\": {";
  for (std::size_t k = 0; k < r.reports.size(); ++k) {
    const auto& m = r.reports[k];
    o << (k ? ", " : "") << "\"" << skin::method_name(m.method) << "\": {\"kernel_vertices_per_s\": " << m.kernel_vps
      << ", \"end_to_end_vertices_per_s\": " << m.end_to_end_vps << ", \"ms_per_frame\": " << m.ms_per_frame
      << ", \"kernel_ms_per_frame\": " << m.kernel_ms_per_frame << ", \"pose_ms_per_frame\": " << m.pose_ms_per_frame
      << ", \"overlap_ms_per_frame\": " << m.overlap_ms_per_frame << ", \"time_ratio_to_lbs\": " << m.ratio_to_lbs
      << ", \"roofline_vertices_per_s\": " << m.roofline_vps << ", \"fraction_of_roofline\": " << m.fraction_of_roofline << ", \"batches\": " << m.batches << ", \"groups\": " << m.groups
      << ", \"scale_path\": \"" << skin::scale_path_name(m.scale.path) << "\", \"scale_path_reason\": \"" << io::json_escape(m.scale.reason)
      << "\", \"singular_joint\": \"" << io::json_escape(m.scale.singular_joint) << "\", \"devices\": [";
    for (std::size_t d = 0; d < m.devices.size(); ++d)
      o << (d ? ", " : "") << "{\"name\": \"" << io::json_escape(m.devices[d].name) << "\", \"instances\": " << m.devices[d].instances
        << ", \"vertices_per_s\": " << m.devices[d].vertices_per_s << "}";
    o << "]}";
  }
  o << "}}\n";
  return o.str();
}

std::string run_table(const RunResult& r) {
  std::ostringstream o;
  char line[256];
  o << "device " << r.device << "\nworkload " << r.model << ": " << r.vertices << " vertices, " << r.joints << " joints, " << r.instances
    << " instances, " << r.frames << " frames (medians per frame), "
    << (r.max_batch ? "batches of up to " + std::to_string(r.max_batch) + " instances" : std::string("batches as large as memory allows"))
    << "\n";
  if (r.roofline.flops_per_s > 0) {
    std::snprintf(line, sizeof line,
                  "roofline probes: write %.1f GB/s (non-temporal %.1f GB/s; in the instance-major pattern of 16 streams %.1f GB/s, "
                  "%.1f GB/s an even number of lines apart), FMA %.0f GFLOP/s (%d chains)\n",
                  r.roofline.write_bytes_per_s / 1e9, r.roofline.write_nt_bytes_per_s / 1e9, r.roofline.write_nt_lanes_bytes_per_s / 1e9,
                  r.roofline.write_nt_lanes_even_bytes_per_s / 1e9, r.roofline.flops_per_s / 1e9, r.roofline.fma_chains);
    o << line;
  }
  std::snprintf(line, sizeof line, "%-16s %14s %14s %10s %10s %10s %10s %9s %9s\n", "method", "kernel Mv/s", "end-to-end Mv/s", "ms/frame",
                "kernel ms", "pose ms", "overlap ms", "vs LBS", "roofline");
  o << line;
  for (const auto& m : r.reports) {
    char ratio[32] = "n/a";
    if (m.ratio_to_lbs > 0) std::snprintf(ratio, sizeof ratio, "%.3f", m.ratio_to_lbs);
    char roof[32] = "n/a";
    if (m.roofline_vps > 0) std::snprintf(roof, sizeof roof, "%.0f%%", 100 * m.fraction_of_roofline);
    std::snprintf(line, sizeof line, "%-16s %14.1f %14.1f %10.2f %10.2f %10.2f %10.2f %9s %9s\n", skin::method_name(m.method), m.kernel_vps / 1e6,
                  m.end_to_end_vps / 1e6, m.ms_per_frame, m.kernel_ms_per_frame, m.pose_ms_per_frame, m.overlap_ms_per_frame, ratio, roof);
    o << line;
    if (m.method != skin::Method::kLbs && (m.scale.path != skin::ScalePath::kRigid || !m.scale.singular_joint.empty()))
      o << "    scale path " << skin::scale_path_name(m.scale.path) << ": " << m.scale.reason
        << (m.scale.singular_joint.empty() ? "" : "; singular (zero scale) joint '" + m.scale.singular_joint + "'") << "\n";
    if (m.groups > 1)
      o << "    the crowd does not fit the memory limit: skinned in " << m.groups << " groups per frame\n";
    if (m.devices.size() > 1)
      for (const auto& d : m.devices) {
        std::snprintf(line, sizeof line, "    %-40s %6zu instances  %8.1f Mv/s\n", d.name.c_str(), d.instances, d.vertices_per_s / 1e6);
        o << line;
      }
  }
  return o.str();
}

}  // namespace cs::app
