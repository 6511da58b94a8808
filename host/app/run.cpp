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


int add_instances(crowdskin::Service& svc, int ch, std::vector<crowdskin::InstanceDesc> descs) {
  int first = -1;
  for (auto& d : descs) {
    d.character = ch;
    const int id = svc.add_instance(d);
    if (first < 0) first = id;
  }
  return first;
}

std::vector<std::uint32_t> group_sizes(crowdskin::Service& svc, const std::vector<int>& chs, const std::vector<std::uint32_t>& instances,
                                       bool require) {
  try {
    return svc.group_sizes(chs, instances);
  } catch (const crowdskin::MemoryLimitError&) {
    if (require) throw;
    return std::vector<std::uint32_t>(chs.size(), 0);
  }
}

GroupedCrowd::GroupedCrowd(crowdskin::Service& svc, int ch, std::vector<crowdskin::InstanceDesc> descs, std::uint32_t size, bool hide_spare)
    : svc_(svc), ch_(ch), specs_(std::move(descs)), size_(std::max<std::uint32_t>(1, std::min<std::uint32_t>(size, std::uint32_t(specs_.size())))),
      hide_spare_(hide_spare) {
  for (auto& d : specs_) d.character = ch;
  first_ = add_instances(svc, ch, std::vector<crowdskin::InstanceDesc>(specs_.begin(), specs_.begin() + size_));
}

