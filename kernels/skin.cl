/* crowdskin skinning kernels: LBS, DLB (per-vertex antipodality or precomputed signs), two-phase DLB.
 *
 * One work-item skins one vertex for CS_LANES (16) instances at once with explicit float16
 * arithmetic: rest data and joint indices are uniform across the lanes, palettes are joint-major
 * with instances innermost (see abi.h), so every palette component is one contiguous vload16.
 * NDRange: (palette_stride / CS_LANES, vertex_count rounded up to CS_WORK_GROUP_VERTICES), local
 * size (1, CS_WORK_GROUP_VERTICES): a work-group walks 64 consecutive vertices of the same 16
 * instances, so their palettes stay in L1 and each instance's output is written sequentially.
 *
 * Build options: -DCS_MAXINF=4|8 (influence slots per vertex), -DCS_LAYOUT=0|1 (output layout).
 * Every kernel follows the double-precision reference in host/ref (same fallbacks).
 */
#include "abi.h"

#ifndef CS_MAXINF
#define CS_MAXINF 4
#endif
#ifndef CS_LAYOUT
#define CS_LAYOUT CS_LAYOUT_INSTANCE_MAJOR
#endif

typedef float16 lf;
typedef int16 li;

typedef struct {
  lf x, y, z;
} v3;

