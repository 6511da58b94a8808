/* crowdskin skinning kernels: LBS, DLB (per-vertex antipodality or precomputed signs), two-phase DLB.
 *
 * One work-item skins one vertex for CS_VEC instances at once with explicit float16 (CS_VEC 16)
 * or float8 (CS_VEC 8) arithmetic: rest data and joint indices are uniform across the lanes,
 * palettes are joint-major with instances innermost in blocks of CS_LANES (16, see abi.h), so every
 * palette component is one contiguous vload16, or one half of a block's row for float8.
 * NDRange: (ceil(vertex_count / CS_WORK_GROUP_VERTICES), palette_stride / CS_VEC; ceil(instance_count
 * / CS_VEC) for instance-major output, which has no padding rows), local size
 * (1, 1): a work-item loops over CS_WORK_GROUP_VERTICES consecutive vertices of the same CS_VEC
 * instances. Vertex chunks are the fastest-varying dimension, so consecutive work-groups use the
 * same instance block and its (tiled, contiguous) palette stays in L1/L2 instead of being reloaded
 * from memory by every work-group. Work-groups of one work-item: PoCL's work-item loops around
 * explicit float16 code measured 2x slower.
 *
 * Build options: -DCS_VEC=16|8 (lanes per work-item: 16 unless CROWDSKIN_KERNEL_LANES=8, see
 * cs::cl::kernel_lanes; float8 measured no faster even on AVX2, where a float16 value takes two
 * registers and the blend spills), -DCS_MAXINF=4|8 (influence slots per vertex), -DCS_LAYOUT=0|1 (output layout),
 * -DCS_FORMAT (output format, abi.h), -DCS_TANGENTS=0|1 (tangent stream; must match prm.flags).
 * Every kernel follows the double-precision reference in host/ref (same fallbacks).
 */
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
/* Instance-major output is staged CS_TILE_VERTICES vertices at a time: 8, or 16 for f16 (T * S must
 * be a multiple of 16 so that every tile starts 64-byte aligned for the streaming stores, and
 * CS_WORK_GROUP_VERTICES a multiple of T), and written a group of 16 staged values at a time (see
 * CS_CHUNK). When each tile was written in one burst, 8 vertices measured 1.12x the speed of 32 (paired
 * launches, DLB at 4096 instances); with the groups written as they complete, 8 and 16 read the same. */
#if CS_S == CS_STREAM_FLOATS_F16
#define CS_TILE_VERTICES 16
#else
#define CS_TILE_VERTICES 8
#endif
#if (CS_TILE_VERTICES * CS_S) % 16 != 0 || CS_WORK_GROUP_VERTICES % CS_TILE_VERTICES != 0 || CS_S >= 16
#error "CS_TILE_VERTICES must fill whole 16-float lines and divide CS_WORK_GROUP_VERTICES, and a vertex must have fewer than 16 values"
#endif

/* Every helper is force-inlined: PoCL leaves plain `inline` functions as calls, which pass the
 * float16 arrays through memory (measured: 3x slower). */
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

/* A vector store that bypasses the caches where the compiler can say so (the output is written once
 * and read by someone else; measured 2x the bandwidth of normal stores here). `p` must be aligned
 * to the vector (64 or 32 bytes). */
CS_INLINE void store_stream(lf v, global float* p) {
#ifdef __clang__
  __builtin_nontemporal_store(v, (global lf*)p);
#else
  CS_VSTORE(v, 0, p);
#endif
}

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
/* Reciprocal (square root) estimates: on AVX-512 the 14-bit vrsqrt14ps / vrcp14ps, on AVX the 12-bit
 * vrsqrtps / vrcpps, elsewhere the device's native_ functions (PoCL lowers native_rsqrt to vsqrtps +
 * vdivps: about 20 cycles of the divider per vector, measured to cost more than the rest of the DLB
 * vertex). */
#if CS_VEC == 16 && defined(__AVX512F__) && defined(__clang__)
CS_INLINE lf rsqrt_est(lf x) { return __builtin_ia32_rsqrt14ps512_mask(x, (lf)(0.0f), (ushort)0xffff); }
CS_INLINE lf recip_est(lf x) { return __builtin_ia32_rcp14ps512_mask(x, (lf)(0.0f), (ushort)0xffff); }
/* any(m) as one vpcmpd + kortest: PoCL's any() extracts the 16 sign bits one by one (about 40
 * instructions, measured in the disassembly). */
CS_INLINE int any_lane(li m) { return __builtin_ia32_cmpd512_mask(m, (li)(0), 4, (ushort)0xffff) != 0; }
CS_INLINE int any_lane_dq(li m) { return any_lane(m); }
/* float -> int rounded to nearest even in one vcvtps2dq (the default MXCSR rounding). */
CS_INLINE li round_int(lf x) { return __builtin_ia32_cvtps2dq512_mask(x, (li)(0), (ushort)0xffff, 4); }
#elif defined(__AVX__) && defined(__clang__)
/* AVX without AVX-512: the 256-bit estimates, on each half of a float16, and one Newton step as
 * above (12 bits -> about 2e-7 relative; validate reads the same errors as with native_rsqrt).
 * Paired launches on AMD EPYC Zen 2 against native_rsqrt / native_recip and convert_int16_rte:
 * DLB 1.01-1.03, LBS 1.03-1.04, dlb-scale 1.04, oct16 1.29. */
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
/* any() of a mask: a vmovmskps of each half in the dual quaternion blend (any_lane_dq), PoCL's any()
 * in the matrix paths (any_lane). Paired launches on AMD EPYC Zen 2 at 4096 instances, with vmovmskps
 * in the blend only: DLB 1.03-1.07, dlb-precomputed 1.06-1.09, dlb-scale 1.05, LBS 1.00 (untouched);
 * vmovmskps in the LBS normal's fallback test too read LBS 0.88-0.89 (why was not found). */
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
/* 1/sqrt(x) and 1/x: the estimate refined by one Newton step (2^-14 -> about 1e-8 relative, below
 * float's rounding), instead of sqrt + divide. */
