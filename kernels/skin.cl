/* crowdskin skinning kernels, the entry points: LBS, DLB (per-vertex antipodality or precomputed
 * signs) on the rigid, shared-scale and uniform-scale paths, and two-phase DLB (dlb-scale and the
 * general scale path). The host picks one by name from its table of variants (skin/variants.h).
 *
 * One work-item skins CS_WORK_GROUP_VERTICES consecutive vertices for CS_VEC instances at once with
 * explicit float16 (or float8) arithmetic: rest data and joint indices are uniform across the lanes
 * and each palette component is one contiguous vector load (abi.h). A launch walks a work list of
 * chunks (abi.h's cs_chunk: one batch of any character each, so one launch skins a whole crowd):
 * a 1-D NDRange of (lane block, vertex chunk) work-items, local size 1; vertex chunks vary fastest, so
 * consecutive work-groups share one lane block's palette in cache. PoCL's work-item loops around
 * explicit vector code are slower than work-groups of one work-item.
 *
 * Build options: CS_VEC 16|8 (lanes per work-item), CS_MAXINF 4|8 (influence slots), CS_LAYOUT,
 * CS_FORMAT (abi.h), CS_TANGENTS 0|1. Every kernel follows the double-precision reference in host/ref
 * (the same fallbacks).
 */
#include "dq_math.h"
#include "matrix_math.h"
#include "store.h"

/* A vertex helper's: the kernel's, and each lane's output row offset (floats; instance-major). */
#define CS_VERTEX_ARGS                                                                                     \
  global const float *geom, global const ushort *joints, global const float *weights, global const float *tang, \
      global const float *pal, global float *out, const cs_skin_params prm, global const uint *rows, const size_t *row

/* A work-item's loop over its CS_WORK_GROUP_VERTICES vertices, BODY skinning vertex v (staging it at
 * tile position v - v_begin when tiled). Tiled, each group of 16 staged vectors is transposed and
 * written as soon as the vertex that completes it is staged, so that the shuffles and streaming
 * stores interleave with the arithmetic instead of coming in one burst per tile. */
/* The work-item's CS_VEC instances (from i0) and vertices [wg_begin, wg_end). Instance-major output
 * has rows for the real instances only (the host launches no work-item past them; this guards it). */
#if CS_LAYOUT == CS_LAYOUT_INSTANCE_MAJOR
#define CS_NO_LANES(i0) if (i0 >= prm.instance_count) return;
/* Each lane's output row offset; lanes past the instances repeat the last one (never stored). */
#define CS_ROWS(i0)                                                                            \
  size_t row[CS_VEC];                                                                          \
  {                                                                                            \
    const uint last = prm.instance_count - 1 - i0;                                             \
    _Pragma("unroll") for (uint l = 0; l < CS_VEC; ++l) row[l] = (size_t)rows[i0 + min(l, last)] * prm.instance_stride; \
  }
#else
#define CS_NO_LANES(i0)
#define CS_ROWS(i0) const size_t row[1] = {0};
#endif
#define CS_RANGE                                                                      \
  CS_BIND_CHUNK                                                                       \
  const uint i0 = block_ * CS_VEC;                                                    \
  CS_NO_LANES(i0)                                                                     \
  CS_ROWS(i0)                                                                         \
  const uint wg_begin = vchunk_ * CS_WORK_GROUP_VERTICES;                             \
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
      if ((v - v_begin + 1) * CS_S >= (g + 1) * 16) flush_group(out, row, prm, i0, v_begin, g++, tile); \
    }                                                                                             \
    flush_rest(out, row, prm, i0, v_begin, v_end, g, tile);                                            \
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
CS_INLINE void dlb_vertex(CS_VERTEX_ARGS, uint comps, uint offset, int signs, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf b[8];
  const lf k = blend_dq(pal, comps, offset, prm.joint_count, geom, joints, weights, v, i0, signs, CS_WEIGHTS_RELATIVE, b);
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (CS_TANGENTS) t = dq_rotate(b, k, t);
  store(out, row, prm, v, i0, dq_point(b, k, rest_position(geom, v)), dq_rotate(b, k, rest_normal(geom, v)), t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_vertex(geom, joints, weights, tang, pal, out, prm, rows, row, CS_DQ_FLOATS, 0, CS_SIGNS_PER_VERTEX, i0, v, v - v_begin CS_TILE_ARG))
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_precomputed(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_vertex(geom, joints, weights, tang, pal, out, prm, rows, row, CS_DQ_FLOATS, 0, CS_SIGNS_PALETTE, i0, v, v - v_begin CS_TILE_ARG))
}

/* A scale every joint shares (skin/scale_split.h: the whole rig under a 0.01 armature) factors out:
 * M_j p = s (R_j p + t_j / s). The palette holds [R_j | t_j / s] and, as its last entry (joint_count
 * - 1), each lane's s; the blend is the rigid one, and the position is scaled by s (normals and
 * tangents keep their direction). */
