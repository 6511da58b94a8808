// The frame's launches on one arena (the engine's last job): the batches' chunks, grouped by kernel
// variant, written as the arena's chunk table, the frame buffer handed to the device, and one launch
// per variant over its range of the table, whatever characters and LODs the batches are of.
#pragma once

#include "cl/runtime.h"
#include "engine/arena.h"
#include "skin/dispatch.h"
#include "skin/rest_pool.h"

#include <cstddef>
#include <vector>

namespace cs::engine {

// One batch to skin this frame.
struct DispatchChunk {
  skin::KernelVariant variant;  // its kernel
  skin::ChunkSpec spec;         // its mesh, lanes and offsets in the arena
  std::size_t batch{0};         // the caller's index of it (Launch::batches)
};

// One launch of the frame.
struct Launch {
  ::cl::Event done;
  skin::KernelVariant variant;
  std::vector<std::size_t> batches;  // the DispatchChunk::batch of each of its chunks
  double vertices{0};                // skinned vertices (lanes x mesh vertices)
};

struct DispatchJob {
  cl::Runtime* rt{nullptr};
  skin::KernelCache* kernels{nullptr};
  skin::RestPool* rest{nullptr};        // the device's meshes (ChunkSpec::rest_base is theirs)
  Arena* arena{nullptr};                // its frame buffer set `set` being written (begin_write)
  int set{0}, out_set{0};               // the frame buffer and output sets
  const std::vector<DispatchChunk>* chunks{nullptr};
  // Throws std::invalid_argument when something is missing or there are more chunks than the
  // arena's table holds.
  void validate() const;
  // Writes the chunk table, hands the frame buffer to the device and enqueues the launches.
  std::vector<Launch> run();
};

}  // namespace cs::engine