inline v3 mk3(lf x, lf y, lf z) {
  v3 r;
  r.x = x;
  r.y = y;
  r.z = z;
  return r;
}
inline v3 splat3(float x, float y, float z) { return mk3((lf)(x), (lf)(y), (lf)(z)); }
inline v3 add3(v3 a, v3 b) { return mk3(a.x + b.x, a.y + b.y, a.z + b.z); }
inline v3 scale3(v3 a, lf s) { return mk3(a.x * s, a.y * s, a.z * s); }
inline v3 cross3(v3 a, v3 b) { return mk3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x); }
inline lf dot3(v3 a, v3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline v3 normalize3(v3 a) { return scale3(a, rsqrt(dot3(a, a))); }

/* ------------------------------------------------------------------ rest data */

inline v3 rest_position(global const float* geom, uint v) {
  global const float* g = geom + (size_t)v * CS_GEOM_FLOATS;
  return splat3(g[0], g[1], g[2]);
}
inline v3 rest_normal(global const float* geom, uint v) {
  global const float* g = geom + (size_t)v * CS_GEOM_FLOATS;
  return splat3(g[3], g[4], g[5]);
}

/* ------------------------------------------------------------------ dual quaternion blend */

inline void load_dq(global const float* pal, uint comps, uint offset, uint pstride, uint j, uint i0, lf q[8]) {
  global const float* p = pal + ((size_t)j * comps + offset) * pstride + i0;
  for (int c = 0; c < 8; ++c) q[c] = vload16(0, p + (size_t)c * pstride);
}

/* b = DLB of the vertex's influences, normalised (Eq. 11, Algorithm 1), with Algorithm 2 signs when
 * per_vertex, else the palette's signs. Degenerate lanes take slot 0's transform. */
inline void blend_dq(global const float* pal, uint comps, uint offset, uint pstride, global const ushort* joints,
                     global const float* weights, uint v, uint i0, int per_vertex, lf b[8]) {
  global const ushort* jv = joints + (size_t)v * CS_MAXINF;
  global const float* wv = weights + (size_t)v * CS_MAXINF;
  lf q0[8];
  load_dq(pal, comps, offset, pstride, jv[0], i0, q0);
  const float w0 = wv[0];
  float wabs = fabs(w0);
  for (int c = 0; c < 8; ++c) b[c] = q0[c] * w0;
  for (int k = 1; k < CS_MAXINF; ++k) {
    const float w = wv[k];
    if (w == 0.0f) continue; /* uniform across the lanes */
    wabs += fabs(w);
    lf q[8];
    load_dq(pal, comps, offset, pstride, jv[k], i0, q);
    lf wk = (lf)(w);
    if (per_vertex) {
      const lf d = q0[0] * q[0] + q0[1] * q[1] + q0[2] * q[2] + q0[3] * q[3];
      wk = select(wk, -wk, d < 0.0f);
    }
    for (int c = 0; c < 8; ++c) b[c] = fma(q[c], wk, b[c]);
  }
  lf n2 = b[0] * b[0] + b[1] * b[1] + b[2] * b[2] + b[3] * b[3];
  const float thr = CS_DEGENERATE_BLEND * wabs;
  const li degenerate = !(n2 > (lf)(thr * thr));
  for (int c = 0; c < 8; ++c) b[c] = select(b[c], q0[c], degenerate);
  n2 = select(n2, q0[0] * q0[0] + q0[1] * q0[1] + q0[2] * q0[2] + q0[3] * q0[3], degenerate);
  const lf inv = rsqrt(n2);
  for (int c = 0; c < 8; ++c) b[c] *= inv;
}

/* Algorithm 1 with Lemma 4: v' = v + 2 d0 x (d0 x v + a0 v) + 2 (a0 de - ae d0 + d0 x de). */
inline v3 dq_point(const lf b[8], v3 p) {
  const v3 d0 = mk3(b[0], b[1], b[2]), de = mk3(b[4], b[5], b[6]);
  const lf a0 = b[3], ae = b[7];
  const v3 r = cross3(d0, add3(cross3(d0, p), scale3(p, a0)));
  const v3 t = add3(add3(scale3(de, a0), scale3(d0, -ae)), cross3(d0, de));
  return add3(p, scale3(add3(r, t), (lf)(2.0f)));
}
inline v3 dq_rotate(const lf b[8], v3 n) {
  const v3 d0 = mk3(b[0], b[1], b[2]);
  return add3(n, scale3(cross3(d0, add3(cross3(d0, n), scale3(n, b[3]))), (lf)(2.0f)));
}

/* ------------------------------------------------------------------ matrix blend (LBS, phase one) */

inline void load_rows(global const float* pal, uint comps, uint pstride, uint j, uint i0, lf m[12]) {
  global const float* p = pal + (size_t)j * comps * pstride + i0;
  for (int c = 0; c < 12; ++c) m[c] = vload16(0, p + (size_t)c * pstride);
}

/* m = sum w_k C_k (3x4 rows); m0 = slot 0's matrix (the heaviest influence, for the fallbacks). */
inline void blend_rows(global const float* pal, uint comps, uint pstride, global const ushort* joints,
                       global const float* weights, uint v, uint i0, lf m[12], lf m0[12]) {
  global const ushort* jv = joints + (size_t)v * CS_MAXINF;
  global const float* wv = weights + (size_t)v * CS_MAXINF;
  load_rows(pal, comps, pstride, jv[0], i0, m0);
  for (int c = 0; c < 12; ++c) m[c] = m0[c] * wv[0];
  for (int k = 1; k < CS_MAXINF; ++k) {
    const float w = wv[k];
    if (w == 0.0f) continue;
    lf q[12];
    load_rows(pal, comps, pstride, jv[k], i0, q);
    for (int c = 0; c < 12; ++c) m[c] = fma(q[c], (lf)(w), m[c]);
  }
}

inline v3 rows_point(const lf m[12], v3 p) {
  return mk3(fma(m[0], p.x, fma(m[1], p.y, fma(m[2], p.z, m[3]))), fma(m[4], p.x, fma(m[5], p.y, fma(m[6], p.z, m[7]))),
             fma(m[8], p.x, fma(m[9], p.y, fma(m[10], p.z, m[11]))));
}
inline v3 rows_vector(const lf m[12], v3 p) {
  return mk3(fma(m[0], p.x, fma(m[1], p.y, m[2] * p.z)), fma(m[4], p.x, fma(m[5], p.y, m[6] * p.z)),
             fma(m[8], p.x, fma(m[9], p.y, m[10] * p.z)));
}
/* cofactor(M) n = n.x (m1 x m2) + n.y (m2 x m0) + n.z (m0 x m1), m_c the columns of the 3x3. */
inline v3 rows_cofactor(const lf m[12], v3 n) {
  const v3 c0 = mk3(m[0], m[4], m[8]), c1 = mk3(m[1], m[5], m[9]), c2 = mk3(m[2], m[6], m[10]);
  return add3(add3(scale3(cross3(c1, c2), n.x), scale3(cross3(c2, c0), n.y)), scale3(cross3(c0, c1), n.z));
}
/* A direction x through a (normalised), falling back to y (= fallback transform) then to `orig`
 * where it collapses: the reference's rule. */
inline v3 pick_direction(v3 x, v3 y, v3 orig) {
  const lf lx = dot3(x, x), ly = dot3(y, y), lo = dot3(orig, orig);
  const lf tiny = lo * (lf)(CS_COLLAPSED_NORMAL * CS_COLLAPSED_NORMAL);
  const li use_y = !(lx > tiny);
  const li use_o = use_y & !(ly > tiny);
  v3 r = mk3(select(x.x, y.x, use_y), select(x.y, y.y, use_y), select(x.z, y.z, use_y));
  const lf l = select(lx, ly, use_y);
  r = scale3(r, rsqrt(l));
  return mk3(select(r.x, orig.x, use_o), select(r.y, orig.y, use_o), select(r.z, orig.z, use_o));
}

/* ------------------------------------------------------------------ output */

inline void store(global float* out, const cs_skin_params prm, uint v, uint i0, v3 p, v3 n, v3 t, lf tw) {
  const uint S = prm.stream_floats;
  lf s[CS_STREAM_FLOATS_TANGENTS];
  s[0] = p.x;
  s[1] = p.y;
  s[2] = p.z;
  s[3] = n.x;
  s[4] = n.y;
  s[5] = n.z;
  s[6] = t.x;
  s[7] = t.y;
  s[8] = t.z;
  s[9] = tw;
#if CS_LAYOUT == CS_LAYOUT_VERTEX_MAJOR
  for (uint k = 0; k < S; ++k) vstore16(s[k], 0, out + ((size_t)v * S + k) * prm.palette_stride + i0);
#else
  float tmp[CS_STREAM_FLOATS_TANGENTS * CS_LANES];
  for (uint k = 0; k < S; ++k) vstore16(s[k], 0, tmp + k * CS_LANES);
  const uint lanes = min((uint)CS_LANES, prm.instance_count - i0);
  for (uint l = 0; l < lanes; ++l) {
    global float* o = out + ((size_t)(i0 + l) * prm.vertex_count + v) * S;
    for (uint k = 0; k < S; ++k) o[k] = tmp[k * CS_LANES + l];
  }
#endif
}

inline void rest_tangent(global const float* tang, const cs_skin_params prm, uint v, v3* t, lf* tw) {
  if (prm.flags & CS_FLAG_TANGENTS) {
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

inline void dlb_body(CS_KERNEL_ARGS, uint comps, uint offset, int per_vertex) {
  const uint i0 = get_global_id(0) * CS_LANES;
  const uint v = get_global_id(1);
  if (v >= prm.vertex_count) return;
  lf b[8];
  blend_dq(pal, comps, offset, prm.palette_stride, joints, weights, v, i0, per_vertex, b);
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (prm.flags & CS_FLAG_TANGENTS) t = dq_rotate(b, t);
  store(out, prm, v, i0, dq_point(b, rest_position(geom, v)), dq_rotate(b, rest_normal(geom, v)), t, tw);
}

kernel __attribute__((reqd_work_group_size(1, CS_WORK_GROUP_VERTICES, 1))) void skin_dlb(CS_KERNEL_ARGS) {
  dlb_body(geom, joints, weights, tang, pal, out, prm, CS_DQ_FLOATS, 0, 1);
}

kernel __attribute__((reqd_work_group_size(1, CS_WORK_GROUP_VERTICES, 1))) void skin_dlb_precomputed(CS_KERNEL_ARGS) {
  dlb_body(geom, joints, weights, tang, pal, out, prm, CS_DQ_FLOATS, 0, 0);
}

kernel __attribute__((reqd_work_group_size(1, CS_WORK_GROUP_VERTICES, 1))) void skin_lbs(CS_KERNEL_ARGS) {
  const uint i0 = get_global_id(0) * CS_LANES;
  const uint v = get_global_id(1);
  if (v >= prm.vertex_count) return;
  lf m[12], m0[12];
  blend_rows(pal, CS_LBS_FLOATS, prm.palette_stride, joints, weights, v, i0, m, m0);
  const v3 n = rest_normal(geom, v);
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (prm.flags & CS_FLAG_TANGENTS) t = pick_direction(rows_vector(m, t), rows_vector(m0, t), t);
  store(out, prm, v, i0, rows_point(m, rest_position(geom, v)), pick_direction(rows_cofactor(m, n), rows_cofactor(m0, n), n),
        t, tw);
}

/* Two-phase (Section 4.2): phase one blends the scale/shear rows C'_i linearly, phase two is DLB of
 * the rigid C''_i (components 12..19 of each joint), per-vertex antipodality. */
kernel __attribute__((reqd_work_group_size(1, CS_WORK_GROUP_VERTICES, 1))) void skin_dlb_scale(CS_KERNEL_ARGS) {
  const uint i0 = get_global_id(0) * CS_LANES;
  const uint v = get_global_id(1);
  if (v >= prm.vertex_count) return;
  lf m[12], m0[12], b[8];
  blend_rows(pal, CS_TWO_PHASE_FLOATS, prm.palette_stride, joints, weights, v, i0, m, m0);
  blend_dq(pal, CS_TWO_PHASE_FLOATS, CS_LBS_FLOATS, prm.palette_stride, joints, weights, v, i0, 1, b);
  const v3 n = rest_normal(geom, v);
  const v3 p1 = rows_point(m, rest_position(geom, v));
  const v3 n1 = pick_direction(rows_cofactor(m, n), rows_cofactor(m0, n), n);
  v3 t;
  lf tw;
  rest_tangent(tang, prm, v, &t, &tw);
  if (prm.flags & CS_FLAG_TANGENTS) t = dq_rotate(b, pick_direction(rows_vector(m, t), rows_vector(m0, t), t));
  store(out, prm, v, i0, dq_point(b, p1), dq_rotate(b, n1), t, tw);
}
