#include "app/run.h"

#include "app/workload.h"
#include "asset/gltf_import.h"
#include "asset/synthetic.h"
#include "cl/devices.h"

#include <algorithm>
#include <cstdio>
#include <sstream>

namespace cs::app {

asset::Character load_model(const std::string& model) {
  std::uint32_t v = 0, j = 0, k = 0;
  if (asset::parse_synthetic(model, &v, &j, &k)) return asset::make_synthetic(v, j, k);
  return asset::load_gltf(model);
}

int add_instances(crowdskin::Service& svc, int ch, const std::vector<InstanceSpec>& specs) {
  int first = -1;
  for (const auto& s : specs) {
    crowdskin::InstanceDesc d;
    d.character = ch;
    d.clip = s.clip;
    d.time_offset = s.time_offset;
    d.speed = s.speed;
    d.loop = s.wrap == anim::Wrap::kLoop;
    d.root = s.root;
    d.proportions = s.proportion;
    const int id = svc.add_instance(d);
    if (first < 0) first = id;
  }
  return first;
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
  const asset::Character c = load_model(opt.model);
  RunResult res;
  res.model = opt.model;
  res.vertices = std::uint32_t(c.mesh.vertex_count());
  res.joints = std::uint32_t(c.joints.size());
  res.instances = opt.instances;
  res.frames = opt.frames;
  res.format = opt.format;
  double lbs_kernel = 0;
  if (opt.roofline) {
    const auto several = split_devices(opt.device);
    cl::Runtime probe_rt(several.empty() ? opt.device : several.front());
    res.roofline = cl::measure_roofline(probe_rt, std::size_t(256) << 20, 3);
  }
  for (cl::Method m : opt.methods) {
    crowdskin::ServiceOptions so;
    so.device = opt.device;
    so.devices = split_devices(opt.device);
    so.memory_cap = opt.memory_cap;
    so.layout = opt.layout;
    so.format = opt.format;
    so.max_batch = opt.max_batch;
    crowdskin::Service svc(so);
    res.device = svc.device().name;
    const int ch = svc.add_character(c);
    add_instances(svc, ch, varied_instances(c, opt.instances, opt.seed, true, m == cl::Method::kDlbScale));
    svc.skin(m);  // warm-up: builds (or loads) the kernels, touches the buffers
    svc.finish();
    std::vector<double> wall, kernel, pose, overlap;
    double sum_wall = 0, sum_kernel = 0;
    RunReport r;
    r.method = m;
    for (std::uint32_t f = 0; f < opt.frames; ++f) {
      svc.set_time(f / opt.fps);
      svc.skin(m);
      const auto st = svc.finish();
      wall.push_back(st.wall_ms);
      kernel.push_back(st.kernel_ms);
      pose.push_back(st.pose_ms);
      overlap.push_back(std::max(0.0, st.pose_ms + st.kernel_ms - st.wall_ms));
      sum_wall += st.wall_ms;
      sum_kernel += st.kernel_ms;
      r.batches = st.batches;
      if (opt.progress)
        std::fprintf(stderr, "\r%-16s frame %u/%u  %.1f ms/frame   ", cl::method_name(m), f + 1, opt.frames, st.wall_ms);
    }
    if (opt.progress) std::fprintf(stderr, "\n");
    const double verts = double(res.vertices) * opt.instances * opt.frames;
    r.kernel_vps = sum_kernel > 0 ? verts / (sum_kernel * 1e-3) : 0;
    r.end_to_end_vps = sum_wall > 0 ? verts / (sum_wall * 1e-3) : 0;
    r.ms_per_frame = median(wall);
    r.kernel_ms_per_frame = median(kernel);
    r.pose_ms_per_frame = median(pose);
    r.kernel_ms_total = sum_kernel;
    r.overlap_ms_per_frame = median(overlap);
    r.devices = svc.device_shares();
    if (res.roofline.flops_per_s > 0) {
      const double bytes = 4.0 * svc.stream_floats();
      r.roofline_vps = cl::roofline_vertices_per_s(res.roofline, bytes, cl::flops_per_vertex(int(m)));
      r.fraction_of_roofline = r.kernel_vps / r.roofline_vps;
    }
    if (m == cl::Method::kLbs) lbs_kernel = sum_kernel;
    res.reports.push_back(r);
  }
  for (auto& r : res.reports) r.ratio_to_lbs = lbs_kernel > 0 ? r.kernel_ms_total / lbs_kernel : 0;
  return res;
}

std::string run_json(const RunResult& r) {
  std::ostringstream o;
  o.precision(6);
  o << "{\"device\": \"" << cl::json_escape(r.device) << "\", \"workload\": {\"model\": \"" << cl::json_escape(r.model)
    << "\", \"vertices\": " << r.vertices << ", \"joints\": " << r.joints << ", \"instances\": " << r.instances
    << ", \"frames\": " << r.frames << ", \"vertex_format\": \"" << cl::format_name(r.format) << "\"}, \"roofline\": {\"write_bytes_per_s\": " << r.roofline.write_bytes_per_s
    << ", \"write_nt_bytes_per_s\": " << r.roofline.write_nt_bytes_per_s
    << ", \"write_nt_lanes_bytes_per_s\": " << r.roofline.write_nt_lanes_bytes_per_s << ", \"flops_per_s\": " << r.roofline.flops_per_s
    << "}, \"methods\": [";
  for (std::size_t k = 0; k < r.reports.size(); ++k) {
    const auto& m = r.reports[k];
    o << (k ? ", " : "") << "{\"method\": \"" << cl::method_name(m.method) << "\", \"kernel_vertices_per_s\": " << m.kernel_vps
      << ", \"end_to_end_vertices_per_s\": " << m.end_to_end_vps << ", \"ms_per_frame\": " << m.ms_per_frame
      << ", \"kernel_ms_per_frame\": " << m.kernel_ms_per_frame << ", \"pose_ms_per_frame\": " << m.pose_ms_per_frame
      << ", \"overlap_ms_per_frame\": " << m.overlap_ms_per_frame << ", \"time_ratio_to_lbs\": " << m.ratio_to_lbs
      << ", \"roofline_vertices_per_s\": " << m.roofline_vps << ", \"fraction_of_roofline\": " << m.fraction_of_roofline << ", \"batches\": " << m.batches << ", \"devices\": [";
    for (std::size_t d = 0; d < m.devices.size(); ++d)
      o << (d ? ", " : "") << "{\"name\": \"" << cl::json_escape(m.devices[d].name) << "\", \"instances\": " << m.devices[d].instances
        << ", \"vertices_per_s\": " << m.devices[d].vertices_per_s << "}";
    o << "]}";
  }
  o << "]}\n";
  return o.str();
}

std::string run_table(const RunResult& r) {
  std::ostringstream o;
  char line[256];
  o << "device " << r.device << "\nworkload " << r.model << ": " << r.vertices << " vertices, " << r.joints << " joints, " << r.instances
    << " instances, " << r.frames << " frames (medians per frame)\n";
  if (r.roofline.flops_per_s > 0) {
    std::snprintf(line, sizeof line,
                  "roofline probes: write %.1f GB/s (non-temporal %.1f GB/s; in the instance-major pattern of 16 streams %.1f GB/s), "
                  "FMA %.0f GFLOP/s\n",
                  r.roofline.write_bytes_per_s / 1e9, r.roofline.write_nt_bytes_per_s / 1e9, r.roofline.write_nt_lanes_bytes_per_s / 1e9,
                  r.roofline.flops_per_s / 1e9);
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
    std::snprintf(line, sizeof line, "%-16s %14.1f %14.1f %10.2f %10.2f %10.2f %10.2f %9s %9s\n", cl::method_name(m.method), m.kernel_vps / 1e6,
                  m.end_to_end_vps / 1e6, m.ms_per_frame, m.kernel_ms_per_frame, m.pose_ms_per_frame, m.overlap_ms_per_frame, ratio, roof);
    o << line;
    if (m.devices.size() > 1)
      for (const auto& d : m.devices) {
        std::snprintf(line, sizeof line, "    %-40s %6zu instances  %8.1f Mv/s\n", d.name.c_str(), d.instances, d.vertices_per_s / 1e6);
        o << line;
      }
  }
  return o.str();
}

}  // namespace cs::app
