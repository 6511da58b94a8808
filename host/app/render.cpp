#include "app/render.h"

#include "app/options.h"
#include "app/run.h"
#include "cl/devices.h"
#include "anim/crowd.h"
#include "io/write.h"
#include "skin/reference.h"
#include "skin/skinner.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"
#include "render/raster.h"
#include "asset/bounds.h"
#include "asset/gltf_import.h"

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <filesystem>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>

namespace cs::app {
namespace {

// The reference-only blends render shows beside the kernel methods (skin/contract.h): they blend
// DLB's dual quaternions.
bool reference_only(const std::string& m) { return m == "qlb" || m == "dib"; }
bool known_method(const std::string& m) { return reference_only(m) || skin::find_method(m).has_value(); }

skin::Method palette_method(const std::string& m) { return reference_only(m) ? skin::Method::kDlb : skin::parse_method(m); }

ref::Skinned skin_ref(const std::string& m, const ref::Mesh& mesh, const skin::InstancePalette& p) {
  const ref::RigidBlend blend = m == "qlb" ? ref::RigidBlend::kQlb : m == "dib" ? ref::RigidBlend::kDib : ref::RigidBlend::kDlb;
  return skin::reference_skin(palette_method(m), mesh, p, blend);
}

std::string upper(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::toupper(c)); });
  return s;
}

std::vector<std::string> split_models(const std::string& s) {
  if (s.rfind("synthetic:", 0) == 0) return {s};  // its own commas
  return split_list(s);
}

struct Panel {
  std::string label;
  std::vector<glm::dvec3> pos, nrm;
  std::vector<double> err;
};

// One model's panels (a row of the picture, framed on its own meshes), its rest data for the
// checker colouring and its triangles.
struct ModelPanels {
  std::string name;  // the file's stem, upper case (a row's title)
  std::vector<Panel> panels;
  std::vector<glm::dvec3> rest;
  glm::dvec3 lo0{1e300}, hi0{-1e300};   // rest bounds
  glm::dvec3 lo{1e300}, hi{-1e300};     // skinned bounds over its panels
  std::vector<std::uint32_t> idx;
};

}  // namespace

