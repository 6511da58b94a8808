// `crowdskin validate`: skins a character on the device and with the double-precision reference and
// reports the differences per method against named tolerances. The device skins the palettes the
// Service builds (with the character's two-phase bind); the reference skins the model-matrix palettes.
#pragma once

#include "app/workload.h"
#include "cl/runtime.h"

#include <string>
#include <vector>

namespace cs::app {

// Named tolerances for float32 kernels against the double reference.
struct Tolerance {
  double position_rel{1e-5};   // max |p - p_ref| / bounding-box diagonal
  double normal_deg{0.05};     // max angle between kernel and reference normals
};
Tolerance tolerance_for(cl::Method m, cl::Format f = cl::Format::kF32);

struct MethodReport {
  cl::Method method{cl::Method::kDlb};
  double max_abs{0}, mean_abs{0}, max_rel{0}, max_normal_deg{0};
  std::size_t non_finite{0};
  std::size_t vertices_checked{0};
  Tolerance tolerance;
  bool pass() const { return non_finite == 0 && max_rel <= tolerance.position_rel && max_normal_deg <= tolerance.normal_deg; }
};

struct ValidateOptions {
  std::vector<cl::Method> methods{cl::kAllMethods, cl::kAllMethods + 4};
  std::uint32_t instances{8};
  std::uint32_t frames{4};
  double fps{30};
  std::uint64_t seed{1};
  cl::Layout layout{cl::Layout::kInstanceMajor};
  cl::Format format{cl::Format::kF32};
};

std::vector<MethodReport> validate(cl::Runtime& rt, const asset::Character& c, const ValidateOptions& opt);

// The report as one JSON object / as a table.
std::string validate_json(const cl::Runtime& rt, const std::string& model, const ValidateOptions& opt,
                          const std::vector<MethodReport>& r);
std::string validate_table(const cl::Runtime& rt, const std::string& model, const ValidateOptions& opt,
                           const std::vector<MethodReport>& r);

}  // namespace cs::app
