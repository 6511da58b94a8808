/* crowdskin kernels: build options, lane vector types, 3-vectors, the arithmetic ISA seams and rest-data access. */
#ifndef CROWDSKIN_KERNELS_COMMON_H
#define CROWDSKIN_KERNELS_COMMON_H

#include "abi.h"


/* Without AVX-512, clang warns at every float16 argument of a helper that its ABI differs (-Wpsabi)
 * and PoCL prints "N warnings generated." to the program's stderr; the helpers are all inlined. */
#ifdef __clang__
#pragma clang diagnostic ignored "-Wpsabi"
#endif

#ifndef CS_VEC
#define CS_VEC 16
#endif
#if CS_VEC != 16 && CS_VEC != 8
#error "CS_VEC must be 16 or 8"
#endif
#ifndef CS_MAXINF
#define CS_MAXINF 4
#endif
#ifndef CS_LAYOUT
#define CS_LAYOUT CS_LAYOUT_INSTANCE_MAJOR
#endif
#ifndef CS_FORMAT
#define CS_FORMAT CS_FORMAT_F32
#endif
#ifndef CS_TANGENTS
#define CS_TANGENTS 0
#endif
/* S, the floats per output vertex, a compile-time constant so the staged tile is indexed statically. */
#if CS_FORMAT == CS_FORMAT_OCT16
#define CS_S CS_STREAM_FLOATS_OCT16
#elif CS_FORMAT == CS_FORMAT_F16
#define CS_S CS_STREAM_FLOATS_F16
#elif CS_TANGENTS
#define CS_S CS_STREAM_FLOATS_TANGENTS
#else
#define CS_S CS_STREAM_FLOATS
#endif
/* Instance-major output is staged CS_TILE_VERTICES vertices at a time (store.h): T * S must fill whole
 * 16-float lines, so that every tile starts 64-byte aligned for streaming stores. */
#if CS_S == CS_STREAM_FLOATS_F16
#define CS_TILE_VERTICES 16
#else
#define CS_TILE_VERTICES 8
#endif
#if (CS_TILE_VERTICES * CS_S) % 16 != 0 || CS_WORK_GROUP_VERTICES % CS_TILE_VERTICES != 0 || CS_S >= 16
#error "CS_TILE_VERTICES must fill whole 16-float lines and divide CS_WORK_GROUP_VERTICES, and a vertex must have fewer than 16 values"
#endif

/* Every helper is force-inlined: PoCL leaves plain `inline` functions as calls, which pass the
 * float16 arrays through memory. */
#define CS_INLINE inline __attribute__((always_inline))

#if CS_VEC == 16
typedef float16 lf;
typedef int16 li;
typedef uint16 lu;
#define CS_VLOAD vload16
#define CS_VSTORE vstore16
#define CS_VSTORE_HALF_RTE vstore_half16_rte
#define as_lf as_float16
#define as_li as_int16
#define convert_lu convert_uint16
#define convert_li_rte convert_int16_rte
#else
typedef float8 lf;
typedef int8 li;
typedef uint8 lu;
#define CS_VLOAD vload8
#define CS_VSTORE vstore8
#define CS_VSTORE_HALF_RTE vstore_half8_rte
#define as_lf as_float8
#define as_li as_int8
#define convert_lu convert_uint8
#define convert_li_rte convert_int8_rte
#endif

/* Three lane vectors: one 3-vector per instance. */
typedef struct {
  lf x, y, z;
} v3;

