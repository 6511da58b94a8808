// The rest data of several meshes on one device in one set of buffers, so that one kernel launch can
// skin batches of any of them (kernels/abi.h's cs_chunk names a mesh by its base vertex).
//
// Meshes of the same influence slot count share streams (the kernels index influences by CS_MAXINF);
// each mesh is padded to whole groups of 8 vertices with copies of its last vertex (the small-batch
// kernels read 8 vertices at a time). The buffers are rebuilt lazily after a mesh is added; buffers
// a queued kernel still reads stay alive until it finishes (OpenCL's reference counting).
#pragma once

#include "cl/runtime.h"
#include "skin/rest.h"

#include <cstddef>
#include <cstdint>
#include <map>
#include <vector>

namespace cs::skin {

class RestPool {
 public:
  explicit RestPool(cl::Runtime& rt) : rt_(rt) {}

  // Adds a mesh and returns its id (0, 1, ...). Throws std::invalid_argument for a mesh without
  // vertices or of a slot count the kernels do not have.
  int add(const RestData& rest);
  std::size_t size() const { return meshes_.size(); }
  const RestData& rest(int mesh) const { return meshes_.at(std::size_t(mesh)).rest; }
  // Bytes mesh `mesh` takes on the device (padded; counted against a Service's memory cap).
  std::size_t device_bytes(int mesh) const;

  // One slot count's streams (abi.h), uploaded now if a mesh was added since.
  struct Streams {
    ::cl::Buffer geom, tangents, joints, weights, relative_weights;
  };
  const Streams& streams(std::uint32_t slots);
  // The first vertex of `mesh` in its slot count's streams.
  std::uint32_t base(int mesh);

 private:
  struct Entry {
    RestData rest;
    std::uint32_t base{0};
  };
  cl::Runtime& rt_;
  std::vector<Entry> meshes_;
  std::map<std::uint32_t, Streams> streams_;  // by slot count
  bool stale_{true};
  void build();
};

// Vertices rounded up to whole groups of 8 (the small-batch kernels' reads).
inline std::uint32_t padded_vertices(std::uint32_t n) { return (n + 7) / 8 * 8; }

}  // namespace cs::skin
