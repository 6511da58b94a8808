/* crowdskin kernel ABI: the constants, the parameter block and the index formulas of every buffer the
 * kernels read and write. Compiled by the host C++ (skin/contract.h) and by the OpenCL C kernels, so
 * each formula is written once; tests/skin/abi_test.cpp runs both sides and compares them.
 *
 * Buffers (floats unless stated):
 *   rest geometry   geom[v * CS_GEOM_FLOATS + k]   k: px py pz nx ny nz, then t2 and t2 / w0^2: the
 *                   DLB degenerate-blend threshold on |b0|^2, t2 = (CS_DEGENERATE_BLEND * sum |w|)^2
 *                   (float, summed in slot order), and the same for the relative weights below
 *   rest tangents   tang[v * 4 + k]                xyzw, w = handedness (built with CS_TANGENTS=1)
 *   influences      joints[v * MAXINF + k] (ushort), weights[v * MAXINF + k]; MAXINF = 4 or 8 (build
 *                   option CS_MAXINF); slots sorted by |w| descending, unused slots weight 0. Slot 0,
 *                   the heaviest, is Algorithm 2's pivot and the degenerate blends' fallback.
 *                   CS_WEIGHTS_RELATIVE kernels read w_k / w_0 for k > 0 with w_0 itself in slot 0
 *                   (all 0 where w_0 is 0): DLB normalises its blend, so the factor w_0 cancels.
 *   palette         cs_palette_index(): blocks of CS_LANES instances, joint-major, lanes innermost.
 *                   Floats per joint: CS_LBS_FLOATS (3x4 rows), CS_DQ_FLOATS (real xyzw, dual xyzw),
 *                   CS_DQ_UNIFORM_FLOATS (the dq, then s and (1 - s) c: a uniform scale about c),
 *                   CS_TWO_PHASE_FLOATS (12 scale/shear rows, then the dq). The shared-scale kernels
 *                   read one more entry, joint_count - 1, whose first component is the lane's scale.
 *   output          cs_output_index(): instance-major (each instance's vertices contiguous, every
 *                   instance 64-byte aligned, cs_instance_stride floats apart) or vertex-major (tiled
 *                   like the palette). Per vertex S = CS_STREAM_FLOATS* words, by format.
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
/* Vertices one work-item skins, in a loop, for its instances. */
#define CS_WORK_GROUP_VERTICES 128

#define CS_LAYOUT_INSTANCE_MAJOR 0
#define CS_LAYOUT_VERTEX_MAJOR 1

/* Output formats (build option CS_FORMAT):
 *   CS_FORMAT_F32:   position xyz, normal xyz (tangent xyzw) as float32: 6 (10) words per vertex
 *   CS_FORMAT_OCT16: position xyz as float32, then the normal octahedral-encoded as two snorm16 in
 *                    one 32-bit word (x in the low half): 4 words (16 bytes); no tangents
 *   CS_FORMAT_F16:   position xyz and normal xyz as IEEE half (round to nearest even), two per word
 *                    (the first in the low half): px|py, pz|nx, ny|nz: 3 words (12 bytes); no tangents */
#define CS_FORMAT_F32 0
#define CS_FORMAT_OCT16 1
#define CS_FORMAT_F16 2
#define CS_STREAM_FLOATS_OCT16 4
#define CS_STREAM_FLOATS_F16 3

/* How a dual quaternion kernel takes its signs and weights (arguments of blend_dq). */
#define CS_SIGNS_PALETTE 0    /* the palette's signs (dlb-precomputed) */
#define CS_SIGNS_PER_VERTEX 1 /* Algorithm 2: against slot 0's, per vertex */
#define CS_WEIGHTS_ABSOLUTE 0
#define CS_WEIGHTS_RELATIVE 1

/* A blended real part shorter than this times sum |w| is degenerate: the heaviest influence is used
 * (the kernels and the double-precision reference, dq::kDegenerateBlend). */
#define CS_DEGENERATE_BLEND 1e-6f
/* A normal whose cofactor transform is shorter than this (relative) has collapsed: see the reference. */
#define CS_COLLAPSED_NORMAL 1e-12f

