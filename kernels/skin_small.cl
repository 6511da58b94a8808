/* crowdskin skinning kernels for small batches (at most CS_SMALL_BATCH instances): the lanes over 8
 * consecutive vertices of one instance instead of over 16 instances at one vertex, so that a hero
 * character or a crowd of many characters with few instances each keeps every lane busy.
 *
 * One work-item skins CS_SMALL_VERTICES consecutive vertices of one instance, 8 at a time (float8,
 * on every ISA). Its palette is the small layout of abi.h (cs_small_palette_index: a joint's
 * components contiguous), so each lane's joint is one 32-byte load, and 8 such rows are transposed
 * into the 8 components across the lanes; the rest data (8 floats per vertex, abi.h) likewise. The
 * arithmetic is skin.cl's (dq_math.h, matrix_math.h, the same fallbacks); the results are transposed
 * back into each vertex's S words. The work list as skin.cl's (a chunk's lane blocks are its
 * instances here), local size 1.
 *
 * Entry points: skin_dlb_small and skin_dlb_precomputed_small (the rigid path), skin_lbs_small.
 * Build options as skin.cl (CS_MAXINF, CS_FORMAT; CS_VEC is 8 here; no tangents, instance-major
 * only). Arguments as skin.cl's, the weights absolute.
 */
#ifdef CS_VEC
#undef CS_VEC
#endif
#define CS_VEC 8
#include "dq_math.h"
#include "matrix_math.h"
#include "store.h"


#if CS_TANGENTS || CS_LAYOUT != CS_LAYOUT_INSTANCE_MAJOR
#error "the small-batch kernels write instance-major output without tangents"
#endif

/* 8 rows of 8 transposed in place: r[a].s[b] <-> r[b].s[a] (three stages of block swaps). */
#define CS_T8_LO4 0, 1, 2, 3, 8, 9, 10, 11
#define CS_T8_HI4 4, 5, 6, 7, 12, 13, 14, 15
#define CS_T8_LO2 0, 1, 8, 9, 4, 5, 12, 13
#define CS_T8_HI2 2, 3, 10, 11, 6, 7, 14, 15
#define CS_T8_LO1 0, 8, 2, 10, 4, 12, 6, 14
#define CS_T8_HI1 1, 9, 3, 11, 5, 13, 7, 15
#define CS_T8_STAGE(B, LO, HI)                                       \
  _Pragma("unroll") for (int q = 0; q < 8; ++q) if ((q & B) == 0) { \
    const float8 a = r[q], c = r[q + B];                             \
    r[q] = __builtin_shufflevector(a, c, LO);                        \
    r[q + B] = __builtin_shufflevector(a, c, HI);                    \
  }
CS_INLINE void transpose8(float8* r) {
  CS_T8_STAGE(4, CS_T8_LO4, CS_T8_HI4)
  CS_T8_STAGE(2, CS_T8_LO2, CS_T8_HI2)
  CS_T8_STAGE(1, CS_T8_LO1, CS_T8_HI1)
}

/* The 8 vertices from v0: rest position, normal and the degenerate-blend threshold for absolute
 * weights, across the lanes. The Skinner pads the rest streams to whole groups of 8 vertices. */
CS_INLINE void small_rest(global const float* geom, uint v0, v3* p, v3* nrm, lf* threshold) {
  float8 r[8];
  _Pragma("unroll") for (int l = 0; l < 8; ++l) r[l] = vload8(0, geom + ((size_t)v0 + l) * CS_GEOM_FLOATS);
  transpose8(r);
  *p = mk3(r[0], r[1], r[2]);
  *nrm = mk3(r[3], r[4], r[5]);
  *threshold = r[CS_GEOM_THRESHOLD];
}

/* Four consecutive floats of 8 rows (row l from at[l] + offset) across the lanes: out[c].s[l] =
 * at[l][offset + c]. Lanes l and l + 4 share a register (two 16-byte loads), so that a 4 x 4
 * transpose within each 128-bit half does it: 8 shuffles. */
#define CS_LO_PS 0, 8, 1, 9, 4, 12, 5, 13
#define CS_HI_PS 2, 10, 3, 11, 6, 14, 7, 15
#define CS_LO_PD 0, 1, 8, 9, 4, 5, 12, 13
#define CS_HI_PD 2, 3, 10, 11, 6, 7, 14, 15
CS_INLINE void across4(global const float* const at[8], uint offset, lf out[4]) {
  float8 y[4];
  _Pragma("unroll") for (int m = 0; m < 4; ++m) y[m] = (float8)(vload4(0, at[m] + offset), vload4(0, at[m + 4] + offset));
  const float8 a = __builtin_shufflevector(y[0], y[1], CS_LO_PS), b = __builtin_shufflevector(y[0], y[1], CS_HI_PS);
  const float8 c = __builtin_shufflevector(y[2], y[3], CS_LO_PS), d = __builtin_shufflevector(y[2], y[3], CS_HI_PS);
  out[0] = __builtin_shufflevector(a, c, CS_LO_PD);
  out[1] = __builtin_shufflevector(a, c, CS_HI_PD);
  out[2] = __builtin_shufflevector(b, d, CS_LO_PD);
  out[3] = __builtin_shufflevector(b, d, CS_HI_PD);
}

