/* Roofline probes, run beside the skinning kernels on the same device.
 *   probe_write: each work-item stores CS_PROBE_CHUNK float16 values (64 B each) to a contiguous
 *                range: the device's write bandwidth through OpenCL.
 *   probe_write_nt_lanes: non-temporal stores in the instance-major output's pattern (16 streams).
 *   probe_fma:   each work-item runs `iters` rounds of CS_FMA_CHAINS independent float16 FMA chains: peak
 *                float32 FMA throughput (2 flops per lane per FMA).
 * Work-groups of one work-item, like the skinning kernels. */
#define CS_PROBE_CHUNK 256
/* Without AVX-512, clang warns at every float16 argument that its ABI differs (-Wpsabi) and PoCL
 * prints "N warnings generated." to the program's stderr: the values never cross a real call. */
#ifdef __clang__
#pragma clang diagnostic ignored "-Wpsabi"
#endif

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void probe_write(global float* out, float seed) {
  global float* o = out + (size_t)get_global_id(0) * CS_PROBE_CHUNK * 16;
  float16 v = (float16)(seed);
  for (int k = 0; k < CS_PROBE_CHUNK; ++k) {
    vstore16(v, k, o);
    v += 1.0f;
  }
}

/* The same with non-temporal stores (clang's __builtin_nontemporal_store), which bypass the caches. */
kernel __attribute__((reqd_work_group_size(1, 1, 1))) void probe_write_nt(global float* out, float seed) {
  global float16* o = (global float16*)(out + (size_t)get_global_id(0) * CS_PROBE_CHUNK * 16);
  float16 v = (float16)(seed);
  for (int k = 0; k < CS_PROBE_CHUNK; ++k) {
#ifdef __clang__
    __builtin_nontemporal_store(v, o + k);
#else
    o[k] = v;
#endif
    v += 1.0f;
  }
}

/* The instance-major store pattern: work-item (c, b) writes run c of 16 streams (block b), one 64-byte
 * line to each in turn, as a skinning work-item writes its 16 instances' runs of CS_PROBE_RUN floats
 * (128 vertices x 6 floats); `stride` floats between streams. */
#define CS_PROBE_RUN 768
kernel __attribute__((reqd_work_group_size(1, 1, 1))) void probe_write_nt_lanes(global float* out, uint stride, float seed) {
  global float* base = out + (size_t)get_global_id(1) * 16 * stride + (size_t)get_global_id(0) * CS_PROBE_RUN;
  float16 v = (float16)(seed);
  for (int g = 0; g < CS_PROBE_RUN; g += 16) {
    for (int l = 0; l < 16; ++l) {
#ifdef __clang__
      __builtin_nontemporal_store(v, (global float16*)(base + (size_t)l * stride + g));
#else
      vstore16(v, 0, base + (size_t)l * stride + g);
#endif
      v += 1.0f;
    }
  }
}

/* CS_FMA_CHAINS independent accumulators: enough to cover the FMA latency times the FMA pipes, and few
 * enough to stay in registers. The host builds 3, 6 and 12 and keeps the fastest (12 float16 are 12 zmm on
 * AVX-512, 6 are 12 ymm on AVX2, 3 are 12 xmm on SSE). The fixed 8 chains this probe had before are 16
 * ymm on AVX2, which with the two constants spill (3 stack slots and 17 register moves per round): on a
 * 2-core AMD EPYC Zen 2 they read 89 GFLOP/s where 6 chains read 165, Zen 2's 32 flops per cycle per
 * core at the 2.5 GHz a chain of dependent adds measures (a C loop of 12 ymm chains per thread: 150-160). */
#ifndef CS_FMA_CHAINS
#define CS_FMA_CHAINS 6
#endif
kernel __attribute__((reqd_work_group_size(1, 1, 1))) void probe_fma(global float* out, uint iters, float seed) {
  float16 a[CS_FMA_CHAINS];
  _Pragma("unroll") for (int j = 0; j < CS_FMA_CHAINS; ++j) a[j] = (float16)(seed + (float)j);
  const float16 m = (float16)(0.999999f), c = (float16)(1e-7f);
  for (uint k = 0; k < iters; ++k) {
    _Pragma("unroll") for (int j = 0; j < CS_FMA_CHAINS; ++j) a[j] = fma(a[j], m, c);
  }
  float16 s = a[0];
  _Pragma("unroll") for (int j = 1; j < CS_FMA_CHAINS; ++j) s += a[j];
  vstore16(s, get_global_id(0), out);
}
