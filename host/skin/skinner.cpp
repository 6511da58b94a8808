#include "skin/skinner.h"

#include "cl/errors.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>

namespace cs::skin {

using cl::ClError;


Skinner::Skinner(Runtime& rt, const RestData& rest) : rt_(rt), pool_(rt), kernels_(rt) {
  pool_.add(rest);
  pool_.streams(rest.slots);  // uploaded now: a failure is the constructor's
}

std::size_t Skinner::output_floats(Layout layout, std::uint32_t instances, std::uint32_t stride, bool tangents, Format f) const {
  return skin::output_floats(layout, rest().vertex_count, instances, stride, stream_floats(tangents, f));
}

KernelVariant Skinner::variant(Method method, Layout layout, Format format, bool tangents, ScalePath path, bool small) {
  if (!lanes_) lanes_ = kernel_lanes();
  return {method, kernel_path(method, path), layout, format, tangents, rest().slots, lanes_, small};
}

::cl::Kernel Skinner::kernel(Method method, Layout layout, Format format, bool tangents, ScalePath path, bool small) {
  return kernels_.get(variant(method, layout, format, tangents, path, small));
}

ChunkSpec Skinner::chunk(std::uint32_t joints, std::uint32_t instances, std::uint32_t stride, bool tangents, Format format) const {
  if (tangents && !rest().has_tangents) throw std::invalid_argument("tangents requested but the character has none");
  ChunkSpec c;
  c.vertex_count = rest().vertex_count;
  c.instances = instances;
  c.stride = stride;
  c.joints = joints;
  c.instance_stride = std::uint32_t(instance_stride(rest().vertex_count, stream_floats(tangents, format)));
  c.validate();
  return c;
}

const ::cl::Buffer& Skinner::identity_rows(std::uint32_t n) {
  if (n > identity_count_) {
    std::vector<std::uint32_t> v(n);
    for (std::uint32_t k = 0; k < n; ++k) v[k] = k;
    identity_rows_ = ::cl::Buffer(rt_.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, n * sizeof(std::uint32_t), v.data());
    identity_count_ = n;
  }
  return identity_rows_;
}

::cl::Event Skinner::enqueue(Method method, Layout layout, const ::cl::Buffer& palette, std::uint32_t joints, std::uint32_t instances,
                             std::uint32_t stride, const ::cl::Buffer& out, bool tangents, const std::vector<::cl::Event>* wait,
                             Format format, ScalePath path, const ::cl::Buffer* rows, bool small) {
  LaunchSpec l;
  l.variant = variant(method, layout, format, tangents, path, small);
  kernels_.get(l.variant);  // throws first for a variant there is no kernel for
  const cs_chunk c = make_chunk(chunk(joints, instances, stride, tangents, format), l.variant, 0, &l.items);
  l.count = 1;
  try {
    if (!chunk_buffer_() || std::memcmp(&c, &chunk_sent_, sizeof c) != 0) {
      chunk_buffer_ = ::cl::Buffer(rt_.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, sizeof c, const_cast<cs_chunk*>(&c));
      chunk_sent_ = c;
    }
  } catch (const ::cl::Error& e) {
    rt_.fail(e, "sending a batch's chunk");
  }
  return enqueue_launch(rt_, kernels_, pool_, l, palette, chunk_buffer_, rows ? *rows : identity_rows(stride), out, wait);
}

::cl::Event Skinner::enqueue_implicit_dlb(const ::cl::Buffer& palette, std::uint32_t joints, std::uint32_t instances, std::uint32_t stride,
                                          const ::cl::Buffer& out) {
  const ChunkSpec prm = chunk(joints, instances, stride, false, Format::kF32);
  if (!implicit_()) {
    ::cl::Program p = rt_.program("skin_implicit", "-DCS_MAXINF=" + std::to_string(rest().slots));
    try {
      implicit_ = ::cl::Kernel(p, "skin_dlb_implicit");
    } catch (const ::cl::Error& e) {
      rt_.fail(e, "creating kernel skin_dlb_implicit");
    }
  }
  try {
    const RestPool::Streams& r = pool_.streams(rest().slots);
    implicit_.setArg(0, r.geom);
    implicit_.setArg(1, r.joints);
    implicit_.setArg(2, r.weights);
    implicit_.setArg(3, r.tangents);
    implicit_.setArg(4, palette);
    implicit_.setArg(5, out);
    implicit_.setArg(6, prm.vertex_count);
    implicit_.setArg(7, prm.joints);
    ::cl::Event ev;
    rt_.queue().enqueueNDRangeKernel(implicit_, ::cl::NullRange, ::cl::NDRange(CS_LANES, rest().vertex_count, stride / CS_LANES),
                                     ::cl::NDRange(CS_LANES, 1, 1), nullptr, &ev);
    return ev;
  } catch (const ::cl::Error& e) {
    rt_.fail(e, "enqueueing skin_dlb_implicit");
  }
}

std::vector<float> Skinner::skin(Method method, Layout layout, const std::vector<float>& palette, std::uint32_t instances,
                                 std::uint32_t stride, bool tangents, double* kernel_ms, Format format, ScalePath path) {
  const std::size_t pal_bytes = palette.size() * sizeof(float);
  const std::size_t out_bytes = output_floats(layout, instances, stride, tangents, format) * sizeof(float);
  const std::size_t want_pal = std::size_t(palette_components(method, path)) * stride * sizeof(float);
  if (pal_bytes == 0 || pal_bytes % want_pal != 0)
    throw std::invalid_argument("palette has " + std::to_string(palette.size()) + " floats, not a multiple of " +
                                std::to_string(want_pal / sizeof(float)) + " (components x stride)");
  for (std::size_t bytes : {pal_bytes, out_bytes})
    if (bytes > rt_.info().max_alloc_bytes) {
      ClError e("a batch of " + std::to_string(instances) + " instances needs a buffer of " + std::to_string(bytes) + " bytes, but " +
                rt_.info().name + " allows at most " + std::to_string(rt_.info().max_alloc_bytes) +
                " per allocation (CL_DEVICE_MAX_MEM_ALLOC_SIZE): CL_INVALID_BUFFER_SIZE; split the batch");
      e.code = CL_INVALID_BUFFER_SIZE;
      throw e;
    }
  std::vector<float> result(out_bytes / sizeof(float));
  try {
    ::cl::Buffer pal(rt_.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, pal_bytes, const_cast<float*>(palette.data()));
    ::cl::Buffer out(rt_.context(), CL_MEM_WRITE_ONLY, out_bytes);
    ::cl::Event ev = enqueue(method, layout, pal, std::uint32_t(pal_bytes / want_pal), instances, stride, out, tangents, nullptr, format, path);
    rt_.queue().enqueueReadBuffer(out, CL_TRUE, 0, out_bytes, result.data());
    if (kernel_ms && rt_.profiling())
      *kernel_ms = double(ev.getProfilingInfo<CL_PROFILING_COMMAND_END>() - ev.getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-6;
  } catch (const ::cl::Error& e) {
    rt_.fail(e, std::string("skinning a batch with ") + kernel_name(method, path));
  }
  return result;
}

}  // namespace cs::skin
