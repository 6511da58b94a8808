/* crowdskin kernel ABI: included by the host C++ and by the OpenCL C kernels (kernels/skin.cl).
 *
 * Data layouts (floats unless stated):
 *   rest geometry   geom[v * CS_GEOM_FLOATS + k]      k: px py pz nx ny nz t2 t2/w0^2, t2 =
 *                   (CS_DEGENERATE_BLEND * sum |w|)^2 in float (summed in slot order): the DLB
 *                   degenerate-blend threshold on |b0|^2, precomputed on the host (cs::cl::pack_rest);
 *                   t2/w0^2 is the same threshold for the blend of relative weights (below)
 *   rest tangents   tang[v * 4 + k]                   xyzw, w = handedness (only with CS_FLAG_TANGENTS)
 *   influences      joints[v * MAXINF + k] (ushort), weights[v * MAXINF + k]; MAXINF = 4 or 8
 *                   (a build option); slots sorted by |w| descending, unused slots weight 0. Slot 0 is
 *                   the heaviest influence: Algorithm 2 pivots on it and degenerate blends fall back to it.
 *                   The rigid and uniform DLB kernels (skin_dlb[_precomputed][_uniform]) get relative
 *                   weights instead: w_k / w_0 for k > 0, and slot 0 holds w_0 itself (all 0 where
 *                   w_0 is 0). DLB normalises the blend, so the common factor w_0 cancels, and the
 *                   kernel skips slot 0's 8 multiplies; the uniform kernels' scale blend multiplies
 *                   its relative sum by w_0 once.
 *   palette         tiled by blocks of CS_LANES instances (SIMD lanes = instances):
 *                   pal[((i / CS_LANES * joint_count + j) * COMPONENTS + c) * CS_LANES + i % CS_LANES]
 *                   so one block's palette is contiguous (joint-major, lanes innermost; a work-item
 *                   touches a few pages, not one per component row). COMPONENTS: CS_LBS_FLOATS (3x4
 *                   rows), CS_DQ_FLOATS (real xyzw, dual xyzw), CS_DQ_UNIFORM_FLOATS (the dq, then
 *                   s, (1 - s) c xyz: a uniform scale s about the joint's bind position c),
 *                   CS_TWO_PHASE_FLOATS (12 scale/shear rows, then 8 dq). The shared-scale DLB
 *                   kernels (skin_dlb[_precomputed]_shared) take CS_DQ_FLOATS per joint and one more
 *                   entry, joint_count - 1, whose first component is the lane's scale. palette_stride = the batch's lanes: the instance count rounded up
 *                   to CS_LANES (padding lanes hold copies).
 *   output          CS_LAYOUT_INSTANCE_MAJOR: out[i * instance_stride + v * S + k]  (each instance's
 *                   vertices contiguous, streams interleaved: position xyz, normal xyz, tangent xyzw;
 *                   instance_stride = vertex_count * S rounded up to an odd number of 16-float
 *                   lines, so every instance starts 64-byte aligned and the kernels can use
 *                   non-temporal stores, and a work-item's 16 store streams are an odd number of
 *                   lines apart: cs::cl::instance_stride)
 *                   CS_LAYOUT_VERTEX_MAJOR:   out[((i / CS_LANES * vertex_count + v) * S + k) * CS_LANES
 *                                              + i % CS_LANES]  (lanes, tiled like the palette)
 *                   S = CS_STREAM_FLOATS or CS_STREAM_FLOATS_TANGENTS.
 */
#ifndef CROWDSKIN_KERNELS_ABI_H
#define CROWDSKIN_KERNELS_ABI_H

#define CS_LANES 16
#define CS_GEOM_FLOATS 8
#define CS_GEOM_THRESHOLD 6
#define CS_GEOM_THRESHOLD_RELATIVE 7
#define CS_LBS_FLOATS 12
#define CS_DQ_FLOATS 8
#define CS_DQ_UNIFORM_FLOATS 12
#define CS_TWO_PHASE_FLOATS 20
#define CS_STREAM_FLOATS 6
#define CS_STREAM_FLOATS_TANGENTS 10
/* Vertices one work-item skins, in a loop, for its CS_LANES instances (instance-major output is staged
 * and written a tile at a time: skin.cl's CS_TILE_VERTICES). */
#define CS_WORK_GROUP_VERTICES 128

#define CS_LAYOUT_INSTANCE_MAJOR 0
#define CS_LAYOUT_VERTEX_MAJOR 1

#define CS_FLAG_TANGENTS 1u

/* Output formats (build option CS_FORMAT):
 *   CS_FORMAT_F32:   position xyz, normal xyz (tangent xyzw) as float32: 6 (10) words per vertex
 *   CS_FORMAT_OCT16: position xyz as float32, then the normal octahedral-encoded as two snorm16 in
 *                    one 32-bit word (x in the low half): 4 words (16 bytes) per vertex; no tangents
 *   CS_FORMAT_F16:   position xyz and normal xyz as IEEE half (round to nearest even), two per word
 *                    (the first in the low half): px|py, pz|nx, ny|nz: 3 words (12 bytes); no tangents */
#define CS_FORMAT_F32 0
#define CS_FORMAT_OCT16 1
#define CS_FORMAT_F16 2
#define CS_STREAM_FLOATS_OCT16 4
#define CS_STREAM_FLOATS_F16 3

/* A blended real part shorter than this times sum |w| is degenerate: the heaviest influence is used. */
#define CS_DEGENERATE_BLEND 1e-6f
/* A normal whose cofactor transform is shorter than this (relative) has collapsed: see the reference. */
#define CS_COLLAPSED_NORMAL 1e-12f

#ifdef __OPENCL_VERSION__
typedef uint cs_u32;
#else
#include <cstdint>
typedef std::uint32_t cs_u32;
#endif

/* Passed by value to every skinning kernel. */
typedef struct cs_skin_params {
  cs_u32 vertex_count;
  cs_u32 instance_count;  /* real instances; lanes >= instance_count are padding */
  cs_u32 palette_stride;  /* lanes in the batch: instance_count rounded up to CS_LANES */
  cs_u32 flags;           /* CS_FLAG_* */
  cs_u32 stream_floats;   /* S */
  cs_u32 joint_count;     /* palette entries per instance */
  cs_u32 instance_stride; /* floats between instances in the instance-major output */
  cs_u32 reserved;
} cs_skin_params;

#endif
