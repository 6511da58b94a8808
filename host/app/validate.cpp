#include "app/validate.h"

#include "anim/pose.h"
#include "cl/devices.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"

#include <cmath>
#include <cstdio>
#include <sstream>

namespace cs::app {

Tolerance tolerance_for(cl::Method m, cl::Format f) {
  Tolerance t;
  if (m == cl::Method::kDlbScale) t.position_rel = 2e-5;  // two blends chained
  if (f == cl::Format::kOct16) t.normal_deg = 0.02;      // snorm16 octahedral quantisation (about 0.005 deg)
  // Half rounding: at most 2^-11 of each coordinate, so sqrt(3) 2^-11 = 8.5e-4 of the largest one
  // for the vector; validate's instances are in model space, where no coordinate exceeds the
  // diagonal (a crowd placed far from the origin loses more: see README).
  if (f == cl::Format::kF16) t.position_rel = 1e-3;
  return t;
}

namespace {

double diagonal(const ref::Mesh& m) {
  glm::dvec3 lo(1e300), hi(-1e300);
  for (const auto& p : m.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  return std::max(glm::length(hi - lo), 1e-12);
}

}  // namespace

std::vector<MethodReport> validate(cl::Runtime& rt, const asset::Character& c, const ValidateOptions& opt) {
  const ref::Mesh mesh = ref::to_ref_mesh(c);
  cl::Skinner sk(rt, cl::pack_rest(c));
  const double diag = diagonal(mesh);
  // The kernels run on the palettes the Service builds (its bind paths: rigid dual quaternions for
  // DLB, the locals for two-phase); the reference skins the model-matrix palettes, a separate path,
  // so the report covers the Service's pose evaluation as well as the kernels.
  const anim::TwoPhaseBind bind = anim::two_phase_bind(c);
  std::vector<MethodReport> out;
  for (cl::Method m : opt.methods) {
    MethodReport r;
    r.method = m;
    r.tolerance = tolerance_for(m, opt.format);
    const auto specs = varied_instances(c, opt.instances, opt.seed, true, m == cl::Method::kDlbScale);
    const std::uint32_t stride = cl::palette_stride(opt.instances);
    const std::uint32_t S = sk.stream_floats(false, opt.format), V = sk.vertex_count();
    double sum = 0;
    for (std::uint32_t f = 0; f < opt.frames; ++f) {
      const double t = f / opt.fps;
      std::vector<cl::InstancePalette> pal;
      for (const auto& s : specs) pal.push_back(instance_palette(c, s, t, m, &bind));
      const auto path = cl::batch_path(m, pal);
      const auto res = sk.skin(m, opt.layout, cl::pack_palettes(m, pal, stride, path), opt.instances, stride, false, nullptr, opt.format, path);
      for (std::uint32_t i = 0; i < opt.instances; ++i) {
        const auto want = reference_skin(m, mesh, instance_palette(c, specs[i], t, m));
        for (std::uint32_t v = 0; v < V; ++v) {
          float words[CS_STREAM_FLOATS_TANGENTS];
          for (std::uint32_t k = 0; k < S; ++k) words[k] = res[cl::output_index(opt.layout, i, v, k, V, S)];
          const auto d = cl::decode_vertex(opt.format, words);
          const glm::dvec3 p(d.position), n(d.normal);
          const bool finite = std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z) && std::isfinite(n.x) && std::isfinite(n.y) &&
                              std::isfinite(n.z);
          if (!finite) {
            ++r.non_finite;
            continue;
          }
          const double e = glm::length(p - want.positions[v]);
          r.max_abs = std::max(r.max_abs, e);
          sum += e;
          const double ang = glm::degrees(std::atan2(glm::length(glm::cross(n, want.normals[v])), glm::dot(n, want.normals[v])));
          r.max_normal_deg = std::max(r.max_normal_deg, ang);
          ++r.vertices_checked;
        }
      }
    }
    r.mean_abs = r.vertices_checked ? sum / double(r.vertices_checked) : 0.0;
    r.max_rel = r.max_abs / diag;
    out.push_back(r);
  }
  return out;
}

std::string validate_json(const cl::Runtime& rt, const std::string& model, const ValidateOptions& opt,
                          const std::vector<MethodReport>& reports) {
  std::ostringstream o;
  o.precision(9);
  o << "{\"device\": \"" << cl::json_escape(rt.info().name) << "\", \"platform\": \"" << cl::json_escape(rt.info().platform_name)
    << "\", \"model\": \"" << cl::json_escape(model) << "\", \"instances\": " << opt.instances << ", \"frames\": " << opt.frames
    << ", \"layout\": \"" << cl::layout_name(opt.layout) << "\", \"format\": \"" << cl::format_name(opt.format)
    << "\", \"methods\": {";
  bool all = true;
  for (std::size_t k = 0; k < reports.size(); ++k) {
    const auto& r = reports[k];
    all &= r.pass();
    o << (k ? ", " : "") << "\"" << cl::method_name(r.method) << "\": {\"max_abs_position_error\": " << r.max_abs
      << ", \"mean_abs_position_error\": " << r.mean_abs << ", \"max_rel_position_error\": " << r.max_rel
      << ", \"max_normal_angle_deg\": " << r.max_normal_deg << ", \"non_finite\": " << r.non_finite
      << ", \"vertices_checked\": " << r.vertices_checked << ", \"tolerance\": {\"max_rel_position_error\": " << r.tolerance.position_rel
      << ", \"max_normal_angle_deg\": " << r.tolerance.normal_deg << "}, \"pass\": " << (r.pass() ? "true" : "false") << "}";
  }
  o << "}, \"pass\": " << (all ? "true" : "false") << "}\n";
  return o.str();
}

std::string validate_table(const cl::Runtime& rt, const std::string& model, const ValidateOptions& opt,
                           const std::vector<MethodReport>& reports) {
  std::ostringstream o;
  char line[512];
  o << "model " << model << "\ndevice " << rt.info().name << " (" << rt.info().platform_name << ")\n"
    << opt.instances << " instances x " << opt.frames << " frames, " << cl::layout_name(opt.layout) << " output, "
    << cl::format_name(opt.format) << "; the device skins the Service's palettes, the reference the model-matrix ones\n";
  std::snprintf(line, sizeof line, "%-16s %12s %12s %12s %10s %10s  %s\n", "method", "max |dp|", "mean |dp|", "max/diag", "normal deg",
                "non-finite", "verdict (tolerance)");
  o << line;
  for (const auto& r : reports) {
    std::snprintf(line, sizeof line, "%-16s %12.3e %12.3e %12.3e %10.4f %10zu  %s (%.0e of diagonal, %.2f deg)\n", cl::method_name(r.method),
                  r.max_abs, r.mean_abs, r.max_rel, r.max_normal_deg, r.non_finite, r.pass() ? "pass" : "FAIL", r.tolerance.position_rel,
                  r.tolerance.normal_deg);
    o << line;
  }
  return o.str();
}

}  // namespace cs::app
