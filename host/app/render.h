// `crowdskin render`: pictures of skinned characters, several methods (and times) side by side, shaded
// or coloured by the error against a second method (DLB against DIB, as the paper's Fig. 25; or the
// OpenCL kernel against the double reference) or by the normal.
#pragma once

#include "asset/file_access.h"

#include <glm/glm.hpp>

#include <string>
#include <vector>

namespace cs::app {

struct RenderOptions {
  std::string model;
  asset::FileAccess access;  // which files the models may reference (--allow-outside)
  std::string out;                            // .png
  std::vector<std::string> methods{"lbs", "dlb"};  // lbs, dlb, dlb-precomputed, dlb-scale, qlb, dib
  std::string clip;                           // name or index; "" = clip 0
  std::vector<double> times{0.0};             // one panel per method and time
  std::uint32_t instances{1};                 // > 1: a crowd on a grid
  // kChecker: a 3D checkerboard of the rest pose (cells of 1/8 of the diagonal), so twists show.
  enum class Colour { kShaded, kError, kNormal, kChecker } colour{Colour::kShaded};
  std::string against{"dib"};                 // for kError: a method, or "kernel" (the device vs the reference)
  int width{1200}, height{600};
  glm::dvec3 root_offset{0.0};                // moves the model's origin (its joints away from it: QLB's drift shows)
  double azimuth{30}, elevation{15};
  std::string device;
};

struct PanelReport {
  std::string label;
  double max_error{0};  // with kError: max distance to the `against` result, model units
};

// Throws std::invalid_argument (bad options), asset::LoadError, cl errors for "kernel".
std::vector<PanelReport> render(const RenderOptions& opt);

}  // namespace cs::app