CS_INLINE v3 mk3(lf x, lf y, lf z) {
  v3 r;
  r.x = x;
  r.y = y;
  r.z = z;
  return r;
}
CS_INLINE v3 splat3(float x, float y, float z) { return mk3((lf)(x), (lf)(y), (lf)(z)); }
CS_INLINE v3 add3(v3 a, v3 b) { return mk3(a.x + b.x, a.y + b.y, a.z + b.z); }
CS_INLINE v3 scale3(v3 a, lf s) { return mk3(a.x * s, a.y * s, a.z * s); }
CS_INLINE v3 cross3(v3 a, v3 b) { return mk3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x); }
CS_INLINE lf dot3(v3 a, v3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
/* ISA seams of the arithmetic. Reciprocal (square root) estimates: AVX-512's 14-bit vrsqrt14ps /
 * vrcp14ps, AVX's 12-bit vrsqrtps / vrcpps, elsewhere native_ (PoCL lowers native_rsqrt to a square
 * root and a divide, which cost more than the rest of a DLB vertex). any() of a lane mask and
 * rounding to int likewise, where PoCL's generic lowering is long. */
#if CS_VEC == 16 && defined(__AVX512F__) && defined(__clang__)
CS_INLINE lf rsqrt_est(lf x) { return __builtin_ia32_rsqrt14ps512_mask(x, (lf)(0.0f), (ushort)0xffff); }
CS_INLINE lf recip_est(lf x) { return __builtin_ia32_rcp14ps512_mask(x, (lf)(0.0f), (ushort)0xffff); }
/* any(m) as one vpcmpd + kortest: PoCL's any() extracts the 16 sign bits one by one. */
CS_INLINE int any_lane(li m) { return __builtin_ia32_cmpd512_mask(m, (li)(0), 4, (ushort)0xffff) != 0; }
CS_INLINE int any_lane_dq(li m) { return any_lane(m); }
/* float -> int rounded to nearest even in one vcvtps2dq (the default MXCSR rounding). */
CS_INLINE li round_int(lf x) { return __builtin_ia32_cvtps2dq512_mask(x, (li)(0), (ushort)0xffff, 4); }
#elif defined(__AVX__) && defined(__clang__)
/* AVX without AVX-512: the 256-bit estimates on each half of a float16 (12 bits, refined below). */
#ifdef __AVX512VL__
CS_INLINE float8 rsqrt_est8(float8 x) { return __builtin_ia32_rsqrt14ps256_mask(x, (float8)(0.0f), (uchar)0xff); }
CS_INLINE float8 recip_est8(float8 x) { return __builtin_ia32_rcp14ps256_mask(x, (float8)(0.0f), (uchar)0xff); }
#else
CS_INLINE float8 rsqrt_est8(float8 x) { return __builtin_ia32_rsqrtps256(x); }
CS_INLINE float8 recip_est8(float8 x) { return __builtin_ia32_rcpps256(x); }
#endif
CS_INLINE int8 round_int8(float8 x) { return __builtin_ia32_cvtps2dq256(x); }
#if CS_VEC == 8
CS_INLINE lf rsqrt_est(lf x) { return rsqrt_est8(x); }
CS_INLINE lf recip_est(lf x) { return recip_est8(x); }
CS_INLINE li round_int(lf x) { return round_int8(x); }
#else
CS_INLINE lf rsqrt_est(lf x) { return (lf)(rsqrt_est8(x.lo), rsqrt_est8(x.hi)); }
CS_INLINE lf recip_est(lf x) { return (lf)(recip_est8(x.lo), recip_est8(x.hi)); }
CS_INLINE li round_int(lf x) { return (li)(round_int8(x.lo), round_int8(x.hi)); }
#endif
/* any() of a mask: vmovmskps of each half in the dual quaternion blend (any_lane_dq); PoCL's any()
 * in the matrix paths (any_lane), where vmovmskps measured slower (docs/PERFORMANCE.md). */
CS_INLINE int any_lane(li m) { return any(m); }
#if CS_VEC == 8
CS_INLINE int any_lane_dq(li m) { return __builtin_ia32_movmskps256(as_float8(m)) != 0; }
#else
CS_INLINE int any_lane_dq(li m) { return (__builtin_ia32_movmskps256(as_float8(m.lo)) | __builtin_ia32_movmskps256(as_float8(m.hi))) != 0; }
#endif
#else
CS_INLINE li round_int(lf x) { return convert_li_rte(x); }
CS_INLINE lf rsqrt_est(lf x) { return native_rsqrt(x); }
CS_INLINE lf recip_est(lf x) { return native_recip(x); }
CS_INLINE int any_lane(li m) { return any(m); }
CS_INLINE int any_lane_dq(li m) { return any(m); }
#endif
/* 1/sqrt(x) and 1/x: the estimate refined by one Newton step (below float's rounding). */
CS_INLINE lf rsqrt_nr(lf x) {
  const lf y = rsqrt_est(x);
  return y * fma(-0.5f * x * y, y, 1.5f);
}
CS_INLINE lf recip_nr(lf x) {
  const lf y = recip_est(x);
  return y * fma(-x, y, 2.0f);
}
CS_INLINE v3 normalize3(v3 a) { return scale3(a, rsqrt_nr(dot3(a, a))); }

/* Rest data (abi.h) and palette entries, uniform across a work-item's lanes. */
CS_INLINE v3 rest_position(global const float* geom, uint v) {
  global const float* g = geom + (size_t)v * CS_GEOM_FLOATS;
  return splat3(g[0], g[1], g[2]);
}
CS_INLINE v3 rest_normal(global const float* geom, uint v) {
  global const float* g = geom + (size_t)v * CS_GEOM_FLOATS;
  return splat3(g[3], g[4], g[5]);
}
CS_INLINE void rest_tangent(global const float* tang, const cs_skin_params prm, uint v, v3* t, lf* tw) {
  if (CS_TANGENTS) {
    global const float* g = tang + (size_t)v * 4;
    *t = splat3(g[0], g[1], g[2]);
    *tw = (lf)(g[3]);
  } else {
    *t = splat3(0.0f, 0.0f, 0.0f);
    *tw = (lf)(0.0f);
  }
}

/* Component `offset` of joint j's palette entry for the lanes from i0 (component offset + c is
 * c * CS_LANES floats on). */
CS_INLINE global const float* palette_at(global const float* pal, uint comps, uint offset, uint joints, uint j, uint i0) {
  return pal + cs_palette_index(j, offset, i0, comps, joints);
}

/* Every skinning entry point's arguments (skin.cl and skin_small.cl): the rest streams of the
 * meshes the launch covers, the palettes, the output, the chunk table with the launch's range of it,
 * and the row list (instance-major: the output row of each lane, so that a batch's lanes may skin any
 * subset of its instances and leave the others' rows untouched). pal, chunks and rows may be one
 * buffer (the Service's frame buffer). */
#define CS_KERNEL_ARGS                                                                                        \
  global const float *geom, global const ushort *joints, global const float *weights, global const float *tang, \
      global const float *pal, global float *out, global const cs_chunk *chunks, const uint first_chunk,      \
      const uint chunk_count, global const uint *rows

/* The chunk of work-item `item`: the last of the launch's chunks whose item_begin <= item. */
CS_INLINE cs_chunk find_chunk(global const cs_chunk* chunks, uint first, uint count, uint item) {
  uint lo = first, hi = first + count;
  while (hi - lo > 1) {
    const uint mid = lo + (hi - lo) / 2;
    if (chunks[mid].item_begin <= item) lo = mid;
    else hi = mid;
  }
  return chunks[lo];
}

/* An entry point's prologue: its chunk's sizes (prm), the buffers moved to the chunk's mesh, palettes,
 * rows and output, and the work-item's lane block and vertex chunk within it. */
#define CS_BIND_CHUNK                                                                         \
  const uint item_ = get_global_id(0);                                                        \
  const cs_chunk chunk_ = find_chunk(chunks, first_chunk, chunk_count, item_);                \
  const cs_skin_params prm = chunk_.prm;                                                      \
  geom += (size_t)chunk_.rest_base * CS_GEOM_FLOATS;                                          \
  joints += (size_t)chunk_.rest_base * CS_MAXINF;                                             \
  weights += (size_t)chunk_.rest_base * CS_MAXINF;                                            \
  tang += (size_t)chunk_.rest_base * 4;                                                       \
  pal += chunk_.palette_base;                                                                 \
  out += chunk_.out_base;                                                                     \
  rows += chunk_.rows_base;                                                                   \
  const uint block_ = (item_ - chunk_.item_begin) / chunk_.vertex_chunks;                     \
  const uint vchunk_ = (item_ - chunk_.item_begin) % chunk_.vertex_chunks;

#endif
