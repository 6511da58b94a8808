// The Service as the library's own tools and tests use it: the public interface
// (include/crowdskin/crowdskin.h) plus the entries that take internal types (a character already in
// memory, the full device description) and conversions between the public matrices and GLM's.
#pragma once

#include "asset/character.h"
#include "cl/devices.h"
#include "skin/contract.h"
#include "crowdskin/crowdskin.h"

#include <glm/glm.hpp>

namespace crowdskin {

struct ServiceAccess {
  // add_character(model) for a character already loaded (or generated): its LODs from its mesh
  // nodes' names (asset/lod.h).
  static int add_character(Service& s, cs::asset::Character c);
  // Its LODs given (LOD 0 first; asset::with_mesh_of makes the others from files).
  static int add_character(Service& s, std::vector<cs::asset::Character> lods);
  static const cs::cl::DeviceInfo& device(const Service& s);
  // The kernel each batch of the last skin() ran (validate reports them): the batch's character,
  // LOD and skinned instances, the entry point, its scale path and whether it is the small-batch one.
  struct BatchKernel {
    int character{0}, lod{0};
    std::vector<int> instances;
    std::string kernel;
    cs::skin::ScalePath path{cs::skin::ScalePath::kRigid};
    bool small{false};
  };
  static std::vector<BatchKernel> batch_kernels(const Service& s);
  // Reads a batch's output buffer (outputs(): a view of its arena's output) as a renderer would, on
  // the Service's queue; `floats` at most its size.
  static void read_output(Service& s, const BatchOutput& b, float* out, std::size_t floats);
};

inline int add_character(Service& s, cs::asset::Character c) { return ServiceAccess::add_character(s, std::move(c)); }
inline int add_character(Service& s, std::vector<cs::asset::Character> lods) { return ServiceAccess::add_character(s, std::move(lods)); }

inline glm::dmat4 to_glm(const Mat4& a) {
  glm::dmat4 r;
  for (int c = 0; c < 4; ++c)
    for (int k = 0; k < 4; ++k) r[c][k] = a.m[4 * c + k];
  return r;
}
inline glm::dmat3 to_glm(const Mat3& a) {
  glm::dmat3 r;
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k) r[c][k] = a.m[3 * c + k];
  return r;
}
inline std::vector<Mat3> to_mat3s(const std::vector<glm::dmat3>& v) {
  std::vector<Mat3> r;
  r.reserve(v.size());
  for (const auto& m : v) r.push_back(Mat3::from(m));
  return r;
}

}  // namespace crowdskin