/* Slot k's palette rows of the 8 vertices from v0 (their joints' entries, abi.h's small layout). */
CS_INLINE void slot_rows(global const float* pal, uint comps, global const ushort* joints, uint v0, int k, global const float* at[8]) {
  _Pragma("unroll") for (int l = 0; l < 8; ++l) at[l] = pal + (size_t)joints[((size_t)v0 + l) * CS_MAXINF + k] * comps;
}

/* The 8 vertices' weights, slot by slot across the lanes. */
CS_INLINE void small_weights(global const float* weights, uint v0, lf w[CS_MAXINF]) {
  global const float* at[8];
  _Pragma("unroll") for (int l = 0; l < 8; ++l) at[l] = weights + ((size_t)v0 + l) * CS_MAXINF;
  _Pragma("unroll") for (int k0 = 0; k0 < CS_MAXINF; k0 += 4) across4(at, k0, w + k0);
}

/* Each vertex's S words from the lanes' values s[0..S-1]: transposed into rows and stored; the
 * lanes past the mesh's end are not stored. */
CS_INLINE void small_store(global float* o, uint v0, uint n, lf s[8]) {
  _Pragma("unroll") for (int k = CS_S; k < 8; ++k) s[k] = (lf)(0.0f);
  transpose8(s);
  const uint lanes = min(8u, n - v0); /* a vertex past the mesh's end could be in the next row */
  _Pragma("unroll") for (uint l = 0; l < 8; ++l) if (lanes == 8 || l < lanes) {
    global float* at = o + (size_t)(v0 + l) * CS_S;
#if CS_S == 6
    vstore4(s[l].lo, 0, at);
    vstore2(s[l].s45, 0, at + 4);
#elif CS_S == 4
    vstore4(s[l].lo, 0, at);
#elif CS_S == 3
    vstore3(s[l].s012, 0, at);
#else
#error "no small-batch store for this vertex size"
#endif
  }
}

/* A vertex's words from its position and normal (store.h's formats, without tangents). */
CS_INLINE void small_words(v3 p, v3 n, lf s[8]) {
  s[0] = p.x;
  s[1] = p.y;
  s[2] = p.z;
#if CS_FORMAT == CS_FORMAT_OCT16
  s[3] = oct16(n);
#elif CS_FORMAT == CS_FORMAT_F16
  s[0] = pack_half2(p.x, p.y);
  s[1] = pack_half2(p.z, n.x);
  s[2] = pack_half2(n.y, n.z);
#else
  s[3] = n.x;
  s[4] = n.y;
  s[5] = n.z;
#endif
}

/* DLB of 8 vertices (Eq. 11; Algorithm 2 per vertex or the palette's signs), then Algorithm 1, with
 * skin.cl's arithmetic (the normalisation folded into k, slot 0's transform where the blend
 * degenerates). The real parts of every slot first (their dots with slot 0's give the signs), then
 * the dual parts: few enough live registers for AVX2's 16. */
CS_INLINE void small_dlb(global const float* geom, global const ushort* joints, global const float* weights, global const float* pal, uint v0,
                         int signs, lf s[8]) {
  lf w[CS_MAXINF], b[8], q0[4], q[4];
  small_weights(weights, v0, w);
  global const float* at[8];
  slot_rows(pal, CS_DQ_FLOATS, joints, v0, 0, at);
  across4(at, 0, q0);
  _Pragma("unroll") for (int c = 0; c < 4; ++c) b[c] = q0[c] * w[0];
  _Pragma("unroll") for (int k = 1; k < CS_MAXINF; ++k) {
    slot_rows(pal, CS_DQ_FLOATS, joints, v0, k, at);
    across4(at, 0, q);
    if (signs == CS_SIGNS_PER_VERTEX) {
      const lf d = fma(q0[1], q[1], fma(q0[0], q[0], (lf)(0.0f))) + fma(q0[3], q[3], q0[2] * q[2]);
      w[k] = as_lf(as_li(w[k]) ^ (as_li(d) & (li)(0x80000000)));
    }
    _Pragma("unroll") for (int c = 0; c < 4; ++c) b[c] = fma(q[c], w[k], b[c]);
  }
  _Pragma("unroll") for (int k = 0; k < CS_MAXINF; ++k) {
    slot_rows(pal, CS_DQ_FLOATS, joints, v0, k, at);
    across4(at, 4, q);
    _Pragma("unroll") for (int c = 0; c < 4; ++c) b[4 + c] = k == 0 ? q[c] * w[0] : fma(q[c], w[k], b[4 + c]);
  }
  v3 p, nrm;
  lf threshold;
  small_rest(geom, v0, &p, &nrm, &threshold);
  lf n2 = fma(b[1], b[1], b[0] * b[0]) + fma(b[3], b[3], b[2] * b[2]);
  const li degenerate = !(n2 > threshold);
  if (any_lane_dq(degenerate)) {
    slot_rows(pal, CS_DQ_FLOATS, joints, v0, 0, at);
    lf q0d[4];
    across4(at, 0, q0);
    across4(at, 4, q0d);
    _Pragma("unroll") for (int c = 0; c < 4; ++c) {
      b[c] = select(b[c], q0[c], degenerate);
      b[4 + c] = select(b[4 + c], q0d[c], degenerate);
    }
    n2 = select(n2, q0[0] * q0[0] + q0[1] * q0[1] + q0[2] * q0[2] + q0[3] * q0[3], degenerate);
  }
  const lf kk = 2.0f * recip_nr(n2);
  small_words(dq_point(b, kk, p), dq_rotate(b, kk, nrm), s);
}