CS_INLINE lf rsqrt_nr(lf x) {
  const lf y = rsqrt_est(x);
  return y * fma(-0.5f * x * y, y, 1.5f);
}
CS_INLINE lf recip_nr(lf x) {
  const lf y = recip_est(x);
  return y * fma(-x, y, 2.0f);
}
CS_INLINE v3 normalize3(v3 a) { return scale3(a, rsqrt_nr(dot3(a, a))); }

/* ------------------------------------------------------------------ rest data */

CS_INLINE v3 rest_position(global const float* geom, uint v) {
  global const float* g = geom + (size_t)v * CS_GEOM_FLOATS;
  return splat3(g[0], g[1], g[2]);
}
CS_INLINE v3 rest_normal(global const float* geom, uint v) {
  global const float* g = geom + (size_t)v * CS_GEOM_FLOATS;
  return splat3(g[3], g[4], g[5]);
}

/* ------------------------------------------------------------------ dual quaternion blend */

/* A compiler barrier on x86 CPUs with AVX but not AVX-512: memory is read again after it. In the
 * blend it makes the sums load each palette component again (from L1, or as an FMA's memory operand)
 * instead of keeping the values loaded for the sign dots: with 16 ymm registers clang kept them by
 * spilling each to the stack and reloading it (a store and a load more per value; 447 instructions
 * per 16-lane vertex against 405). AVX-512 (32 registers) and other devices keep the values: the
 * spills it removes were seen on AVX2, and no AVX-512 machine was at hand to measure it on. */
#if defined(__clang__) && defined(__x86_64__) && defined(__AVX__) && !defined(__AVX512F__)
#define CS_RELOAD_BARRIER() __asm__ volatile("" ::: "memory")
#else
#define CS_RELOAD_BARRIER()
#endif

/* Component `offset` of joint j's palette entry (comps floats per joint) for instance i0; component
 * offset + c is c * CS_LANES floats on. The palette is joint-major in blocks of CS_LANES instances. */
CS_INLINE global const float* palette_at(global const float* pal, uint comps, uint offset, uint joints, uint j, uint i0) {
  return pal + (((size_t)(i0 / CS_LANES) * joints + j) * comps + offset) * CS_LANES + i0 % CS_LANES;
}
CS_INLINE void load_dq(global const float* pal, uint comps, uint offset, uint joints, uint j, uint i0, lf q[8]) {
  global const float* p = palette_at(pal, comps, offset, joints, j, i0);
  _Pragma("unroll") for (int c = 0; c < 8; ++c) q[c] = CS_VLOAD(0, p + c * CS_LANES);
}

/* b = DLB of the vertex's influences (Eq. 11), NOT normalised, with Algorithm 2 signs when per_vertex,
 * else the palette's signs; returns k = 2 / |b0|^2, the factor dq_point and dq_rotate apply instead of
 * normalising b: every term of Algorithm 1 is a product of two components of b / |b0|, so scaling
 * the sum once by 1 / |b0|^2 is the same transform without a square root and 8 multiplies. For the
 * same reason b may be scaled by any factor: with `relative` weights (w_k / w_0, abi.h) b is the blend
 * divided by w_0 and slot 0 needs no multiplies. Degenerate lanes (|b0| <= CS_DEGENERATE_BLEND *
 * sum |w|, scaled alike) take slot 0's transform, selected only when a lane needs it. */
