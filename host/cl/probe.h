// Roofline probes on an OpenCL device (kernels/probe.cl): write bandwidth and peak FMA throughput,
// measured from profiling events (the fastest of `repeats` runs: a probe measures a ceiling).
#pragma once

#include "cl/runtime.h"

namespace cs::cl {

struct Roofline {
  double write_bytes_per_s{0};     // through OpenCL float16 stores
  double write_nt_bytes_per_s{0};  // the same with non-temporal stores
  // Non-temporal stores in the instance-major pattern: 16 streams (a work-item's 16 instances), one
  // line to each in turn, an odd number of lines apart (as instance_stride() places the instances),
  // and the same an even number apart. Even strides lose about a quarter on some machines (this one);
  // neither is part of the roofline.
  double write_nt_lanes_bytes_per_s{0};
  double write_nt_lanes_even_bytes_per_s{0};
  double flops_per_s{0};        // float32, FMA = 2 flops
  int fma_chains{0};            // the probe's accumulator chains that gave flops_per_s
};

// bytes: size of the written buffer (default 512 MiB, about a 4096-instance frame).
Roofline measure_roofline(Runtime& rt, std::size_t bytes = std::size_t(512) << 20, int repeats = 5);

// The skinning roofline in vertices per second: min(bandwidth / bytes_per_vertex, flops / flops_per_vertex),
// with the better of the two store kinds.
inline double roofline_vertices_per_s(const Roofline& r, double bytes_per_vertex, double flops_per_vertex) {
  const double bw = r.write_nt_bytes_per_s > r.write_bytes_per_s ? r.write_nt_bytes_per_s : r.write_bytes_per_s;
  const double mem = bw / bytes_per_vertex, fma = r.flops_per_s / flops_per_vertex;
  return mem < fma ? mem : fma;
}

}  // namespace cs::cl
