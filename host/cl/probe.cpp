#include "cl/probe.h"


namespace cs::cl {

namespace {
double seconds(const ::cl::Event& e) {
  return double(e.getProfilingInfo<CL_PROFILING_COMMAND_END>() - e.getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-9;
}
// The fastest device seconds of `repeats` launches, after one untimed launch (it touches the pages).
// A probe measures a ceiling, and the shared machine's swings can only slow a launch, so the fastest
// launch is the estimate (a median of 3 read half the FMA rate and half the 16-stream bandwidth in
// one run, which put kernels at 87-95 % of a "roofline" they had run at 60 % of minutes before).
double fastest_seconds(Runtime& rt, const ::cl::Kernel& k, const ::cl::NDRange& global, const ::cl::NDRange& local, int repeats) {
  double best = 0;
  for (int n = 0; n <= repeats; ++n) {
    ::cl::Event e;
    rt.queue().enqueueNDRangeKernel(k, ::cl::NullRange, global, local, nullptr, &e);
    e.wait();
    const double s = seconds(e);
    if (n && (best == 0 || s < best)) best = s;
  }
  return best;
}
}  // namespace

Roofline measure_roofline(Runtime& rt, std::size_t bytes, int repeats) {
  Roofline r;
  try {
    ::cl::Program p = rt.program("probe", "");
    const std::size_t chunk = 256 * 16 * sizeof(float);
    const std::size_t items = std::max<std::size_t>(1, bytes / chunk);
    // Memory like the skinning outputs' (huge pages on host-unified devices).
    ::cl::Buffer out = rt.output_buffer(items * chunk, CL_MEM_WRITE_ONLY);
    for (const char* name : {"probe_write", "probe_write_nt"}) {
      ::cl::Kernel w(p, name);
      w.setArg(0, out);
      w.setArg(1, 1.0f);
      (name[11] == 0 ? r.write_bytes_per_s : r.write_nt_bytes_per_s) =
          double(items * chunk) / fastest_seconds(rt, w, ::cl::NDRange(items), ::cl::NDRange(1), repeats);
    }
    // Blocks of 16 streams of 40 runs (a 5000-vertex instance: 120 KB) in the same buffer, 1921 lines
    // apart (odd, as instance_stride() gives) and 1920 (even). Only the runs count as bytes written.
    const cl_uint run = 768, runs = 40;
    for (const cl_uint lines : {1921u, 1920u}) {
      const cl_uint stride = lines * 16;
      const std::size_t blocks = std::max<std::size_t>(1, items * chunk / (std::size_t(16) * stride * sizeof(float)));
      ::cl::Kernel w(p, "probe_write_nt_lanes");
      w.setArg(0, out);
      w.setArg(1, stride);
      w.setArg(2, 1.0f);
      (lines % 2 ? r.write_nt_lanes_bytes_per_s : r.write_nt_lanes_even_bytes_per_s) =
          double(blocks) * 16 * run * runs * sizeof(float) / fastest_seconds(rt, w, ::cl::NDRange(runs, blocks), ::cl::NDRange(1, 1), repeats);
    }
    // The fastest of 3, 6 and 12 accumulator chains (probe.cl): the count that covers the FMA latency
    // without spilling depends on the vector registers (SSE, AVX2, AVX-512), so it is measured.
    const std::size_t fitems = std::size_t(rt.info().compute_units) * 64;
    ::cl::Buffer fout(rt.context(), CL_MEM_WRITE_ONLY, fitems * 16 * sizeof(float));
    for (const cl_uint chains : {3u, 6u, 12u}) {
      const cl_uint iters = 160000 / chains;
      ::cl::Kernel f(rt.program("probe", "-DCS_FMA_CHAINS=" + std::to_string(chains)), "probe_fma");
      f.setArg(0, fout);
      f.setArg(1, iters);
      f.setArg(2, 0.5f);
      const double flops = double(fitems) * iters * chains * 16 * 2 /
                           fastest_seconds(rt, f, ::cl::NDRange(fitems), ::cl::NDRange(1), repeats);
      if (flops > r.flops_per_s) {
        r.flops_per_s = flops;
        r.fma_chains = int(chains);
      }
    }
  } catch (const ::cl::Error& e) {
    rt.fail(e, "running the roofline probes");
  }
  return r;
}

}  // namespace cs::cl
