// Launching the skinning kernels over a work list (kernels/abi.h's cs_chunk): the compiled variants
// of one device, the chunk of one batch, and one launch over a range of a chunk table. The Skinner
// (one batch) and the Service (a whole crowd per launch) both launch through here.
#pragma once

#include "cl/runtime.h"
#include "kernels/abi.h"
#include "skin/contract.h"
#include "skin/rest_pool.h"
#include "skin/variants.h"

#include <cstdint>
#include <map>
#include <tuple>

namespace cs::skin {

// The compiled kernels of one device's variants (programs are cached by the Runtime).
class KernelCache {
 public:
  explicit KernelCache(cl::Runtime& rt) : rt_(rt) {}
  // The kernel of a variant (its path through kernel_path first); throws std::invalid_argument for a
  // variant there is no kernel for (kernel_build) and ClError for a build failure.
  ::cl::Kernel get(const KernelVariant& v);

 private:
  cl::Runtime& rt_;
  std::map<std::tuple<int, int, int, bool, int, bool, std::uint32_t, std::uint32_t>, ::cl::Kernel> kernels_;
};

// One batch of a launch (a chunk's contract). Sizes are checked by make_chunk.
struct ChunkSpec {
  std::uint32_t vertex_count{0};  // the mesh's vertices
  std::uint32_t rest_base{0};     // its first vertex in the rest streams (RestPool::base)
  std::uint32_t instances{0};     // the batch's lanes that are instances (instance-major: rows skinned)
  std::uint32_t stride{0};        // palette lanes: a multiple of CS_LANES, >= instances
  std::uint32_t joints{0};        // palette entries per instance (palette_entries)
  std::uint32_t instance_stride{0};  // output floats per instance (instance_stride)
  std::uint32_t rows_base{0};        // the batch's first lane in the row list
  std::uint64_t palette_base{0};     // its first palette float
  std::uint64_t out_base{0};         // its first output float
  // Throws std::invalid_argument naming what is wrong (no joints, no instances, a bad stride).
  void validate() const;
};

// The chunk of a batch for `v` (its lanes per work-item, small or not, layout), starting at work-item
// `item_begin`; *items gets its work-items.
cs_chunk make_chunk(const ChunkSpec& s, const KernelVariant& v, std::uint32_t item_begin, std::uint32_t* items);

// One launch: variant `v` over chunks [first, first + count) of `chunks`, `items` work-items in all.
struct LaunchSpec {
  KernelVariant variant;
  std::uint32_t first{0}, count{0}, items{0};
};
// Enqueues one launch reading `rest`'s streams of the variant's slot count, the palettes, chunk table
// and row list (possibly one buffer), writing `out`.
::cl::Event enqueue_launch(cl::Runtime& rt, KernelCache& kernels, RestPool& rest, const LaunchSpec& l, const ::cl::Buffer& palette,
                           const ::cl::Buffer& chunks, const ::cl::Buffer& rows, const ::cl::Buffer& out,
                           const std::vector<::cl::Event>* wait = nullptr);

}  // namespace cs::skin