/* LBS of 8 vertices: the blended 3x4 rows, four components at a time across the lanes; the cofactor
 * normal with its fallbacks (slot 0's matrix, read again only where a lane's normal collapses). */
CS_INLINE void small_lbs(global const float* geom, global const ushort* joints, global const float* weights, global const float* pal, uint v0,
                         lf s[8]) {
  lf w[CS_MAXINF], m[12], q[4];
  small_weights(weights, v0, w);
  global const float* at[8];
  _Pragma("unroll") for (int k = 0; k < CS_MAXINF; ++k) {
    slot_rows(pal, CS_LBS_FLOATS, joints, v0, k, at);
    _Pragma("unroll") for (int r = 0; r < 3; ++r) {
      across4(at, 4 * r, q);
      _Pragma("unroll") for (int c = 0; c < 4; ++c) m[4 * r + c] = k == 0 ? q[c] * w[0] : fma(q[c], w[k], m[4 * r + c]);
    }
  }
  v3 p, nrm;
  lf threshold;
  small_rest(geom, v0, &p, &nrm, &threshold);
  v3 nn;
  {
    const v3 x_ = rows_cofactor(m, nrm);
    const lf lx_ = dot3(x_, x_), lo_ = dot3(nrm, nrm);
    const li bad_ = !(lx_ > lo_ * (lf)(CS_COLLAPSED_NORMAL * CS_COLLAPSED_NORMAL));
    nn = scale3(x_, rsqrt_nr(lx_));
    if (any_lane(bad_)) {
      lf m0[12];
      slot_rows(pal, CS_LBS_FLOATS, joints, v0, 0, at);
      _Pragma("unroll") for (int r = 0; r < 3; ++r) across4(at, 4 * r, m0 + 4 * r);
      CS_PICK_DIRECTION(nn, rows_cofactor, m, m0, nrm)
    }
  }
  small_words(rows_point(m, p), nn, s);
}

/* An entry point: the work-item's instance i (its palette, from COMPS floats per joint, and its
 * output row) and its vertices [begin, end), 8 at a time, GROUP skinning those from v0 into s. */
#define CS_SMALL_KERNEL(NAME, COMPS, GROUP)                                                                \
  kernel __attribute__((reqd_work_group_size(1, 1, 1))) void NAME(CS_KERNEL_ARGS) {                         \
    CS_BIND_CHUNK                                                                                          \
    const uint i = block_;                                                                                 \
    if (i >= prm.instance_count) return;                                                                   \
    global const float* p_i = pal + cs_small_palette_index(0, 0, i, COMPS, prm.joint_count);              \
    global float* o = out + (size_t)rows[i] * prm.instance_stride;                                         \
    const uint begin = vchunk_ * CS_SMALL_VERTICES;                                                        \
    const uint end = min(begin + (uint)CS_SMALL_VERTICES, prm.vertex_count);                               \
    for (uint v0 = begin; v0 < end; v0 += 8) {                                                             \
      lf s[8];                                                                                             \
      GROUP;                                                                                               \
      small_store(o, v0, prm.vertex_count, s);                                                             \
    }                                                                                                      \
  }

CS_SMALL_KERNEL(skin_dlb_small, CS_DQ_FLOATS, small_dlb(geom, joints, weights, p_i, v0, CS_SIGNS_PER_VERTEX, s))
CS_SMALL_KERNEL(skin_dlb_precomputed_small, CS_DQ_FLOATS, small_dlb(geom, joints, weights, p_i, v0, CS_SIGNS_PALETTE, s))
CS_SMALL_KERNEL(skin_lbs_small, CS_LBS_FLOATS, small_lbs(geom, joints, weights, p_i, v0, s))
