/* DLB with per-vertex antipodality written for PoCL's implicit vectoriser: the comparison for the
 * explicit float16 kernels in skin.cl (issue 05), not a production path.
 *
 * One work-item skins one (vertex, instance) pair with scalar code only: no vector types, no loop
 * that survives unrolling, no early return, no helper left as a call. Work-groups are the 16 lanes of
 * one instance block (get_local_id(0) = lane), so the palette reads of consecutive work-items are
 * consecutive floats (the layout of abi.h) and the vectoriser can turn them, and the vertex-major
 * stores, into vector loads and stores. NDRange (16, vertex_count, palette_stride / 16), local size
 * (16, 1, 1). Output: CS_LAYOUT_VERTEX_MAJOR, positions + normals, float32. Build options: CS_MAXINF.
 * The counts come as scalars, not as cs_skin_params: a struct argument is loaded as an aggregate,
 * which the vectoriser rejects ("instruction return type cannot be vectorized").
 * Same maths and fallbacks as skin_dlb (Eq. 11 with Algorithm 2, Algorithm 1 scaled by 2 / |b0|^2).
 */
#include "abi.h"

#ifndef CS_MAXINF
#define CS_MAXINF 4
#endif

/* PoCL's fma() and fabs() are library calls that are inlined only after its work-item loops are
 * vectorised, and a call stops the vectoriser ("instruction return type cannot be vectorized", from
 * POCL_VECTORIZER_REMARKS=1); the clang builtins are LLVM intrinsics, which it vectorises. */
#ifdef __clang__
#define FMA __builtin_fmaf
#define FABS __builtin_fabsf
#else
#define FMA fma
#define FABS fabs
#endif

kernel __attribute__((reqd_work_group_size(16, 1, 1))) void skin_dlb_implicit(global const float* geom, global const ushort* joints,
                                                                             global const float* weights, global const float* tang,
                                                                             global const float* pal, global float* out,
                                                                             const uint vertex_count, const uint joint_count) {
  const uint lane = get_local_id(0);
  const uint v = get_group_id(1);
  const uint block = get_group_id(2);
  global const float* base = pal + (size_t)block * joint_count * CS_DQ_FLOATS * CS_LANES + lane;
  global const ushort* jv = joints + (size_t)v * CS_MAXINF;
  global const float* wv = weights + (size_t)v * CS_MAXINF;

  global const float* q0 = base + (size_t)jv[0] * CS_DQ_FLOATS * CS_LANES;
  const float w0 = wv[0];
  const float r0x = q0[0 * CS_LANES], r0y = q0[1 * CS_LANES], r0z = q0[2 * CS_LANES], r0w = q0[3 * CS_LANES];
  const float e0x = q0[4 * CS_LANES], e0y = q0[5 * CS_LANES], e0z = q0[6 * CS_LANES], e0w = q0[7 * CS_LANES];
  float bx = r0x * w0, by = r0y * w0, bz = r0z * w0, bw = r0w * w0;
  float cx = e0x * w0, cy = e0y * w0, cz = e0z * w0, cw = e0w * w0;
  float wabs = FABS(w0);
  /* The influence loop unrolled by hand: PoCL vectorises innermost loops only, so a loop left in the
   * kernel when its vectoriser runs stops the work-item loop from being vectorised. */
#define CS_INFLUENCE(K)                                                                                   \
  {                                                                                                       \
    global const float* q = base + (size_t)jv[K] * CS_DQ_FLOATS * CS_LANES;                               \
    const float rx = q[0 * CS_LANES], ry = q[1 * CS_LANES], rz = q[2 * CS_LANES], rw = q[3 * CS_LANES];   \
    const float d = FMA(r0w, rw, FMA(r0z, rz, FMA(r0y, ry, r0x * rx)));                                   \
    const float wk = wv[K];                                                                               \
    const float w = as_float(as_uint(wk) ^ (as_uint(d) & 0x80000000u)); /* -wk where d < 0, no branch */  \
    wabs += FABS(wk);                                                                                     \
    bx = FMA(rx, w, bx);                                                                                  \
    by = FMA(ry, w, by);                                                                                  \
    bz = FMA(rz, w, bz);                                                                                  \
    bw = FMA(rw, w, bw);                                                                                  \
    cx = FMA(q[4 * CS_LANES], w, cx);                                                                     \
    cy = FMA(q[5 * CS_LANES], w, cy);                                                                     \
    cz = FMA(q[6 * CS_LANES], w, cz);                                                                     \
    cw = FMA(q[7 * CS_LANES], w, cw);                                                                     \
  }
  CS_INFLUENCE(1)
  CS_INFLUENCE(2)
  CS_INFLUENCE(3)
#if CS_MAXINF == 8
  CS_INFLUENCE(4)
  CS_INFLUENCE(5)
  CS_INFLUENCE(6)
  CS_INFLUENCE(7)
#endif
  float n2 = FMA(bw, bw, FMA(bz, bz, FMA(by, by, bx * bx)));
  const float thr = CS_DEGENERATE_BLEND * wabs;
  const int degenerate = !(n2 > thr * thr);
  bx = degenerate ? r0x : bx;
  by = degenerate ? r0y : by;
  bz = degenerate ? r0z : bz;
  bw = degenerate ? r0w : bw;
  cx = degenerate ? e0x : cx;
  cy = degenerate ? e0y : cy;
  cz = degenerate ? e0z : cz;
  cw = degenerate ? e0w : cw;
  n2 = degenerate ? FMA(r0w, r0w, FMA(r0z, r0z, FMA(r0y, r0y, r0x * r0x))) : n2;
  const float kk = 2.0f / n2;

  global const float* g = geom + (size_t)v * CS_GEOM_FLOATS;
  const float px = g[0], py = g[1], pz = g[2], nx = g[3], ny = g[4], nz = g[5];
  /* v' = v + k [d0 x (d0 x v + a0 v) + a0 de - ae d0 + d0 x de], d0 = (bx, by, bz), a0 = bw. */
  float ux = FMA(bw, px, by * pz - bz * py), uy = FMA(bw, py, bz * px - bx * pz), uz = FMA(bw, pz, bx * py - by * px);
  const float sx = (by * uz - bz * uy) + (by * cz - bz * cy) + bw * cx - cw * bx;
  const float sy = (bz * ux - bx * uz) + (bz * cx - bx * cz) + bw * cy - cw * by;
  const float sz = (bx * uy - by * ux) + (bx * cy - by * cx) + bw * cz - cw * bz;
  ux = FMA(bw, nx, by * nz - bz * ny);
  uy = FMA(bw, ny, bz * nx - bx * nz);
  uz = FMA(bw, nz, bx * ny - by * nx);
  const float mx = by * uz - bz * uy, my = bz * ux - bx * uz, mz = bx * uy - by * ux;

  global float* o = out + ((size_t)block * vertex_count + v) * CS_STREAM_FLOATS * CS_LANES + lane;
  o[0 * CS_LANES] = FMA(sx, kk, px);
  o[1 * CS_LANES] = FMA(sy, kk, py);
  o[2 * CS_LANES] = FMA(sz, kk, pz);
  o[3 * CS_LANES] = FMA(mx, kk, nx);
  o[4 * CS_LANES] = FMA(my, kk, ny);
  o[5 * CS_LANES] = FMA(mz, kk, nz);
}