std::vector<PanelReport> render(const RenderOptions& opt) {
  if (opt.out.empty()) throw std::invalid_argument("render needs --out FILE.png");
  if (opt.width < 64 || opt.height < 64 || opt.width > 8192 || opt.height > 8192)
    throw std::invalid_argument("--size must be between 64x64 and 8192x8192");
  if (opt.methods.empty()) throw std::invalid_argument("--method needs at least one method");
  for (const auto& m : opt.methods)
    if (!known_method(m)) throw std::invalid_argument("unknown method '" + m + "' (use " + skin::method_names() + ", qlb or dib)");
  if (opt.against != "kernel" && !known_method(opt.against))  // checked with any --color: a typo is not ignored
    throw std::invalid_argument("--against is a method or 'kernel', not '" + opt.against + "'");
  if (!opt.device.empty()) cl::select_device(opt.device);  // a device that does not exist is an error even where none is used
  if (opt.times.empty()) throw std::invalid_argument("--time needs at least one time");
  auto build = [&](const std::string& model) {
    asset::LoadOptions lo;
    lo.access = opt.access;
    const asset::Character c = asset::load_model(model, lo);
    const int clip = asset::find_clip(c, opt.clip);
    // --offset moves the model's own origin: rest positions shifted by o and every palette conjugated
    // by T(o) (C' = T C T^-1), which changes nothing for LBS, DLB and DIB (bi-invariant) but moves the
    // joints away from the origin that QLB blends translations about (the paper's Fig. 6).
    ref::Mesh mesh = ref::to_ref_mesh(c);
    for (auto& p : mesh.positions) p += opt.root_offset;
    const glm::dmat4 shift = glm::translate(glm::dmat4(1.0), opt.root_offset), unshift = glm::inverse(shift);
    const dq::dualquatd dshift = dq::from_rotation_translation(dq::Quat<double>(1, 0, 0, 0), opt.root_offset);
    auto moved = [&](skin::InstancePalette p) {
      for (auto& m : p.matrices) m = shift * m * unshift;
      for (auto& q : p.dqs) q = dshift * q * dq::conjugate_quat(dshift);
      for (auto& u : p.uniform) u = glm::dvec4(u.x, glm::dvec3(u.y, u.z, u.w) + (1.0 - u.x) * opt.root_offset);  // T s T^-1
      return p;
    };
    const std::size_t V = mesh.vertex_count();
    const auto rest_bounds = asset::bounds_of(mesh.positions);
    const glm::dvec3 lo0 = rest_bounds.lo;
    const double spacing = 1.2 * rest_bounds.diagonal();
    auto specs = anim::varied_instances(c, opt.instances, 11, opt.instances > 1, false);
    const auto side = std::uint32_t(std::ceil(std::sqrt(double(opt.instances))));
    for (std::uint32_t i = 0; i < opt.instances; ++i) {
      specs[i].clip = clip;
      specs[i].root = glm::translate(glm::dmat4(1.0), glm::dvec3(double(i % side) * spacing, 0, double(i / side) * spacing));
    }
    std::unique_ptr<cl::Runtime> rt;
    std::unique_ptr<skin::Skinner> sk;
    if (opt.colour == RenderOptions::Colour::kError && opt.against == "kernel") {
      rt = std::make_unique<cl::Runtime>(opt.device);
      sk = std::make_unique<skin::Skinner>(*rt, skin::pack_rest(c));
    }
    ModelPanels out;
    std::vector<Panel>& panels = out.panels;
    for (double t : opt.times)
      for (const auto& m : opt.methods) {
        Panel p;
        char lab[96];
        std::snprintf(lab, sizeof lab, opt.times.size() > 1 ? "%s  T=%.3f" : "%s", upper(m).c_str(), t);
        p.label = lab;
        std::vector<skin::InstancePalette> pals;
        for (std::uint32_t i = 0; i < opt.instances; ++i) {
          const auto pal = moved(anim::instance_palette(c, specs[i], t, palette_method(m)));
          const auto s = skin_ref(m, mesh, pal);
          p.pos.insert(p.pos.end(), s.positions.begin(), s.positions.end());
          p.nrm.insert(p.nrm.end(), s.normals.begin(), s.normals.end());
          if (opt.colour == RenderOptions::Colour::kError && opt.against != "kernel") {
            const auto pa = moved(anim::instance_palette(c, specs[i], t, palette_method(opt.against)));
            const auto want = skin_ref(opt.against, mesh, pa);
            for (std::size_t v = 0; v < V; ++v) p.err.push_back(glm::length(s.positions[v] - want.positions[v]));
          }
          pals.push_back(pal);
        }
        if (sk) {
          if (reference_only(m)) throw std::invalid_argument("--against kernel: there is no " + m + " kernel");
          const skin::Method km = palette_method(m);
          const auto stride = skin::palette_stride(opt.instances);
          const auto path = skin::batch_path(km, pals);
          const auto out = sk->skin(km, skin::Layout::kInstanceMajor, skin::pack_palettes(km, pals, stride, path), opt.instances, stride, false,
                                    nullptr, skin::Format::kF32, path);
          for (std::uint32_t i = 0; i < opt.instances; ++i)
            for (std::size_t v = 0; v < V; ++v) {
              const std::size_t at = skin::output_index(skin::Layout::kInstanceMajor, i, std::uint32_t(v), 0, std::uint32_t(V), 6);
              p.err.push_back(glm::length(glm::dvec3(out[at], out[at + 1], out[at + 2]) - p.pos[i * V + v]));
            }
        }
        panels.push_back(std::move(p));
      }
    for (const auto& p : panels)
      for (const auto& q : p.pos) {
        out.lo = glm::min(out.lo, q);  // out's bounds span every model's panels
        out.hi = glm::max(out.hi, q);
      }
    out.name = upper(std::filesystem::path(model).stem().string());
    out.rest = mesh.positions;
    out.lo0 = lo0;
    out.hi0 = rest_bounds.hi;
    for (std::uint32_t i = 0; i < opt.instances; ++i)
      for (auto k : c.indices) out.idx.push_back(k + i * std::uint32_t(V));
    return out;
  };
  // Several models (a comma-separated list): a row each, each row framed on its own meshes.
  std::vector<ModelPanels> models;
  for (const auto& m : split_models(opt.model)) models.push_back(build(m));
  // One camera for every panel of a model, fitted to the union of their bounds. Several models: a
  // title per row, and errors of each row's diagonal (a rig under a 0.01 armature is a hundredth of
  // the others' size; in model units its errors would not show).
  const bool several = models.size() > 1, error = opt.colour == RenderOptions::Colour::kError;
  double emax = 0;
  for (auto& mp : models)
    for (auto& p : mp.panels)
      for (double& e : p.err) {
        if (several) e /= std::max(glm::length(mp.hi - mp.lo), 1e-30);
        emax = std::max(emax, e);
      }
  const int per_model = int(models[0].panels.size());
  const int cols = models.size() > 1 ? per_model : std::min(per_model, 4);
  const int rows_per_model = (per_model + cols - 1) / cols, rows = rows_per_model * int(models.size());
  const int legend = error ? 70 : 0;
  const int pw = opt.width / cols, ph = (opt.height - legend) / rows, top = several ? 46 : 30;
  render::Image img(opt.width, opt.height, glm::vec3(0.97f, 0.97f, 0.96f));
  std::vector<PanelReport> reports;
  for (std::size_t mi = 0; mi < models.size(); ++mi) {
    const ModelPanels& mp = models[mi];
    const std::size_t V = mp.rest.size();
    for (int k = 0; k < per_model; ++k) {
      const Panel& p = mp.panels[std::size_t(k)];
      const int x0 = (k % cols) * pw, y0 = (int(mi) * rows_per_model + k / cols) * ph;
      const auto cam = render::fit_camera(mp.lo, mp.hi, opt.azimuth, opt.elevation, x0, y0 + top, pw, ph - top);
      std::vector<glm::vec3> col(p.pos.size(), glm::vec3(0.85f, 0.78f, 0.68f));
      double pmax = 0;
      for (std::size_t v = 0; v < p.pos.size(); ++v) {
        if (error) {
          col[v] = render::heat(emax > 0 ? p.err[v] / emax : 0.0);
          pmax = std::max(pmax, p.err[v]);
        } else if (opt.colour == RenderOptions::Colour::kNormal) {
          col[v] = glm::vec3(0.5 + 0.5 * glm::normalize(p.nrm[v]));
        } else if (opt.colour == RenderOptions::Colour::kChecker) {
          const glm::dvec3 q = glm::floor((mp.rest[v % V] - mp.lo0) / (glm::length(mp.hi0 - mp.lo0) / 8.0));
          col[v] = (int(q.x + q.y + q.z) & 1) ? glm::vec3(0.85f, 0.3f, 0.25f) : glm::vec3(0.92f, 0.88f, 0.8f);
        }
      }
      render::draw_mesh(img, cam, p.pos, p.nrm, col, mp.idx);
      std::string label = p.label;
      if (error) {
        char e[64];
        std::snprintf(e, sizeof e, "  MAX %.3g", pmax);
        label += e;
      }
      if (several && k % cols == 0) render::draw_text(img, x0 + 10, y0 + 6, mp.name, glm::vec3(0.1f));
      render::draw_text(img, x0 + 10, y0 + (several ? 24 : 8), label, glm::vec3(0.1f));
      reports.push_back({several ? mp.name + "  " + p.label : p.label, pmax});
    }
  }
  if (error)
    render::draw_colour_bar(img, opt.width / 4, opt.height - legend + 26, opt.width / 2, 14, 0.0, emax,
                            "DISTANCE TO " + upper(opt.against) + (several ? " (OF EACH ROW'S DIAGONAL)" : " (MODEL UNITS)"));
  const auto png = render::encode_png(img);
  io::write_file(opt.out, png.data(), png.size());
  return reports;
}

}  // namespace cs::app