CS_INLINE void dlb_shared_vertex(CS_VERTEX_ARGS, int signs, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf b[8];
  const lf k = blend_dq(pal, CS_DQ_FLOATS, 0, prm.joint_count, geom, joints, weights, v, i0, signs, CS_WEIGHTS_RELATIVE, b);
  const lf s = CS_VLOAD(0, palette_at(pal, CS_DQ_FLOATS, 0, prm.joint_count, prm.joint_count - 1, i0));
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (CS_TANGENTS) t = dq_rotate(b, k, t);
  store(out, row, prm, v, i0, scale3(dq_point(b, k, rest_position(geom, v)), s), dq_rotate(b, k, rest_normal(geom, v)), t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_shared(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_shared_vertex(geom, joints, weights, tang, pal, out, prm, rows, row, CS_SIGNS_PER_VERTEX, i0, v, v - v_begin CS_TILE_ARG))
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_precomputed_shared(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_shared_vertex(geom, joints, weights, tang, pal, out, prm, rows, row, CS_SIGNS_PALETTE, i0, v, v - v_begin CS_TILE_ARG))
}

/* Uniform scale (skin/scale_split.h): each joint scales by s_j about its bind position c_j before its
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

CS_INLINE void dlb_uniform_vertex(CS_VERTEX_ARGS, int signs, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf b[8];
  const lf k = blend_dq(pal, CS_DQ_UNIFORM_FLOATS, 0, prm.joint_count, geom, joints, weights, v, i0, signs, CS_WEIGHTS_RELATIVE, b);
  const v3 p1 = uniform_point(pal, prm.joint_count, joints, weights, v, i0, rest_position(geom, v));
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (CS_TANGENTS) t = dq_rotate(b, k, t);
  store(out, row, prm, v, i0, dq_point(b, k, p1), dq_rotate(b, k, rest_normal(geom, v)), t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_uniform(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_uniform_vertex(geom, joints, weights, tang, pal, out, prm, rows, row, CS_SIGNS_PER_VERTEX, i0, v, v - v_begin CS_TILE_ARG))
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_precomputed_uniform(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_uniform_vertex(geom, joints, weights, tang, pal, out, prm, rows, row, CS_SIGNS_PALETTE, i0, v, v - v_begin CS_TILE_ARG))
}

CS_INLINE void lbs_vertex(CS_VERTEX_ARGS, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf m[12], m0[12];
  blend_rows(pal, CS_LBS_FLOATS, prm.joint_count, joints, weights, v, i0, m, m0);
  const v3 n = rest_normal(geom, v);
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (CS_TANGENTS) CS_PICK_DIRECTION(t, rows_vector, m, m0, t)
  v3 nn;
  CS_PICK_DIRECTION(nn, rows_cofactor, m, m0, n)
  store(out, row, prm, v, i0, rows_point(m, rest_position(geom, v)), nn, t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_lbs(CS_KERNEL_ARGS) {
  CS_CHUNK(lbs_vertex(geom, joints, weights, tang, pal, out, prm, rows, row, i0, v, v - v_begin CS_TILE_ARG))
}

/* Two-phase (Section 4.2): phase one blends the scale/shear rows C'_i linearly, phase two is DLB of
 * the rigid C''_i (components 12..19 of each joint), with per-vertex antipodality or the palette's
 * signs. dlb-scale, and the general scale path of DLB and dlb-precomputed (skin/scale_split.h). */
CS_INLINE void dlb_scale_vertex(CS_VERTEX_ARGS, int signs, uint i0, uint v, uint vl CS_TILE_PARAM) {
  lf m[12], m0[12], b[8];
  blend_rows(pal, CS_TWO_PHASE_FLOATS, prm.joint_count, joints, weights, v, i0, m, m0);
  const lf k = blend_dq(pal, CS_TWO_PHASE_FLOATS, CS_LBS_FLOATS, prm.joint_count, geom, joints, weights, v, i0, signs, CS_WEIGHTS_ABSOLUTE, b);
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
  store(out, row, prm, v, i0, dq_point(b, k, p1), dq_rotate(b, k, n1), t, tw, vl CS_TILE_ARG);
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_scale(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_scale_vertex(geom, joints, weights, tang, pal, out, prm, rows, row, CS_SIGNS_PER_VERTEX, i0, v, v - v_begin CS_TILE_ARG))
}

kernel __attribute__((reqd_work_group_size(1, 1, 1))) void skin_dlb_scale_precomputed(CS_KERNEL_ARGS) {
  CS_CHUNK(dlb_scale_vertex(geom, joints, weights, tang, pal, out, prm, rows, row, CS_SIGNS_PALETTE, i0, v, v - v_begin CS_TILE_ARG))
}