CS_INLINE lf blend_dq(global const float* pal, uint comps, uint offset, uint pjoints, global const float* geom,
                      global const ushort* joints, global const float* weights, uint v, uint i0, int per_vertex, int relative,
                      lf b[8]) {
  global const ushort* jv = joints + (size_t)v * CS_MAXINF;
  global const float* wv = weights + (size_t)v * CS_MAXINF;
  lf q0[8];
  load_dq(pal, comps, offset, pjoints, jv[0], i0, q0);
  if (relative) {
    _Pragma("unroll") for (int c = 0; c < 8; ++c) b[c] = q0[c];
  } else {
    const float w0 = wv[0];
    _Pragma("unroll") for (int c = 0; c < 8; ++c) b[c] = q0[c] * w0;
  }
  /* Algorithm 2's signs first, then the sums: every influence's loads and sign dot are independent
   * of the others, so the last influence's no longer waits behind the first ones' sums, and the
   * dots and |b|^2 are two pairs each (shorter chains). -w where q0 . q < 0, as the sign bit of the
   * dot product xored in (one vpternlogd instead of a compare and a masked xor). The first pair
   * starts from +0 so that the dot is never -0: a zero dot product (not < 0) keeps w, as in the
   * reference. Paired launches on AMD EPYC Zen 2 (DLB, 4096 instances): the pairs 1.04, with the
   * signs first 1.06, with CS_RELOAD_BARRIER as well 1.11 (see docs/PERFORMANCE.md). */
  lf wk[CS_MAXINF];
  _Pragma("unroll") for (int k = 1; k < CS_MAXINF; ++k) {
    wk[k] = (lf)(wv[k]);
    if (per_vertex) {
      global const float* p = palette_at(pal, comps, offset, pjoints, jv[k], i0);
      const lf d = fma(q0[1], CS_VLOAD(0, p + CS_LANES), fma(q0[0], CS_VLOAD(0, p), (lf)(0.0f))) +
                   fma(q0[3], CS_VLOAD(0, p + 3 * CS_LANES), q0[2] * CS_VLOAD(0, p + 2 * CS_LANES));
      wk[k] = as_lf(as_li(wk[k]) ^ (as_li(d) & (li)(0x80000000)));
    }
  }
  if (per_vertex) CS_RELOAD_BARRIER();
  _Pragma("unroll") for (int k = 1; k < CS_MAXINF; ++k) {
    lf q[8];
    load_dq(pal, comps, offset, pjoints, jv[k], i0, q);
    _Pragma("unroll") for (int c = 0; c < 8; ++c) b[c] = fma(q[c], wk[k], b[c]);
  }
  lf n2 = fma(b[1], b[1], b[0] * b[0]) + fma(b[3], b[3], b[2] * b[2]);
  /* (CS_DEGENERATE_BLEND * sum |w|)^2, from the host: summing |w| here took a dozen scalar and
   * broadcast instructions per vertex. */
  const li degenerate = !(n2 > (lf)(geom[(size_t)v * CS_GEOM_FLOATS + (relative ? CS_GEOM_THRESHOLD_RELATIVE : CS_GEOM_THRESHOLD)]));
  if (any_lane_dq(degenerate)) {
    _Pragma("unroll") for (int c = 0; c < 8; ++c) b[c] = select(b[c], q0[c], degenerate);
    n2 = select(n2, q0[0] * q0[0] + q0[1] * q0[1] + q0[2] * q0[2] + q0[3] * q0[3], degenerate);
  }
  return 2.0f * recip_nr(n2);
}

/* Algorithm 1 with Lemma 4 for b = |b0| (d0 + a0, de + ae) and k = 2 / |b0|^2:
 * v' = v + k [d0 x (d0 x v + a0 v) + a0 de - ae d0 + d0 x de]
 *    = v + k [d0 x (d0 x v + a0 v + de) + a0 de - ae d0]   (the cross product is linear: one fewer),
 * with the additions folded into the FMA chains. */
CS_INLINE v3 dq_point(const lf b[8], lf k, v3 p) {
  const v3 d0 = mk3(b[0], b[1], b[2]), de = mk3(b[4], b[5], b[6]);
  const lf a0 = b[3], ae = b[7];
  /* w = d0 x p + a0 p + de */
  const v3 w = mk3(fma(p.x, a0, fma(d0.y, p.z, fma(-d0.z, p.y, de.x))), fma(p.y, a0, fma(d0.z, p.x, fma(-d0.x, p.z, de.y))),
                   fma(p.z, a0, fma(d0.x, p.y, fma(-d0.y, p.x, de.z))));
  /* s = d0 x w + a0 de - ae d0 */
  const v3 s = mk3(fma(d0.y, w.z, fma(-d0.z, w.y, fma(de.x, a0, -ae * d0.x))),
                   fma(d0.z, w.x, fma(-d0.x, w.z, fma(de.y, a0, -ae * d0.y))),
                   fma(d0.x, w.y, fma(-d0.y, w.x, fma(de.z, a0, -ae * d0.z))));
  return mk3(fma(s.x, k, p.x), fma(s.y, k, p.y), fma(s.z, k, p.z));
}
CS_INLINE v3 dq_rotate(const lf b[8], lf k, v3 n) {
  const v3 d0 = mk3(b[0], b[1], b[2]);
  const v3 u = cross3(d0, n);
  const v3 r = cross3(d0, mk3(fma(n.x, b[3], u.x), fma(n.y, b[3], u.y), fma(n.z, b[3], u.z)));
  return mk3(fma(r.x, k, n.x), fma(r.y, k, n.y), fma(r.z, k, n.z));
}

/* ------------------------------------------------------------------ matrix blend (LBS, phase one) */

CS_INLINE void load_rows(global const float* pal, uint comps, uint joints, uint j, uint i0, lf m[12]) {
  global const float* p = palette_at(pal, comps, 0, joints, j, i0);
  _Pragma("unroll") for (int c = 0; c < 12; ++c) m[c] = CS_VLOAD(0, p + c * CS_LANES);
}

/* m = sum w_k C_k (3x4 rows); m0 = slot 0's matrix (the heaviest influence, for the fallbacks). */
CS_INLINE void blend_rows(global const float* pal, uint comps, uint pjoints, global const ushort* joints,
                       global const float* weights, uint v, uint i0, lf m[12], lf m0[12]) {
  global const ushort* jv = joints + (size_t)v * CS_MAXINF;
  global const float* wv = weights + (size_t)v * CS_MAXINF;
  load_rows(pal, comps, pjoints, jv[0], i0, m0);
  _Pragma("unroll") for (int c = 0; c < 12; ++c) m[c] = m0[c] * wv[0];
  _Pragma("unroll") for (int k = 1; k < CS_MAXINF; ++k) {
    const float w = wv[k];
    lf q[12];
    load_rows(pal, comps, pjoints, jv[k], i0, q);
    _Pragma("unroll") for (int c = 0; c < 12; ++c) m[c] = fma(q[c], (lf)(w), m[c]);
  }
}

