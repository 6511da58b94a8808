/* crowdskin kernels: dual quaternion blending (Eq. 11, Algorithm 2) and transforms (Algorithm 1). */
#ifndef CROWDSKIN_KERNELS_DQ_MATH_H
#define CROWDSKIN_KERNELS_DQ_MATH_H

#include "common.h"

/* A compiler barrier on x86 with AVX but not AVX-512: after it the blend loads each palette component
 * again (from L1) instead of spilling the values it loaded for the sign dots (16 ymm registers). */
#if defined(__clang__) && defined(__x86_64__) && defined(__AVX__) && !defined(__AVX512F__)
#define CS_RELOAD_BARRIER() __asm__ volatile("" ::: "memory")
#else
#define CS_RELOAD_BARRIER()
#endif

CS_INLINE void load_dq(global const float* pal, uint comps, uint offset, uint joints, uint j, uint i0, lf q[8]) {
  global const float* p = palette_at(pal, comps, offset, joints, j, i0);
  _Pragma("unroll") for (int c = 0; c < 8; ++c) q[c] = CS_VLOAD(0, p + c * CS_LANES);
}

/* b = DLB of the vertex's influences (Eq. 11), not normalised; `signs` CS_SIGNS_PER_VERTEX (Algorithm
 * 2) or CS_SIGNS_PALETTE, `weight_kind` CS_WEIGHTS_ABSOLUTE or CS_WEIGHTS_RELATIVE (abi.h). Returns
 * k = 2 / |b0|^2, which dq_point and dq_rotate apply instead of normalising b: every term of
 * Algorithm 1 is a product of two components of b / |b0|, so b may carry any common factor (w_0 for
 * relative weights). Degenerate lanes (|b0| <= CS_DEGENERATE_BLEND * sum |w|) take slot 0's transform. */
CS_INLINE lf blend_dq(global const float* pal, uint comps, uint offset, uint pjoints, global const float* geom,
                      global const ushort* joints, global const float* weights, uint v, uint i0, int signs, int weight_kind,
                      lf b[8]) {
  global const ushort* jv = joints + (size_t)v * CS_MAXINF;
  global const float* wv = weights + (size_t)v * CS_MAXINF;
  lf q0[8];
  load_dq(pal, comps, offset, pjoints, jv[0], i0, q0);
  if (weight_kind == CS_WEIGHTS_RELATIVE) {
    _Pragma("unroll") for (int c = 0; c < 8; ++c) b[c] = q0[c];
  } else {
    const float w0 = wv[0];
    _Pragma("unroll") for (int c = 0; c < 8; ++c) b[c] = q0[c] * w0;
  }
  /* Algorithm 2's signs for every influence first, then the sums (independent chains). -w where
   * q0 . q < 0, as the dot's sign bit xored in; the dot starts from +0 so that it is never -0: a zero
   * dot (not < 0) keeps w, as in the reference. */
  lf wk[CS_MAXINF];
  _Pragma("unroll") for (int k = 1; k < CS_MAXINF; ++k) {
    wk[k] = (lf)(wv[k]);
    if (signs == CS_SIGNS_PER_VERTEX) {
      global const float* p = palette_at(pal, comps, offset, pjoints, jv[k], i0);
      const lf d = fma(q0[1], CS_VLOAD(0, p + CS_LANES), fma(q0[0], CS_VLOAD(0, p), (lf)(0.0f))) +
                   fma(q0[3], CS_VLOAD(0, p + 3 * CS_LANES), q0[2] * CS_VLOAD(0, p + 2 * CS_LANES));
      wk[k] = as_lf(as_li(wk[k]) ^ (as_li(d) & (li)(0x80000000)));
    }
  }
  if (signs == CS_SIGNS_PER_VERTEX) CS_RELOAD_BARRIER();
  _Pragma("unroll") for (int k = 1; k < CS_MAXINF; ++k) {
    lf q[8];
    load_dq(pal, comps, offset, pjoints, jv[k], i0, q);
    _Pragma("unroll") for (int c = 0; c < 8; ++c) b[c] = fma(q[c], wk[k], b[c]);
  }
  lf n2 = fma(b[1], b[1], b[0] * b[0]) + fma(b[3], b[3], b[2] * b[2]);
  /* (CS_DEGENERATE_BLEND * sum |w|)^2, precomputed by the host (abi.h). */
  const li degenerate =
      !(n2 > (lf)(geom[(size_t)v * CS_GEOM_FLOATS + (weight_kind == CS_WEIGHTS_RELATIVE ? CS_GEOM_THRESHOLD_RELATIVE : CS_GEOM_THRESHOLD)]));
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

#endif
