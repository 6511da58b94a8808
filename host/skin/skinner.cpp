#include "skin/skinner.h"

#include "cl/errors.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace cs::skin {

using cl::ClError;


Skinner::Skinner(Runtime& rt, const RestData& rest) : rt_(rt), rest_(rest) {
  if (rest.vertex_count == 0) throw std::invalid_argument("Skinner: the character has no vertices");
  try {
    // Each stream padded to whole groups of 8 vertices with copies of the last vertex: the small-batch
    // kernels (skin_small.cl) read 8 vertices at a time without a bound per lane.
    const std::size_t padded = (std::size_t(rest.vertex_count) + 7) / 8 * 8;
    auto upload = [&](const auto& v) {
      using T = typename std::decay_t<decltype(v)>::value_type;
      std::vector<T> p = v;
      if (!v.empty()) {
        const std::size_t per = v.size() / rest.vertex_count;
        for (std::size_t k = rest.vertex_count; k < padded; ++k) p.insert(p.end(), v.end() - std::ptrdiff_t(per), v.end());
      }
      device_bytes_ += std::max<std::size_t>(1, p.size()) * sizeof(T);
      return ::cl::Buffer(rt_.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, std::max<std::size_t>(1, p.size()) * sizeof(T),
                          p.empty() ? nullptr : p.data());
    };
    geom_ = upload(rest_.geom);
    joints_ = upload(rest_.joints);
    weights_ = upload(rest_.weights);
    relative_weights_ = upload(rest_.relative_weights);
    tangents_ = rest_.has_tangents ? upload(rest_.tangents) : ::cl::Buffer(rt_.context(), CL_MEM_READ_ONLY, 16);
  } catch (const ::cl::Error& e) {
    rt_.fail(e, "uploading the rest data");
  }
}

std::size_t Skinner::output_floats(Layout layout, std::uint32_t instances, std::uint32_t stride, bool tangents, Format f) const {
  return skin::output_floats(layout, rest_.vertex_count, instances, stride, stream_floats(tangents, f));
}

::cl::Kernel Skinner::kernel(Method method, Layout layout, Format format, bool tangents, ScalePath path, bool small) {
  path = kernel_path(method, path);
  const auto key = std::make_tuple(int(method), int(layout), int(format), tangents, int(path), small);
  if (auto it = kernels_.find(key); it != kernels_.end()) return it->second;
  if (!lanes_) lanes_ = kernel_lanes();
  const KernelBuild b = kernel_build({method, path, layout, format, tangents, rest_.slots, lanes_, small});
  ::cl::Program p = rt_.program(b.program, b.options);
  try {
    ::cl::Kernel k(p, b.entry->name);
    kernels_[key] = k;
    return k;
  } catch (const ::cl::Error& e) {
    rt_.fail(e, std::string("creating kernel ") + b.entry->name);
  }
}

cs_skin_params Skinner::params(std::uint32_t joints, std::uint32_t instances, std::uint32_t stride, bool tangents, Format format) const {
  if (joints == 0) throw std::invalid_argument("a palette needs at least one joint");
  if (instances == 0) throw std::invalid_argument("a batch needs at least one instance");
  if (stride < instances || stride % CS_LANES != 0)
    throw std::invalid_argument("palette stride " + std::to_string(stride) + " must be a multiple of " + std::to_string(CS_LANES) +
                                " and at least the instance count " + std::to_string(instances));
  if (tangents && !rest_.has_tangents) throw std::invalid_argument("tangents requested but the character has none");
  cs_skin_params prm{};
  prm.vertex_count = rest_.vertex_count;
  prm.instance_count = instances;
  prm.joint_count = joints;
  prm.instance_stride = std::uint32_t(instance_stride(rest_.vertex_count, stream_floats(tangents, format)));
  return prm;
}

void Skinner::set_args(::cl::Kernel& k, const ::cl::Buffer& weights, const ::cl::Buffer& palette, const ::cl::Buffer& out) {
  k.setArg(0, geom_);
  k.setArg(1, joints_);
  k.setArg(2, weights);
  k.setArg(3, tangents_);
  k.setArg(4, palette);
  k.setArg(5, out);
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
  ::cl::Kernel k = kernel(method, layout, format, tangents, path, small);  // throws first for a variant there is no kernel for
  const cs_skin_params prm = params(joints, instances, stride, tangents, format);
  const KernelEntry& entry = small ? *small_kernel_entry(method, path) : kernel_entry(method, path);
  try {
    set_args(k, entry.weights == CS_WEIGHTS_RELATIVE ? relative_weights_ : weights_, palette, out);
    k.setArg(6, sizeof(prm), &prm);
    k.setArg(7, rows ? *rows : identity_rows(stride));
    if (small) {  // one work-item per CS_SMALL_VERTICES vertices of one instance
      const std::size_t chunks = (std::size_t(rest_.vertex_count) + CS_SMALL_VERTICES - 1) / CS_SMALL_VERTICES;
      ::cl::Event ev;
      rt_.queue().enqueueNDRangeKernel(k, ::cl::NullRange, ::cl::NDRange(chunks, instances), ::cl::NDRange(1, 1), wait, &ev);
      return ev;
    }
    const std::size_t chunks = (std::size_t(rest_.vertex_count) + CS_WORK_GROUP_VERTICES - 1) / CS_WORK_GROUP_VERTICES;
    // Instance-major output has rows for the real instances only: with 8 lanes, a block's upper half
    // may hold none of them and is not launched. Vertex-major output keeps the padding lanes.
    const std::size_t items = layout == Layout::kInstanceMajor ? (std::size_t(instances) + lanes_ - 1) / lanes_ : stride / lanes_;
    ::cl::Event ev;
    rt_.queue().enqueueNDRangeKernel(k, ::cl::NullRange, ::cl::NDRange(chunks, items), ::cl::NDRange(1, 1), wait, &ev);
    return ev;
  } catch (const ::cl::Error& e) {
    rt_.fail(e, std::string("enqueueing ") + entry.name);
  }
}

::cl::Event Skinner::enqueue_implicit_dlb(const ::cl::Buffer& palette, std::uint32_t joints, std::uint32_t instances, std::uint32_t stride,
                                          const ::cl::Buffer& out) {
  const cs_skin_params prm = params(joints, instances, stride, false, Format::kF32);
  if (!implicit_()) {
    ::cl::Program p = rt_.program("skin_implicit", "-DCS_MAXINF=" + std::to_string(rest_.slots));
    try {
      implicit_ = ::cl::Kernel(p, "skin_dlb_implicit");
    } catch (const ::cl::Error& e) {
      rt_.fail(e, "creating kernel skin_dlb_implicit");
    }
  }
  try {
    set_args(implicit_, weights_, palette, out);
    implicit_.setArg(6, prm.vertex_count);
    implicit_.setArg(7, prm.joint_count);
    ::cl::Event ev;
    rt_.queue().enqueueNDRangeKernel(implicit_, ::cl::NullRange, ::cl::NDRange(CS_LANES, rest_.vertex_count, stride / CS_LANES),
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