CS_INLINE v3 rows_point(const lf m[12], v3 p) {
  return mk3(fma(m[0], p.x, fma(m[1], p.y, fma(m[2], p.z, m[3]))), fma(m[4], p.x, fma(m[5], p.y, fma(m[6], p.z, m[7]))),
             fma(m[8], p.x, fma(m[9], p.y, fma(m[10], p.z, m[11]))));
}
CS_INLINE v3 rows_vector(const lf m[12], v3 p) {
  return mk3(fma(m[0], p.x, fma(m[1], p.y, m[2] * p.z)), fma(m[4], p.x, fma(m[5], p.y, m[6] * p.z)),
             fma(m[8], p.x, fma(m[9], p.y, m[10] * p.z)));
}
/* cofactor(M) n = n.x (m1 x m2) + n.y (m2 x m0) + n.z (m0 x m1), m_c the columns of the 3x3. */
CS_INLINE v3 rows_cofactor(const lf m[12], v3 n) {
  const v3 c0 = mk3(m[0], m[4], m[8]), c1 = mk3(m[1], m[5], m[9]), c2 = mk3(m[2], m[6], m[10]);
  return add3(add3(scale3(cross3(c1, c2), n.x), scale3(cross3(c2, c0), n.y)), scale3(cross3(c0, c1), n.z));
}
/* A direction through the blended matrix m (the cofactor for normals, m itself for tangents),
 * normalised, falling back to the heaviest influence's matrix m0 and then to the input where it
 * collapses: the reference's rule. The fallback is computed only when some lane needs it (rare:
 * a rank-deficient blend such as the candy wrapper's middle ring). */
#define CS_PICK_DIRECTION(RESULT, TRANSFORM, M, M0, ORIG)                                             \
  {                                                                                                   \
    const v3 x_ = TRANSFORM(M, ORIG);                                                                 \
    const lf lx_ = dot3(x_, x_), lo_ = dot3(ORIG, ORIG);                                              \
    const lf tiny_ = lo_ * (lf)(CS_COLLAPSED_NORMAL * CS_COLLAPSED_NORMAL);                           \
    const li bad_ = !(lx_ > tiny_);                                                                   \
    RESULT = scale3(x_, rsqrt_nr(lx_));                                                               \
    if (any_lane(bad_)) {                                                                             \
      const v3 y_ = TRANSFORM(M0, ORIG);                                                              \
      const lf ly_ = dot3(y_, y_);                                                                    \
      const li orig_ = bad_ & !(ly_ > tiny_);                                                         \
      const v3 yn_ = scale3(y_, rsqrt_nr(ly_));                                                       \
      RESULT = mk3(select(RESULT.x, yn_.x, bad_), select(RESULT.y, yn_.y, bad_), select(RESULT.z, yn_.z, bad_)); \
      RESULT = mk3(select(RESULT.x, ORIG.x, orig_), select(RESULT.y, ORIG.y, orig_), select(RESULT.z, ORIG.z, orig_)); \
    }                                                                                                 \
  }

/* ------------------------------------------------------------------ output */

/* Instance-major output is staged per work-item: a chunk's values go into `tile` (f = vertex in chunk
 * * S + k, one float16 over the lanes per f) and are written per instance as contiguous runs after a
 * 16 x 16 in-register transpose (two 8 x 8 for float8; clang's __builtin_shufflevector). Other compilers store scalars. */
#if CS_LAYOUT == CS_LAYOUT_INSTANCE_MAJOR && defined(__clang__)
#define CS_TILED 1
#define CS_TILE_ARG , tile
#define CS_TILE_PARAM , lf* tile
#else
#define CS_TILED 0
#define CS_TILE_ARG
#define CS_TILE_PARAM
#endif

#if CS_FORMAT == CS_FORMAT_OCT16
/* Octahedral encoding of a unit normal into two snorm16 packed in one word (as float bits). */
CS_INLINE lf oct16(v3 n) {
  const lf inv = recip_nr(fabs(n.x) + fabs(n.y) + fabs(n.z)); /* a unit normal: the sum is in [1, sqrt 3] */
  lf x = n.x * inv, y = n.y * inv;
  const li lower = n.z < 0.0f;
  /* copysign(1 - |y|, x) with integer ops on the sign bit (PoCL's copysign() is a longer sequence). */
  const li sign = (li)(0x80000000);
  const lf fx = as_lf(as_li(fabs(1.0f - fabs(y))) | (as_li(x) & sign));
  const lf fy = as_lf(as_li(fabs(1.0f - fabs(x))) | (as_li(y) & sign));
  x = select(x, fx, lower);
  y = select(y, fy, lower);
  const li qx = round_int(fmin(fmax(x, -1.0f), 1.0f) * 32767.0f), qy = round_int(fmin(fmax(y, -1.0f), 1.0f) * 32767.0f);
  return as_lf((qx & 0xffff) | (qy << 16));
}
#endif

#if CS_FORMAT == CS_FORMAT_F16
/* Two values as IEEE half bits in one word (a in the low half), rounded to nearest even. */
CS_INLINE lf pack_half2(lf a, lf b) {
  ushort ha[CS_VEC], hb[CS_VEC];
  CS_VSTORE_HALF_RTE(a, 0, (private half*)ha);
  CS_VSTORE_HALF_RTE(b, 0, (private half*)hb);
  return as_lf(convert_lu(CS_VLOAD(0, ha)) | (convert_lu(CS_VLOAD(0, hb)) << 16));
}
#endif

