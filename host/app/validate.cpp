#include "app/validate.h"

#include "anim/pose.h"
#include "cl/devices.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"
#include "skin/decode.h"
#include "skin/reference.h"
#include "skin/skinner.h"
#include "io/json.h"
#include "asset/bounds.h"

#include <cmath>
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

namespace {

double diagonal(const ref::Mesh& m) { return std::max(asset::bounds_of(m.positions).diagonal(), 1e-12); }

}  // namespace

std::string MethodReport::failure() const {
  char buf[256];
  std::string why;
  if (non_finite) why += std::to_string(non_finite) + " non-finite vertices; ";
  if (max_rel > tolerance.position_rel) {
    std::snprintf(buf, sizeof buf, "position %.3g of the diagonal from the reference (tolerance %.0e); ", max_rel, tolerance.position_rel);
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
  if (why.size() >= 2) why.resize(why.size() - 2);
  return why;
}

std::vector<MethodReport> validate(cl::Runtime& rt, const asset::Character& c, const ValidateOptions& opt) {
  const ref::Mesh mesh = ref::to_ref_mesh(c);
  skin::Skinner sk(rt, skin::pack_rest(c));
  const double diag = diagonal(mesh);
  // The kernels run on the palettes the Service builds (its bind paths: rigid dual quaternions for
  // DLB, the locals for two-phase); the reference skins the model-matrix palettes, a separate path,
  // so the report covers the Service's pose evaluation as well as the kernels. Both are also checked
  // against glTF's own result, LBS of the truth matrices in double.
  const anim::TwoPhaseBind bind = anim::two_phase_bind(c);
  auto joint_name = [&](std::size_t j) { return asset::joint_name(c, j); };
  std::vector<char> influencing(c.joints.size(), 0);
  for (const auto& in : mesh.influences)
    for (int k = 0; k < in.count; ++k) influencing[in.joint[std::size_t(k)]] = 1;
  std::vector<MethodReport> out;
  std::vector<glm::dmat4> truth;
  std::vector<char> joint_scaled;
  std::vector<glm::dquat> joint_rotation;
  std::vector<glm::dvec3> joint_position;
  for (skin::Method m : opt.methods) {
    MethodReport r;
    r.method = m;
    r.tolerance = tolerance_for(m, opt.format);
    r.tolerance.blend_rel = opt.blend_rel;
    const auto specs = anim::varied_instances(c, opt.instances, opt.seed, true, m == skin::Method::kDlbScale);
    const std::uint32_t stride = skin::palette_stride(opt.instances);
    const std::uint32_t S = sk.stream_floats(false, opt.format), V = sk.vertex_count();
    double sum = 0;
    const skin::InstancePalette* decided = nullptr;
    std::vector<skin::InstancePalette> keep(1);
    for (std::uint32_t f = 0; f < opt.frames; ++f) {
      const double t = f / opt.fps;
      std::vector<skin::InstancePalette> pal;
      for (const auto& s : specs) pal.push_back(anim::instance_palette(c, s, t, m, &bind));
      const auto path = skin::batch_path(m, pal);
      for (const auto& p : pal)
        if (m != skin::Method::kLbs && (!decided || skin::kernel_path(m, p.path) > r.path)) {
          r.path = skin::kernel_path(m, p.path);
          keep[0] = p;
          decided = &keep[0];
        }
      const auto res = sk.skin(m, opt.layout, skin::pack_palettes(m, pal, stride, path), opt.instances, stride, false, nullptr, opt.format, path);
      for (std::uint32_t i = 0; i < opt.instances; ++i) {
        const auto want = skin::reference_skin(m, mesh, anim::instance_palette(c, specs[i], t, m));
        anim::truth_matrices(c, specs[i], t, m, &bind, truth);
        const auto gltf = ref::skin_lbs(mesh, truth);
        ref::Mesh posed;  // the truth checks are relative to the skinned result's diagonal (a 0.01 armature: a hundredth)
        posed.positions = gltf.positions;
        const double truth_diag = diagonal(posed);
        joint_scaled.assign(truth.size(), 0);
        joint_rotation.resize(truth.size());
        joint_position.resize(truth.size());
        for (std::size_t j = 0; j < truth.size(); ++j) {
          if (!influencing[j]) continue;
          const auto js = skin::split_joint(truth[j], bind.bind_position[j]);
          joint_scaled[j] = js.path != skin::ScalePath::kRigid;
          joint_rotation[j] = js.rigid.r;
          joint_position[j] = glm::dvec3(truth[j] * glm::dvec4(bind.bind_position[j], 1.0));
          if (r.singular_joint.empty() && js.degenerate) r.singular_joint = joint_name(j);
        }
        for (std::uint32_t v = 0; v < V; ++v) {
          float words[CS_STREAM_FLOATS_TANGENTS];
          for (std::uint32_t k = 0; k < S; ++k) words[k] = res[skin::output_index(opt.layout, i, v, k, V, S)];
          const auto d = skin::decode_vertex(opt.format, words);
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
          // Against glTF: one matrix (rule 1) or a blend.
          const ref::Influences& in = mesh.influences[v];
          bool one = true;
          for (int k = 1; k < in.count && one; ++k) one = truth[in.joint[std::size_t(k)]] == truth[in.joint[0]];
          const double g = glm::length(p - gltf.positions[v]) / truth_diag;
          if (one) {
            ++r.rigid_vertices;
            r.rigid_vs_lbs = std::max(r.rigid_vs_lbs, g);
          } else {
            ++r.blend_vertices;
            r.blend_vs_lbs = std::max(r.blend_vs_lbs, g);
            // The rotational allowance r (1 - cos(theta / 2)): r the farthest posed joint position,
            // theta the largest relative rotation between the vertex's joints.
            bool scaled = false;
            double radius = 0, theta = 0;
            for (int k = 0; k < in.count; ++k) {
              const std::size_t j = in.joint[std::size_t(k)];
              scaled = scaled || joint_scaled[j];
              radius = std::max(radius, glm::length(gltf.positions[v] - joint_position[j]));
              for (int l = 0; l < k; ++l) {
                const double dot = std::abs(dq::dot4(joint_rotation[in.joint[std::size_t(l)]], joint_rotation[j]));
                theta = std::max(theta, 2.0 * std::acos(std::min(1.0, dot)));
              }
            }
            if (!scaled) continue;
            ++r.scaled_blend_vertices;
            const double excess = std::max(0.0, glm::length(p - gltf.positions[v]) - radius * (1.0 - std::cos(theta / 2))) / truth_diag;
            if (excess > r.scaled_blend_vs_lbs) {
              r.scaled_blend_vs_lbs = excess;
              std::string w = "vertex " + std::to_string(v) + " of instance " + std::to_string(i) + " at t " + std::to_string(t).substr(0, 5) + ", joints";
              for (int k = 0; k < in.count; ++k) {
                const std::size_t j = in.joint[std::size_t(k)];
                const auto js = skin::split_joint(truth[j], bind.bind_position[j]);
                char buf[160];
                std::snprintf(buf, sizeof buf, " '%s' (weight %.3g, scale %.4g %.4g %.4g%s)", joint_name(j).c_str(), in.weight[std::size_t(k)],
                              js.singular.x, js.singular.y, js.singular.z, js.mirrored ? ", mirrored" : "");
                w += buf;
              }
              r.worst_blend = w;
            }
          }
        }
      }
    }
    r.mean_abs = r.vertices_checked ? sum / double(r.vertices_checked) : 0.0;
    r.max_rel = r.max_abs / diag;
    if (m == skin::Method::kLbs) r.path_reason = "lbs";
    else if (decided)
      r.path_reason = (m == skin::Method::kDlbScale ? std::string("dlb-scale always takes the two-phase path; ") : std::string()) +
                      skin::path_reason(decided->deciding_joint, decided->deciding,
                                        decided->deciding_joint < 0 ? "" : joint_name(std::size_t(decided->deciding_joint)));
    out.push_back(r);
  }
  return out;
}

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
      << io::json_escape(r.path_reason) << "\", \"singular_joint\": \"" << io::json_escape(r.singular_joint)
      << "\", \"tolerance\": {\"max_rel_position_error\": " << r.tolerance.position_rel << ", \"max_normal_angle_deg\": " << r.tolerance.normal_deg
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
    << skin::format_name(opt.format) << "; the device skins the Service's palettes, the reference the model-matrix ones\n";
  std::snprintf(line, sizeof line, "%-16s %10s %10s %10s %9s %9s %10s %10s %10s %8s  %s\n", "method", "max |dp|", "mean |dp|", "max/diag",
                "normal deg", "non-fin.", "1-mat/lbs", "blend/lbs", "scaled/lbs", "path", "verdict (tolerances)");
  o << line;
  for (const auto& r : reports) {
    std::snprintf(line, sizeof line, "%-16s %10.3e %10.3e %10.3e %9.4f %9zu %10.3e %10.3e %10.3e %8s  %s (%.0e, %.2f deg; scaled blends %.3g)\n",
                  skin::method_name(r.method), r.max_abs, r.mean_abs, r.max_rel, r.max_normal_deg, r.non_finite, r.rigid_vs_lbs, r.blend_vs_lbs,
                  r.scaled_blend_vs_lbs, skin::scale_path_name(r.path), r.pass() ? "pass" : "FAIL", r.tolerance.position_rel, r.tolerance.normal_deg,
                  r.tolerance.blend_rel);
    o << line;
  }
  o << "max/diag: against the double reference of the same method, of the rest mesh's diagonal. Against glTF's LBS (double), of\n"
       "the skinned result's diagonal: 1-mat = vertices\n"
       "with one matrix (must match), blend = the others (DLB differs there by design), scaled = blended vertices with a scaled joint,\n"
       "beyond DLB's rotational difference r (1 - cos(theta / 2)) (must be within the blend limit)\n";
  for (const auto& r : reports) {
    if (r.method != skin::Method::kLbs) o << skin::method_name(r.method) << " path " << skin::scale_path_name(r.path) << ": " << r.path_reason << "\n";
    if (!r.singular_joint.empty()) o << skin::method_name(r.method) << ": singular matrix (zero scale) on joint '" << r.singular_joint << "'\n";
    if (!r.pass()) o << skin::method_name(r.method) << " FAILED: " << r.failure() << "\n";
  }
  return o.str();
}

}  // namespace cs::app
