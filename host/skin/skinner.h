// Skinning one character's instances on an OpenCL device with the kernels of kernels/skin.cl.
//
// A Skinner uploads a character's rest data once (skin/rest.h, in a RestPool of one mesh); each
// enqueue skins a whole batch of instances, whose palettes are packed by skin/palette.h, with one
// launch of the variant skin/variants.h names over a work list of one chunk (skin/dispatch.h, as the
// Service's whole-crowd launches). Not thread-safe (it shares the Runtime's queue).
#pragma once

#include "cl/runtime.h"
#include "skin/contract.h"
#include "skin/dispatch.h"
#include "skin/rest.h"
#include "skin/rest_pool.h"
#include "skin/variants.h"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace cs::skin {

using cl::Runtime;

class Skinner {
 public:
  Skinner(Runtime& rt, const RestData& rest);

  std::uint32_t vertex_count() const { return rest().vertex_count; }
  // Bytes of the rest data on the device (uploaded once; counted against a Service's memory cap).
  std::size_t device_bytes() const { return pool_.device_bytes(0); }
  bool has_tangents() const { return rest().has_tangents; }
  std::uint32_t stream_floats(bool tangents, Format f = Format::kF32) const { return skin::stream_floats(f, tangents); }
  // Floats of output for a batch.
  std::size_t output_floats(Layout layout, std::uint32_t instances, std::uint32_t stride, bool tangents, Format f = Format::kF32) const;

  // Skins `instances` instances whose palettes are in `palette` (kernel layout, `stride`), writing
  // `out`. tangents requires rest tangents. Throws std::invalid_argument for bad sizes and ClError.
  // `path` picks the kernel of the dual quaternion methods (kernel_path; the palette must be packed
  // for it). `small`: the small-batch kernel (takes_small_kernel; the palette in the small layout,
  // write_small). `rows` (instance-major): a buffer of at least `instances` uints, lane k's output row
  // (instance k of the palette is written at rows[k] * instance_stride); nullptr: row k = k.
  ::cl::Event enqueue(Method method, Layout layout, const ::cl::Buffer& palette, std::uint32_t joints, std::uint32_t instances,
                      std::uint32_t stride, const ::cl::Buffer& out, bool tangents, const std::vector<::cl::Event>* wait = nullptr,
                      Format format = Format::kF32, ScalePath path = ScalePath::kRigid, const ::cl::Buffer* rows = nullptr,
                      bool small = false);

  // Convenience for tools and tests: uploads `palette`, skins, reads the result back. Checks the
  // sizes against CL_DEVICE_MAX_MEM_ALLOC_SIZE first and throws ClError (CL_INVALID_BUFFER_SIZE)
  // naming the batch when one does not fit. kernel_ms gets the kernel's profiled time.
  std::vector<float> skin(Method method, Layout layout, const std::vector<float>& palette, std::uint32_t instances,
                          std::uint32_t stride, bool tangents, double* kernel_ms = nullptr, Format format = Format::kF32,
                          ScalePath path = ScalePath::kRigid);

  // The compiled kernel of a variant of this character's (its slots and this Skinner's lanes;
  // programs are cached by the Runtime).
  ::cl::Kernel kernel(Method method, Layout layout, Format format, bool tangents, ScalePath path = ScalePath::kRigid, bool small = false);
  // The lanes per work-item of this Skinner's kernels: kernel_lanes(), read when the first kernel is
  // built (so a tool may set CROWDSKIN_KERNEL_LANES per Skinner, as CROWDSKIN_KERNEL_DIR); 0 before.
  std::uint32_t lanes() const { return lanes_; }

  // Benchmarks only: DLB in the scalar style of PoCL's implicit vectoriser (kernels/skin_implicit.cl),
  // one work-item per (vertex, instance); same arguments and output as enqueue(Method::kDlb,
  // Layout::kVertexMajor, ...).
  ::cl::Event enqueue_implicit_dlb(const ::cl::Buffer& palette, std::uint32_t joints, std::uint32_t instances, std::uint32_t stride,
                                   const ::cl::Buffer& out);

 private:
  Runtime& rt_;
  RestPool pool_;  // its one mesh
  const RestData& rest() const { return pool_.rest(0); }
  KernelCache kernels_;
  ::cl::Kernel implicit_;
  ::cl::Buffer identity_rows_;  // 0, 1, 2, ...: the rows when the caller gives none
  std::uint32_t identity_count_{0};
  const ::cl::Buffer& identity_rows(std::uint32_t n);
  ::cl::Buffer chunk_buffer_;  // the last launch's one chunk (sent again only when it changes)
  cs_chunk chunk_sent_{};
  std::uint32_t lanes_{0};
  KernelVariant variant(Method method, Layout layout, Format format, bool tangents, ScalePath path, bool small);
  ChunkSpec chunk(std::uint32_t joints, std::uint32_t instances, std::uint32_t stride, bool tangents, Format format) const;
};

}  // namespace cs::skin