CS_INLINE void store(global float* out, const cs_skin_params prm, uint v, uint i0, v3 p, v3 n, v3 t, lf tw, uint vl CS_TILE_PARAM) {
  lf s[CS_STREAM_FLOATS_TANGENTS];
  s[0] = p.x;
  s[1] = p.y;
  s[2] = p.z;
#if CS_FORMAT == CS_FORMAT_OCT16
  s[3] = oct16(n);
  s[4] = s[5] = (lf)(0.0f);
#elif CS_FORMAT == CS_FORMAT_F16
  s[0] = pack_half2(p.x, p.y);
  s[1] = pack_half2(p.z, n.x);
  s[2] = pack_half2(n.y, n.z);
  s[3] = s[4] = s[5] = (lf)(0.0f);
#else
  s[3] = n.x;
  s[4] = n.y;
  s[5] = n.z;
#endif
  s[6] = t.x;
  s[7] = t.y;
  s[8] = t.z;
  s[9] = tw;
#if CS_LAYOUT == CS_LAYOUT_VERTEX_MAJOR
  global float* o = out + ((size_t)(i0 / CS_LANES) * prm.vertex_count + v) * CS_S * CS_LANES + i0 % CS_LANES;
  for (uint k = 0; k < CS_S; ++k) store_stream(s[k], o + k * CS_LANES);
#elif CS_TILED
  lf* at = tile + (size_t)vl * CS_S;
  _Pragma("unroll") for (uint k = 0; k < CS_S; ++k) at[k] = s[k];
#else
  float tmp[CS_STREAM_FLOATS_TANGENTS * CS_VEC];
  for (uint k = 0; k < CS_S; ++k) CS_VSTORE(s[k], 0, tmp + k * CS_VEC);
  const uint lanes = min((uint)CS_VEC, prm.instance_count - i0);
  for (uint l = 0; l < lanes; ++l) {
    global float* o = out + (size_t)(i0 + l) * prm.instance_stride + (size_t)v * CS_S;
    for (uint k = 0; k < CS_S; ++k) o[k] = tmp[k * CS_VEC + l];
  }
#endif
}

/* How a tiled group is transposed: on AVX without AVX-512 from 4-float pieces of the staged tile
 * (flush_group below), elsewhere in registers by transpose(). */
#if CS_TILED && defined(__AVX__) && !defined(__AVX512F__)
#define CS_QUAD_FLUSH 1
#else
#define CS_QUAD_FLUSH 0
#endif

#if CS_TILED && !CS_QUAD_FLUSH
/* Transposes CS_VEC rows of CS_VEC in place: r[a].s[b] <-> r[b].s[a]. log2(CS_VEC) stages of block
 * swaps. */
#define CS_SWAP_STAGE(B, LO, HI)                                          \
  _Pragma("unroll") for (int q = 0; q < CS_VEC; ++q) if ((q & B) == 0) {  \
    const lf a = r[q], c = r[q + B];                                      \
    r[q] = __builtin_shufflevector(a, c, LO);                             \
    r[q + B] = __builtin_shufflevector(a, c, HI);                         \
  }
#if CS_VEC == 16
#define CS_LO8 0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23
#define CS_HI8 8, 9, 10, 11, 12, 13, 14, 15, 24, 25, 26, 27, 28, 29, 30, 31
#define CS_LO4 0, 1, 2, 3, 16, 17, 18, 19, 8, 9, 10, 11, 24, 25, 26, 27
#define CS_HI4 4, 5, 6, 7, 20, 21, 22, 23, 12, 13, 14, 15, 28, 29, 30, 31
#define CS_LO2 0, 1, 16, 17, 4, 5, 20, 21, 8, 9, 24, 25, 12, 13, 28, 29
#define CS_HI2 2, 3, 18, 19, 6, 7, 22, 23, 10, 11, 26, 27, 14, 15, 30, 31
#define CS_LO1 0, 16, 2, 18, 4, 20, 6, 22, 8, 24, 10, 26, 12, 28, 14, 30
#define CS_HI1 1, 17, 3, 19, 5, 21, 7, 23, 9, 25, 11, 27, 13, 29, 15, 31
CS_INLINE void transpose(lf* r) {
  CS_SWAP_STAGE(8, CS_LO8, CS_HI8)
  CS_SWAP_STAGE(4, CS_LO4, CS_HI4)
  CS_SWAP_STAGE(2, CS_LO2, CS_HI2)
  CS_SWAP_STAGE(1, CS_LO1, CS_HI1)
}
#else
#define CS_LO4 0, 1, 2, 3, 8, 9, 10, 11
#define CS_HI4 4, 5, 6, 7, 12, 13, 14, 15
#define CS_LO2 0, 1, 8, 9, 4, 5, 12, 13
#define CS_HI2 2, 3, 10, 11, 6, 7, 14, 15
#define CS_LO1 0, 8, 2, 10, 4, 12, 6, 14
#define CS_HI1 1, 9, 3, 11, 5, 13, 7, 15
CS_INLINE void transpose(lf* r) {
  CS_SWAP_STAGE(4, CS_LO4, CS_HI4)
  CS_SWAP_STAGE(2, CS_LO2, CS_HI2)
  CS_SWAP_STAGE(1, CS_LO1, CS_HI1)
}
#endif
#endif

