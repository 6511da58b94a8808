/* crowdskin kernels: 3x4 matrix blending (LBS, phase one of two-phase) and transforms of points, vectors, normals. */
#ifndef CROWDSKIN_KERNELS_MATRIX_MATH_H
#define CROWDSKIN_KERNELS_MATRIX_MATH_H

#include "common.h"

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

#endif
