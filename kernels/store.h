/* crowdskin kernels: output formats and stores (streaming, staged tiles and their transposes per ISA). */
#ifndef CROWDSKIN_KERNELS_STORE_H
#define CROWDSKIN_KERNELS_STORE_H

#include "common.h"

/* A vector store that bypasses the caches where the compiler can say so: the output is written once
 * and read by someone else. `p` must be aligned to the vector (64 or 32 bytes). */
CS_INLINE void store_stream(lf v, global float* p) {
#ifdef __clang__
  __builtin_nontemporal_store(v, (global lf*)p);
#else
  CS_VSTORE(v, 0, p);
#endif
}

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

CS_INLINE void store(global float* out, const size_t* row, const cs_skin_params prm, uint v, uint i0, v3 p, v3 n, v3 t, lf tw, uint vl CS_TILE_PARAM) {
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
  global float* o = out + cs_output_index(CS_LAYOUT_VERTEX_MAJOR, i0, v, 0, prm.vertex_count, CS_S);
  for (uint k = 0; k < CS_S; ++k) store_stream(s[k], o + k * CS_LANES);
#elif CS_TILED
  lf* at = tile + (size_t)vl * CS_S;
  _Pragma("unroll") for (uint k = 0; k < CS_S; ++k) at[k] = s[k];
#else
  float tmp[CS_STREAM_FLOATS_TANGENTS * CS_VEC];
  for (uint k = 0; k < CS_S; ++k) CS_VSTORE(s[k], 0, tmp + k * CS_VEC);
  const uint lanes = min((uint)CS_VEC, prm.instance_count - i0);
  for (uint l = 0; l < lanes; ++l) {
    global float* o = out + row[l] + (size_t)v * CS_S;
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
 * AVX-512: one whole 64-byte line to each instance, as two 32-byte streaming stores back to back.
 * Lane l's line is column l of the 16 staged rows; each ymm (8 values of 4 lanes) is loaded from
 * 4-float pieces of the tile so that only a 4 x 4 transpose within the 128-bit halves is shuffled
 * (2 unpacks per ymm against 4 for the register transpose). */
#define CS_UNPCK_LO_PS 0, 8, 1, 9, 4, 12, 5, 13
#define CS_UNPCK_HI_PS 2, 10, 3, 11, 6, 14, 7, 15
#define CS_UNPCK_LO_PD 0, 1, 8, 9, 4, 5, 12, 13
#define CS_UNPCK_HI_PD 2, 3, 10, 11, 6, 7, 14, 15
CS_INLINE void flush_group(global float* out, const size_t* row, const cs_skin_params prm, uint i0, uint v_begin, uint g, const lf* tile) {
  const uint lanes = min((uint)CS_VEC, prm.instance_count - i0);
  global float* base = out + (size_t)v_begin * CS_S + g * 16;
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
      global float8* p = (global float8*)(base + row[a + i]);
      __builtin_nontemporal_store(o[0][i], p);
      __builtin_nontemporal_store(o[1][i], p + 1);
    }
  }
}
#elif CS_TILED
/* Writes group g (staged vectors 16g..16g+15) of a tile staged from vertex v_begin: one 16 x 16
 * transpose (two 8 x 8 ones for float8), then one whole 64-byte line to each instance (the two
 * halves back to back for float8: whole lines stream faster than halves). Aligned:
 * instance_stride and v_begin * S (v_begin a multiple of CS_TILE_VERTICES) are multiples of 16. */
CS_INLINE void flush_group(global float* out, const size_t* row, const cs_skin_params prm, uint i0, uint v_begin, uint g, const lf* tile) {
  const uint lanes = min((uint)CS_VEC, prm.instance_count - i0);
  global float* base = out + (size_t)v_begin * CS_S + g * 16;
  lf r[16];
  _Pragma("unroll") for (int q = 0; q < 16; ++q) r[q] = tile[g * 16 + q];
  _Pragma("unroll") for (int h = 0; h < 16; h += CS_VEC) transpose(r + h);
  _Pragma("unroll") for (uint l = 0; l < CS_VEC; ++l) if (l < lanes) {
    _Pragma("unroll") for (int h = 0; h < 16; h += CS_VEC) store_stream(r[h + l], base + row[l] + h);
  }
}
#endif

#if CS_TILED
/* Writes the values of a tile of v_end - v_begin vertices from group g on, value by value: what a
 * short tile (the last of a work-item's range) leaves after its whole groups; nothing for a full one. */
CS_INLINE void flush_rest(global float* out, const size_t* row, const cs_skin_params prm, uint i0, uint v_begin, uint v_end, uint g, const lf* tile) {
  const uint n = (v_end - v_begin) * CS_S;
  const uint lanes = min((uint)CS_VEC, prm.instance_count - i0);
  global float* base = out + (size_t)v_begin * CS_S;
  for (uint f = g * 16; f < n; ++f) {
    float tmp[CS_VEC];
    CS_VSTORE(tile[f], 0, tmp);
    for (uint l = 0; l < lanes; ++l) base[row[l] + f] = tmp[l];
  }
}
#endif

#endif