#if CS_QUAD_FLUSH
/* Writes group g (staged vectors 16g..16g+15) of a tile staged from vertex v_begin, on AVX without
 * AVX-512: one whole 64-byte line to each instance, as two 32-byte streaming stores back to back
 * (aligned as in the version below).
 * Lane l's line is column l of the 16 staged rows. Each ymm of 8 of those values, for 4 lanes, is
 * built from 4-float pieces of the tile (in memory), so that the 128-bit halves come from the loads
 * (vmovups xmm + vinsertf128 from memory) and only a 4 x 4 transpose within the halves is shuffled:
 * 2 unpack instructions per ymm written, where the 16 x 16 transpose in registers took 4 (vperm2f128,
 * vshufps, vunpck*pd, vpermilps). Paired launches on AMD EPYC Zen 2 at 4096 instances: DLB 1.062-1.081,
 * LBS 1.053, dlb-precomputed 1.10, dlb-scale 1.02, oct16 1.06, f16 1.04; at 256 DLB 1.06, LBS 1.15;
 * float8 work-items DLB 1.04. The flush is the costliest part after the arithmetic. With the register
 * transpose's flush skipped (not a kernel, a measurement) DLB read 1.28-1.36, and with ordinary stores
 * to a small cached area instead of streaming ones to the output 1.02: its cost was the instructions,
 * not the memory traffic. With this flush skipped DLB reads 1.20. */
#define CS_UNPCK_LO_PS 0, 8, 1, 9, 4, 12, 5, 13
#define CS_UNPCK_HI_PS 2, 10, 3, 11, 6, 14, 7, 15
#define CS_UNPCK_LO_PD 0, 1, 8, 9, 4, 5, 12, 13
#define CS_UNPCK_HI_PD 2, 3, 10, 11, 6, 7, 14, 15
CS_INLINE void flush_group(global float* out, const cs_skin_params prm, uint i0, uint v_begin, uint g, const lf* tile) {
  const uint lanes = min((uint)CS_VEC, prm.instance_count - i0);
  global float* base = out + (size_t)i0 * prm.instance_stride + (size_t)v_begin * CS_S + g * 16;
  const float* t = (const float*)(tile + g * 16); /* row q (staged value q of the group), lane l: t[q * CS_VEC + l] */
  _Pragma("unroll") for (int a = 0; a < CS_VEC; a += 4) {
    float8 o[2][4]; /* o[h][i]: lane a + i, values 8h..8h+7 */
    _Pragma("unroll") for (int h = 0; h < 2; ++h) {
      float8 y[4]; /* y[q] = rows 8h + q (low half) and 8h + q + 4 (high half), lanes a..a+3 */
      _Pragma("unroll") for (int q = 0; q < 4; ++q)
        y[q] = (float8)(vload4(0, t + (8 * h + q) * CS_VEC + a), vload4(0, t + (8 * h + q + 4) * CS_VEC + a));
      const float8 u0 = __builtin_shufflevector(y[0], y[1], CS_UNPCK_LO_PS), u1 = __builtin_shufflevector(y[0], y[1], CS_UNPCK_HI_PS);
      const float8 u2 = __builtin_shufflevector(y[2], y[3], CS_UNPCK_LO_PS), u3 = __builtin_shufflevector(y[2], y[3], CS_UNPCK_HI_PS);
      o[h][0] = __builtin_shufflevector(u0, u2, CS_UNPCK_LO_PD);
      o[h][1] = __builtin_shufflevector(u0, u2, CS_UNPCK_HI_PD);
      o[h][2] = __builtin_shufflevector(u1, u3, CS_UNPCK_LO_PD);
      o[h][3] = __builtin_shufflevector(u1, u3, CS_UNPCK_HI_PD);
    }
    _Pragma("unroll") for (int i = 0; i < 4; ++i) if (a + i < lanes) {
      global float8* p = (global float8*)(base + (size_t)(a + i) * prm.instance_stride);
      __builtin_nontemporal_store(o[0][i], p);
      __builtin_nontemporal_store(o[1][i], p + 1);
    }
  }
}
#elif CS_TILED
/* Writes group g (staged vectors 16g..16g+15) of a tile staged from vertex v_begin: one 16 x 16
 * transpose (two 8 x 8 ones for float8), then one whole 64-byte line to each instance (the two
 * halves back to back for float8: a streaming store of a half line measured 0.76-0.90x). Aligned:
 * instance_stride and v_begin * S (v_begin a multiple of CS_TILE_VERTICES) are multiples of 16. */
CS_INLINE void flush_group(global float* out, const cs_skin_params prm, uint i0, uint v_begin, uint g, const lf* tile) {
  const uint lanes = min((uint)CS_VEC, prm.instance_count - i0);
  global float* base = out + (size_t)i0 * prm.instance_stride + (size_t)v_begin * CS_S + g * 16;
  lf r[16];
  _Pragma("unroll") for (int q = 0; q < 16; ++q) r[q] = tile[g * 16 + q];
  _Pragma("unroll") for (int h = 0; h < 16; h += CS_VEC) transpose(r + h);
  _Pragma("unroll") for (uint l = 0; l < CS_VEC; ++l) if (l < lanes) {
    _Pragma("unroll") for (int h = 0; h < 16; h += CS_VEC) store_stream(r[h + l], base + (size_t)l * prm.instance_stride + h);
  }
}
#endif

#if CS_TILED
/* Writes the values of a tile of v_end - v_begin vertices from group g on, value by value: what a
 * short tile (the last of a work-item's range) leaves after its whole groups; nothing for a full one. */