#ifdef __OPENCL_VERSION__
typedef uint cs_u32;
typedef ulong cs_u64;
typedef size_t cs_size;
#define CS_ABI_FN inline __attribute__((always_inline))
#else
#include <cstddef>
#include <cstdint>
typedef std::uint32_t cs_u32;
typedef std::uint64_t cs_u64;
typedef std::size_t cs_size;
#define CS_ABI_FN inline
#endif

/* Passed by value to every skinning kernel. */
typedef struct cs_skin_params {
  cs_u32 vertex_count;
  cs_u32 instance_count;  /* real instances; lanes >= instance_count are padding */
  cs_u32 joint_count;     /* palette entries per instance */
  cs_u32 instance_stride; /* cs_instance_stride(vertex_count, S) */
} cs_skin_params;

/* One chunk of a launch's work list: a batch of one character's mesh (its rest data, its lanes'
 * palettes and output rows) cut into work-items. A launch walks the chunks [first_chunk, first_chunk +
 * chunk_count) of its chunk table; work-item g belongs to the last chunk whose item_begin <= g, and
 * within it the vertex chunks vary fastest (g - item_begin = block * vertex_chunks + vertex chunk), so
 * consecutive work-items share one lane block's palette in cache. Offsets are in elements of the
 * buffer they index: rest_base vertices into the rest streams (geometry CS_GEOM_FLOATS, influences
 * CS_MAXINF, tangents 4 per vertex), palette_base floats into the palettes, rows_base entries into
 * the row list, out_base floats into the output. */
typedef struct cs_chunk {
  cs_skin_params prm;   /* the batch's sizes, as one batch's launch would take them */
  cs_u32 item_begin;    /* the chunk's first work-item in the launch */
  cs_u32 vertex_chunks; /* work-items along the vertices per lane block (or per instance, small) */
  cs_u32 rest_base;     /* the mesh's first vertex in the rest streams */
  cs_u32 rows_base;     /* the batch's first lane in the row list */
  cs_u64 palette_base;  /* the batch's first palette float */
  cs_u64 out_base;      /* the batch's first output float */
} cs_chunk;

/* The lanes of a batch of n instances: n rounded up to CS_LANES (at least one block). */
CS_ABI_FN cs_u32 cs_palette_stride(cs_u32 n) { return n <= CS_LANES ? CS_LANES : (n + CS_LANES - 1) / CS_LANES * CS_LANES; }

/* Palette component c of joint j for instance (lane) i, with `comps` floats per joint and `joints`
 * entries per instance. */
CS_ABI_FN cs_size cs_palette_index(cs_u32 j, cs_u32 c, cs_u32 i, cs_u32 comps, cs_u32 joints) {
  return (((cs_size)(i / CS_LANES) * joints + j) * comps + c) * CS_LANES + i % CS_LANES;
}

/* The small-batch palette (kernels/skin_small.cl: batches of at most CS_SMALL_BATCH instances, the
 * lanes over vertices): each instance's joints contiguous, each joint's components contiguous.
 * CS_SMALL_BATCH is where the 16-lane kernels become the faster (docs/PERFORMANCE.md). */
#define CS_SMALL_BATCH 8
#define CS_SMALL_VERTICES 64 /* per work-item */
CS_ABI_FN cs_size cs_small_palette_index(cs_u32 j, cs_u32 c, cs_u32 i, cs_u32 comps, cs_u32 joints) {
  return ((cs_size)i * joints + j) * comps + c;
}

/* Floats from one instance's output to the next (instance-major): V * S rounded up to an odd number of
 * 16-float lines. Whole lines keep every instance aligned for streaming stores; an odd count keeps a
 * work-item's 16 store streams off the same memory banks (docs/PERFORMANCE.md). */
CS_ABI_FN cs_size cs_instance_stride(cs_u32 V, cs_u32 S) { return ((((cs_size)V * S + 15) / 16) | 1) * 16; }

/* Output word k of vertex v of instance i (V vertices, S words per vertex). */
CS_ABI_FN cs_size cs_output_index(cs_u32 layout, cs_u32 i, cs_u32 v, cs_u32 k, cs_u32 V, cs_u32 S) {
  return layout == CS_LAYOUT_INSTANCE_MAJOR ? (cs_size)i * cs_instance_stride(V, S) + (cs_size)v * S + k
                                            : (((cs_size)(i / CS_LANES) * V + v) * S + k) * CS_LANES + i % CS_LANES;
}

#endif