std::uint32_t GroupedCrowd::assign(std::uint32_t g) {
  if (g >= groups() && !hide_spare_) return current_ * size_;
  const std::uint32_t begin = g * size_, n = count(g);
  if (g != current_)
    for (std::uint32_t k = 0; k < size_; ++k) {
      if (k < n || !hide_spare_) svc_.set_instance(id(k), specs_[begin + std::min(k, n - 1)]);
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

namespace {
// The run's characters, loaded, with their share of the instances.
struct Cast {
  std::vector<asset::Character> chars;
  std::vector<std::uint32_t> counts;
};
Cast load_cast(const RunOptions& opt, RunResult& res) {
  if (opt.models.empty()) throw std::invalid_argument("run: no model");
  if (opt.instances < opt.models.size())
    throw std::invalid_argument("run: " + std::to_string(opt.instances) + " instances for " + std::to_string(opt.models.size()) +
                                " models: give each at least one (--instances)");
  asset::LoadOptions lo;
  lo.access = opt.access;
  Cast cast;
  for (std::size_t k = 0; k < opt.models.size(); ++k) {
    cast.chars.push_back(asset::load_model(opt.models[k], lo));  // asset::LoadError names the file
    const std::uint32_t n = opt.instances / std::uint32_t(opt.models.size()) + (k < opt.instances % opt.models.size() ? 1 : 0);
    cast.counts.push_back(n);
    const auto& c = cast.chars.back();
    res.characters.push_back({opt.models[k], std::uint32_t(c.mesh.vertex_count()), std::uint32_t(c.joints.size()), n, {}});
    res.vertices_per_frame += std::uint64_t(n) * c.mesh.vertex_count();
    res.joints = std::max(res.joints, std::uint32_t(c.joints.size()));
    res.model += (k ? ", " : "") + opt.models[k];
  }
  res.vertices = std::uint32_t(std::lround(double(res.vertices_per_frame) / opt.instances));
  return cast;
}

// One Service per method with the whole cast, its crowds (one per character) and the frames' figures.
struct PerMethod {
  skin::Method m;
  std::unique_ptr<crowdskin::Service> svc;
  std::vector<std::unique_ptr<GroupedCrowd>> crowds;
  std::vector<double> wall, kernel, pose, overlap;
  double sum_wall{0}, sum_kernel{0};
  std::uint32_t batches{0}, groups{1};
  // One frame at time t: every group of every character (one group unless the crowd does not fit).
  void frame(double t) {
    svc->set_time(t);
    crowdskin::FrameStats st;
    for (std::uint32_t g = 0; g < groups; ++g) {
      for (auto& c : crowds) c->assign(g);
      svc->skin(m);
      const auto gs = svc->finish();
      st.wall_ms += gs.wall_ms;
      st.kernel_ms += gs.kernel_ms;
      st.pose_ms += gs.pose_ms;
      st.batches += gs.batches;
    }
    wall.push_back(st.wall_ms);
    kernel.push_back(st.kernel_ms);
    pose.push_back(st.pose_ms);
    overlap.push_back(std::max(0.0, st.pose_ms + st.kernel_ms - st.wall_ms));
    sum_wall += st.wall_ms;
    sum_kernel += st.kernel_ms;
    batches = std::uint32_t(st.batches);
  }
};

PerMethod make_method(skin::Method m, const RunOptions& opt, const Cast& cast, const crowdskin::ServiceOptions& so) {
  PerMethod pm;
  pm.m = m;
  pm.svc = std::make_unique<crowdskin::Service>(so);
  std::vector<int> ids;
  for (const auto& c : cast.chars) {
    ids.push_back(crowdskin::add_character(*pm.svc, c));
    pm.svc->set_method(ids.back(), m);
  }
  const auto sizes = group_sizes(*pm.svc, ids, cast.counts);
  for (std::size_t k = 0; k < ids.size(); ++k) {
    auto specs = anim::varied_descs(cast.chars[k], ids[k], cast.counts[k], opt.seed + k, true, m == skin::Method::kDlbScale);
    pm.crowds.push_back(std::make_unique<GroupedCrowd>(*pm.svc, ids[k], std::move(specs), sizes[k], opt.layout == skin::Layout::kInstanceMajor));
    pm.groups = std::max(pm.groups, pm.crowds.back()->groups());
  }
  pm.svc->skin(m);  // warm-up: builds (or loads) the kernels, touches the buffers
  pm.svc->finish();
  return pm;
}

RunReport report_of(const PerMethod& pm, const PerMethod* lbs, const RunResult& res, std::uint32_t frames) {
  RunReport r;
  r.method = pm.m;
  r.batches = pm.batches;
  r.groups = pm.groups;
  const double verts = double(res.vertices_per_frame) * frames;
  r.kernel_vps = pm.sum_kernel > 0 ? verts / (pm.sum_kernel * 1e-3) : 0;
  r.end_to_end_vps = pm.sum_wall > 0 ? verts / (pm.sum_wall * 1e-3) : 0;
  r.ms_per_frame = median(pm.wall);
  r.kernel_ms_per_frame = median(pm.kernel);
  r.pose_ms_per_frame = median(pm.pose);
  r.overlap_ms_per_frame = median(pm.overlap);
  r.devices = pm.svc->device_shares();
  const auto paths = pm.svc->scale_paths();
  r.scale = paths.at(0);
  for (const auto& p : paths)  // the crowd's most general path (the roofline's arithmetic)
    if (p.path > r.scale.path) r.scale = p;
  if (res.roofline.flops_per_s > 0) {
    r.roofline_vps = cl::roofline_vertices_per_s(res.roofline, 4.0 * pm.svc->stream_floats(), skin::flops_per_vertex(pm.m, r.scale.path));
    r.fraction_of_roofline = r.kernel_vps / r.roofline_vps;
  }
  if (lbs) {
    std::vector<double> ratio;
    for (std::size_t f = 0; f < pm.kernel.size(); ++f)
      if (lbs->kernel[f] > 0) ratio.push_back(pm.kernel[f] / lbs->kernel[f]);
    r.ratio_to_lbs = median(ratio);
  }
  return r;
}
}  // namespace

RunResult run_crowd(const RunOptions& opt) {
  RunResult res;
  const Cast cast = load_cast(opt, res);
  res.instances = opt.instances;
  res.frames = opt.frames;
  res.format = opt.format;
  const auto several = split_devices(opt.device);
  if (opt.roofline) {
    cl::Runtime probe_rt(several.empty() ? opt.device : several.front());
    res.roofline = cl::measure_roofline(probe_rt, std::size_t(256) << 20, 5);
  }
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
  // frame (the median of the per-frame ratios), as BM_DlbLbsRatio pairs its launches. The Services
  // live side by side, so they share the memory one Service would take, in equal parts.
  const std::size_t n = std::max<std::size_t>(1, opt.methods.size());
  crowdskin::ServiceOptions so;
  so.device = opt.device;
  so.devices = several;
  so.memory_cap = opt.memory_cap / n;
  so.memory_share /= double(n);
  so.layout = opt.layout;
  so.format = opt.format;
  so.max_batch = max_batch;
  std::vector<PerMethod> runs;
  for (skin::Method m : opt.methods) {
    runs.push_back(make_method(m, opt, cast, so));
    res.device = runs.back().svc->device().name;
  }
  Progress progress(opt.progress, "run", "frames", opt.frames);
  for (std::uint32_t f = 0; f < opt.frames; ++f) {
    for (PerMethod& pm : runs) pm.frame(f / opt.fps);
    progress.update(f + 1, 0, 0);
  }
  progress.finish(opt.frames, 0, 0);
  const PerMethod* lbs = nullptr;
  for (const PerMethod& pm : runs)
    if (pm.m == skin::Method::kLbs) lbs = &pm;
  for (const PerMethod& pm : runs) {
    res.reports.push_back(report_of(pm, lbs, res, opt.frames));
    const auto paths = pm.svc->scale_paths();
    for (std::size_t k = 0; k < res.characters.size(); ++k) res.characters[k].scale.push_back(paths.at(k));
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
  o << "}, \"characters\": [";
  for (std::size_t k = 0; k < r.characters.size(); ++k) {
    const auto& c = r.characters[k];
    o << (k ? ", " : "") << "{\"model\": \"" << io::json_escape(c.model) << "\", \"vertices\": " << c.vertices << ", \"joints\": " << c.joints
      << ", \"instances\": " << c.instances << ", \"vertices_per_frame\": " << std::uint64_t(c.vertices) * c.instances
      << ", \"share_of_vertices\": " << double(c.vertices) * c.instances / double(std::max<std::uint64_t>(1, r.vertices_per_frame))
      << ", \"scale_paths\": {";
    for (std::size_t m = 0; m < c.scale.size() && m < r.reports.size(); ++m)
      o << (m ? ", " : "") << "\"" << skin::method_name(r.reports[m].method) << "\": \"" << skin::scale_path_name(c.scale[m].path) << "\"";
    o << "}}";
  }
  o << "]}\n";
  return o.str();
}

std::string run_table(const RunResult& r) {
  std::ostringstream o;
  char line[256];
  o << "device " << r.device << "\nworkload " << r.model << ": " << r.vertices << (r.characters.size() > 1 ? " vertices per instance on average, " : " vertices, ")
    << r.joints << (r.characters.size() > 1 ? " joints at most, " : " joints, ") << r.instances
    << " instances, " << r.frames << " frames (medians per frame), "
    << (r.max_batch ? "batches of up to " + std::to_string(r.max_batch) + " instances" : std::string("batches as large as memory allows"))
    << "\n";
  if (r.characters.size() > 1) {  // one crowd of several characters: each one's part (the launches skin them together)
    for (const auto& c : r.characters) {
      std::snprintf(line, sizeof line, "  %-40s %7u vertices %4u joints %7u instances  %5.1f%% of the vertices\n", c.model.c_str(), c.vertices,
                    c.joints, c.instances, 100.0 * double(c.vertices) * c.instances / double(std::max<std::uint64_t>(1, r.vertices_per_frame)));
      o << line;
    }
  }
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