CS_INLINE void flush_rest(global float* out, const cs_skin_params prm, uint i0, uint v_begin, uint v_end, uint g, const lf* tile) {
  const uint n = (v_end - v_begin) * CS_S;
  const uint lanes = min((uint)CS_VEC, prm.instance_count - i0);
  global float* base = out + (size_t)i0 * prm.instance_stride + (size_t)v_begin * CS_S;
  for (uint f = g * 16; f < n; ++f) {
    float tmp[CS_VEC];
    CS_VSTORE(tile[f], 0, tmp);
    for (uint l = 0; l < lanes; ++l) base[(size_t)l * prm.instance_stride + f] = tmp[l];
  }
}
#endif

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

/* ------------------------------------------------------------------ kernels */

#define CS_KERNEL_ARGS                                                                                        \
  global const float *geom, global const ushort *joints, global const float *weights, global const float *tang, \
      global const float *pal, global float *out, const cs_skin_params prm

/* A work-item's loop over its CS_WORK_GROUP_VERTICES vertices, BODY skinning vertex v (staging it at
 * tile position v - v_begin when tiled). Tiled, each group of 16 staged vectors is transposed and
 * written as soon as the vertex that completes it is staged (after vertices 2, 5 and 7 of an 8-vertex
 * f32 tile), so that the shuffles and streaming stores interleave with the arithmetic instead of
 * coming in one burst per tile. Paired launches at 4096 instances, against the previous schedule (two
 * tiles in turn, the previous one written a group at a time during the next): DLB 1.034-1.053,
 * dlb-precomputed 1.06, dlb-scale 1.04, oct16 1.03, f16 1.00-1.02, 256 instances 1.04, and LBS 1.03-1.04
 * against its burst per tile. Not from the smaller staging area: 16-vertex tiles read the same. */
/* The work-item's CS_VEC instances (from i0) and vertices [wg_begin, wg_end). Instance-major output
 * has rows for the real instances only (the host launches no work-item past them; this guards it). */
#if CS_LAYOUT == CS_LAYOUT_INSTANCE_MAJOR
#define CS_NO_LANES(i0) if (i0 >= prm.instance_count) return;
#else
#define CS_NO_LANES(i0)
#endif
#define CS_RANGE                                                                      \
  const uint i0 = get_global_id(1) * CS_VEC;                                          \
  CS_NO_LANES(i0)                                                                     \
  const uint wg_begin = get_global_id(0) * CS_WORK_GROUP_VERTICES;                    \
  const uint wg_end = min(wg_begin + (uint)CS_WORK_GROUP_VERTICES, prm.vertex_count);
#if CS_TILED
#define CS_CHUNK(BODY)                                                                            \
  CS_RANGE                                                                                        \
  lf tile[CS_TILE_VERTICES * CS_S];                                                               \
  for (uint v_begin = wg_begin; v_begin < wg_end; v_begin += CS_TILE_VERTICES) {                  \
    const uint v_end = min(v_begin + (uint)CS_TILE_VERTICES, wg_end);                             \
    uint g = 0; /* the next group to write; S < 16, so a vertex completes at most one */          \
    for (uint v = v_begin; v < v_end; ++v) {                                                      \
      BODY;                                                                                       \
      if ((v - v_begin + 1) * CS_S >= (g + 1) * 16) flush_group(out, prm, i0, v_begin, g++, tile); \
    }                                                                                             \
    flush_rest(out, prm, i0, v_begin, v_end, g, tile);                                            \
  }
#else
#define CS_CHUNK(BODY)                                                                            \
  CS_RANGE                                                                                        \
  for (uint v = wg_begin; v < wg_end; ++v) {                                                      \
    const uint v_begin = wg_begin;                                                                \
    BODY;                                                                                         \
  }
#endif

/* `weights` are the relative weights here (abi.h). */
CS_INLINE void dlb_vertex(CS_KERNEL_ARGS, uint comps, uint offset, int per_vertex, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf b[8];
  const lf k = blend_dq(pal, comps, offset, prm.joint_count, geom, joints, weights, v, i0, per_vertex, 1, b);
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (CS_TANGENTS) t = dq_rotate(b, k, t);
  store(out, prm, v, i0, dq_point(b, k, rest_position(geom, v)), dq_rotate(b, k, rest_normal(geom, v)), t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_vertex(geom, joints, weights, tang, pal, out, prm, CS_DQ_FLOATS, 0, 1, i0, v, v - v_begin CS_TILE_ARG))
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_precomputed(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_vertex(geom, joints, weights, tang, pal, out, prm, CS_DQ_FLOATS, 0, 0, i0, v, v - v_begin CS_TILE_ARG))
}

/* A scale every joint shares (anim/scale_split.h: the whole rig under a 0.01 armature) factors out:
 * M_j p = s (R_j p + t_j / s). The palette holds [R_j | t_j / s] and, as its last entry (joint_count
 * - 1), each lane's s; the blend is the rigid one, and the position is scaled by s (normals and
 * tangents keep their direction). */
