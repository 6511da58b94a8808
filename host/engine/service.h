// The Service as the library's own tools and tests use it: the public interface
// (include/crowdskin/crowdskin.h) plus the entries that take internal types (a character already in
// memory, the full device description) and conversions between the public matrices and GLM's.
#pragma once

#include "anim/instance.h"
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

}  // namespace crowdskin