CS_INLINE void dlb_shared_vertex(CS_KERNEL_ARGS, int per_vertex, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf b[8];
  const lf k = blend_dq(pal, CS_DQ_FLOATS, 0, prm.joint_count, geom, joints, weights, v, i0, per_vertex, 1, b);
  const lf s = CS_VLOAD(0, palette_at(pal, CS_DQ_FLOATS, 0, prm.joint_count, prm.joint_count - 1, i0));
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (CS_TANGENTS) t = dq_rotate(b, k, t);
  store(out, prm, v, i0, scale3(dq_point(b, k, rest_position(geom, v)), s), dq_rotate(b, k, rest_normal(geom, v)), t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_shared(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_shared_vertex(geom, joints, weights, tang, pal, out, prm, 1, i0, v, v - v_begin CS_TILE_ARG))
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_precomputed_shared(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_shared_vertex(geom, joints, weights, tang, pal, out, prm, 0, i0, v, v - v_begin CS_TILE_ARG))
}

/* Uniform scale (anim/scale_split.h): each joint scales by s_j about its bind position c_j before its
 * rigid motion, components 8..11 of its entry: s_j and o_j = (1 - s_j) c_j. Phase one is
 * p1 = sum w_k (s_k p + o_k), with relative weights w_0 (sum_k w_k / w_0 (s_k p + o_k)); a uniform
 * scale leaves normal directions alone, so the normal and tangent take the rigid blend only. */
CS_INLINE v3 uniform_point(global const float* pal, uint pjoints, global const ushort* joints, global const float* weights, uint v, uint i0,
                           v3 p) {
  global const ushort* jv = joints + (size_t)v * CS_MAXINF;
  global const float* wv = weights + (size_t)v * CS_MAXINF;
  global const float* q = palette_at(pal, CS_DQ_UNIFORM_FLOATS, CS_DQ_FLOATS, pjoints, jv[0], i0);
  lf s = CS_VLOAD(0, q), ox = CS_VLOAD(0, q + CS_LANES), oy = CS_VLOAD(0, q + 2 * CS_LANES), oz = CS_VLOAD(0, q + 3 * CS_LANES);
  _Pragma("unroll") for (int k = 1; k < CS_MAXINF; ++k) {
    const lf w = (lf)(wv[k]);
    q = palette_at(pal, CS_DQ_UNIFORM_FLOATS, CS_DQ_FLOATS, pjoints, jv[k], i0);
    s = fma(CS_VLOAD(0, q), w, s);
    ox = fma(CS_VLOAD(0, q + CS_LANES), w, ox);
    oy = fma(CS_VLOAD(0, q + 2 * CS_LANES), w, oy);
    oz = fma(CS_VLOAD(0, q + 3 * CS_LANES), w, oz);
  }
  const lf w0 = (lf)(wv[0]);
  return mk3(w0 * fma(s, p.x, ox), w0 * fma(s, p.y, oy), w0 * fma(s, p.z, oz));
}

CS_INLINE void dlb_uniform_vertex(CS_KERNEL_ARGS, int per_vertex, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf b[8];
  const lf k = blend_dq(pal, CS_DQ_UNIFORM_FLOATS, 0, prm.joint_count, geom, joints, weights, v, i0, per_vertex, 1, b);
  const v3 p1 = uniform_point(pal, prm.joint_count, joints, weights, v, i0, rest_position(geom, v));
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (CS_TANGENTS) t = dq_rotate(b, k, t);
  store(out, prm, v, i0, dq_point(b, k, p1), dq_rotate(b, k, rest_normal(geom, v)), t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_uniform(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_uniform_vertex(geom, joints, weights, tang, pal, out, prm, 1, i0, v, v - v_begin CS_TILE_ARG))
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_precomputed_uniform(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_uniform_vertex(geom, joints, weights, tang, pal, out, prm, 0, i0, v, v - v_begin CS_TILE_ARG))
}

CS_INLINE void lbs_vertex(CS_KERNEL_ARGS, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf m[12], m0[12];
  blend_rows(pal, CS_LBS_FLOATS, prm.joint_count, joints, weights, v, i0, m, m0);
  const v3 n = rest_normal(geom, v);
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (CS_TANGENTS) CS_PICK_DIRECTION(t, rows_vector, m, m0, t)
  v3 nn;
  CS_PICK_DIRECTION(nn, rows_cofactor, m, m0, n)
  store(out, prm, v, i0, rows_point(m, rest_position(geom, v)), nn, t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_lbs(CS_KERNEL_ARGS) {
  CS_CHUNK(lbs_vertex(geom, joints, weights, tang, pal, out, prm, i0, v, v - v_begin CS_TILE_ARG))
}

/* Two-phase (Section 4.2): phase one blends the scale/shear rows C'_i linearly, phase two is DLB of
 * the rigid C''_i (components 12..19 of each joint), with per-vertex antipodality or the palette's
 * signs. dlb-scale, and the general scale path of DLB and dlb-precomputed (anim/scale_split.h). */
CS_INLINE void dlb_scale_vertex(CS_KERNEL_ARGS, int per_vertex, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf m[12], m0[12], b[8];
  blend_rows(pal, CS_TWO_PHASE_FLOATS, prm.joint_count, joints, weights, v, i0, m, m0);
  const lf k = blend_dq(pal, CS_TWO_PHASE_FLOATS, CS_LBS_FLOATS, prm.joint_count, geom, joints, weights, v, i0, per_vertex, 0, b);
  const v3 n = rest_normal(geom, v);
  const v3 p1 = rows_point(m, rest_position(geom, v));
  v3 n1;
  CS_PICK_DIRECTION(n1, rows_cofactor, m, m0, n)
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (CS_TANGENTS) {
    v3 t1;
    CS_PICK_DIRECTION(t1, rows_vector, m, m0, t)
    t = dq_rotate(b, k, t1);
  }
  store(out, prm, v, i0, dq_point(b, k, p1), dq_rotate(b, k, n1), t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_scale(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_scale_vertex(geom, joints, weights, tang, pal, out, prm, 1, i0, v, v - v_begin CS_TILE_ARG))
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_scale_precomputed(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_scale_vertex(geom, joints, weights, tang, pal, out, prm, 0, i0, v, v - v_begin CS_TILE_ARG))
}
