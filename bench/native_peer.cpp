// The peer to beat: the kernels' DLB and LBS in native C++ (-O3 -march=native, 2 threads), hand-
// vectorised the same way: GCC vector extensions of W floats = W instances of one vertex, tiled
// palettes (16 instances per block, joint-major, lanes innermost), rest data uniform across the
// lanes, rcp/rsqrt estimates with a Newton step, streaming stores; instance-major output through
// the same 8-vertex staging and transposes in groups of 16 values (whole 64-byte lines), or
// vertex-major lanes. With AVX-512, W = 16 (rcp14/rsqrt14, one 16 x 16 transpose per group); with
// AVX2 + FMA and no AVX-512, W = 8 (rcpps/rsqrtps, each block as two halves of 8 lanes, and each
// group's lines built from 4-float pieces of the tile, as the kernels' AVX2 flush; the variants
// tried are in docs/PERFORMANCE.md).
#include "anim/crowd.h"
#include "asset/synthetic.h"
#include "skin/skinner.h"
#include "ref/character_mesh.h"
#include "ref/skin.h"

#include <benchmark/benchmark.h>

#include <immintrin.h>
#include <sys/mman.h>

#include <cmath>
#include <limits>
#include <thread>
#include <vector>

// GCC 12's own AVX-512 headers trip -Wmaybe-uninitialized (_mm512_undefined_ps in rcp14/rsqrt14).
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#if defined(__AVX512F__) || (defined(__AVX2__) && defined(__FMA__))

namespace {

constexpr int L = CS_LANES;

struct Peer {
  cs::ref::Mesh mesh;
  std::vector<cs::skin::InstancePalette> dq_pal, lbs_pal;
  cs::skin::RestData rest;
  std::uint32_t joints{0}, lanes{0};
  std::vector<float> dq, lbs;  // tiled palettes
  float* out{nullptr};
  std::size_t out_floats{0};
  ~Peer() { std::free(out); }
};

Peer& peer(std::uint32_t n) {
  static std::map<std::uint32_t, std::unique_ptr<Peer>> cache;
  auto& p = cache[n];
  if (p) return *p;
  p = std::make_unique<Peer>();
  const auto c = cs::asset::make_synthetic(5002, 54, 4);
  p->rest = cs::skin::pack_rest(c);
  p->mesh = cs::ref::to_ref_mesh(c);
  p->joints = std::uint32_t(c.joints.size());
  p->lanes = cs::skin::palette_stride(n);
  const auto specs = cs::anim::varied_instances(c, n, 3, true, false);
  std::vector<cs::skin::InstancePalette> d, m;
  for (const auto& s : specs) {
    d.push_back(cs::anim::instance_palette(c, s, 0.1, cs::skin::Method::kDlb));
    m.push_back(cs::anim::instance_palette(c, s, 0.1, cs::skin::Method::kLbs));
  }
  p->dq = cs::skin::pack_palettes(cs::skin::Method::kDlb, d, p->lanes);
  p->lbs = cs::skin::pack_palettes(cs::skin::Method::kLbs, m, p->lanes);
  p->dq_pal = std::move(d);
  p->lbs_pal = std::move(m);
  // Large enough for both layouts (instance-major rows padded to 16 floats).
  p->out_floats = std::size_t(p->lanes) * cs::skin::instance_stride(p->rest.vertex_count, 6);
  const std::size_t huge = std::size_t(2) << 20, bytes = (p->out_floats * 4 + huge - 1) / huge * huge;
  p->out = static_cast<float*>(std::aligned_alloc(huge, bytes));
  madvise(p->out, bytes, MADV_HUGEPAGE);
  std::fill(p->out, p->out + p->out_floats, 0.f);
  return *p;
}

// The same maths as kernels/skin.cl, in GCC vector extensions: one vf is W instances of one vertex,
// as one float16 (float8) is in the kernels, with estimates of the same precision and streaming
// stores.
#if defined(__AVX512F__)
constexpr int W = 16;
typedef float vf __attribute__((vector_size(64)));
typedef int vi __attribute__((vector_size(64)));
inline vf load(const float* p) { return _mm512_loadu_ps(p); }  // std::vector data: 16-byte aligned only
inline void stream(float* dst, vf v) { _mm512_stream_ps(dst, v); }
inline vf fma(vf a, vf b, vf c) { return _mm512_fmadd_ps(a, b, c); }
inline vf rcp_est(vf x) { return _mm512_rcp14_ps(x); }
inline vf rsqrt_est(vf x) { return _mm512_rsqrt14_ps(x); }
// The lanes where !(n2 > t) (NaN included), and b with those lanes taken from q.
typedef __mmask16 Lanes;
inline Lanes not_greater(vf n2, vf t) { return _mm512_cmp_ps_mask(n2, t, _CMP_NGT_UQ); }
inline bool any(Lanes m) { return m != 0; }
inline vf blend(Lanes m, vf b, vf q) { return _mm512_mask_blend_ps(m, b, q); }
#else
constexpr int W = 8;
typedef float vf __attribute__((vector_size(32)));
typedef int vi __attribute__((vector_size(32)));
inline vf load(const float* p) { return _mm256_loadu_ps(p); }
inline void stream(float* dst, vf v) { _mm256_stream_ps(dst, v); }
inline vf fma(vf a, vf b, vf c) { return _mm256_fmadd_ps(a, b, c); }
inline vf rcp_est(vf x) { return _mm256_rcp_ps(x); }
inline vf rsqrt_est(vf x) { return _mm256_rsqrt_ps(x); }
typedef __m256 Lanes;
inline Lanes not_greater(vf n2, vf t) { return _mm256_cmp_ps(n2, t, _CMP_NGT_UQ); }
inline bool any(Lanes m) { return _mm256_movemask_ps(m) != 0; }
inline vf blend(Lanes m, vf b, vf q) { return _mm256_blendv_ps(b, q, m); }
#endif
inline vf splat(float x) { return vf{} + x; }
inline vf recip_nr(vf x) {
  const vf y = rcp_est(x);
  return y * (splat(2.f) - x * y);
}
inline vf rsqrt_nr(vf x) {
  const vf y = rsqrt_est(x);
  return y * fma(splat(-0.5f) * x * y, y, splat(1.5f));
}
struct V3 {
  vf x, y, z;
};
inline V3 cross(const V3& a, const V3& b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }

#if defined(__AVX512F__)
// 16 transposed rows of 16 (r[a][b] <-> r[b][a]), as the kernel's AVX-512 transpose: block swaps of B lanes.
void transpose(vf* r) {
  for (int B = 8; B >= 1; B /= 2)
    for (int q = 0; q < 16; ++q)
      if ((q & B) == 0) {
        const vf a = r[q], c = r[q + B];
        if (B == 8) {
          r[q] = __builtin_shufflevector(a, c, 0, 1, 2, 3, 4, 5, 6, 7, 16, 17, 18, 19, 20, 21, 22, 23);
          r[q + B] = __builtin_shufflevector(a, c, 8, 9, 10, 11, 12, 13, 14, 15, 24, 25, 26, 27, 28, 29, 30, 31);
        } else if (B == 4) {
          r[q] = __builtin_shufflevector(a, c, 0, 1, 2, 3, 16, 17, 18, 19, 8, 9, 10, 11, 24, 25, 26, 27);
          r[q + B] = __builtin_shufflevector(a, c, 4, 5, 6, 7, 20, 21, 22, 23, 12, 13, 14, 15, 28, 29, 30, 31);
        } else if (B == 2) {
          r[q] = __builtin_shufflevector(a, c, 0, 1, 16, 17, 4, 5, 20, 21, 8, 9, 24, 25, 12, 13, 28, 29);
          r[q + B] = __builtin_shufflevector(a, c, 2, 3, 18, 19, 6, 7, 22, 23, 10, 11, 26, 27, 14, 15, 30, 31);
        } else {
          r[q] = __builtin_shufflevector(a, c, 0, 16, 2, 18, 4, 20, 6, 22, 8, 24, 10, 26, 12, 28, 14, 30);
          r[q + B] = __builtin_shufflevector(a, c, 1, 17, 3, 19, 5, 21, 7, 23, 9, 25, 11, 27, 13, 29, 15, 31);
        }
      }
}
#endif

// Per-vertex output of lanes h..h+W-1 of one block: vertex-major writes the 6 lanes vectors at once;
// instance-major stages 8 vertices and writes each instance's run after the transposes (as the kernel).
struct Out {
  Out(const Peer& peer, std::uint32_t block, std::uint32_t half, bool im) : p(peer), blk(block), h(half), instance_major(im) {}
  const Peer& p;
  std::uint32_t blk, h;
  bool instance_major;
  static constexpr std::uint32_t kTile = 8;  // vertices, as the kernel's CS_TILE_VERTICES
  alignas(64) vf tile[kTile * 6];
  std::uint32_t staged{0}, first{0};
  void put(std::uint32_t v, const vf o[6]) {
    if (!instance_major) {
      float* dst = p.out + (std::size_t(blk) * p.rest.vertex_count + v) * 6 * L + h;
      for (int k = 0; k < 6; ++k) stream(dst + k * L, o[k]);
      return;
    }
    if (staged == 0) first = v;
    for (int k = 0; k < 6; ++k) tile[staged * 6 + std::uint32_t(k)] = o[k];
    if (++staged == kTile || v + 1 == p.rest.vertex_count) flush();
  }
  void flush() {
    const std::size_t stride = cs::skin::instance_stride(p.rest.vertex_count, 6);
    float* base = p.out + (std::size_t(blk) * L + h) * stride + std::size_t(first) * 6;
    const std::uint32_t n = staged * 6, full = n / 16 * 16;
    for (std::uint32_t g = 0; g < full; g += 16) {
#if defined(__AVX512F__)
      vf r[16];
      for (int q = 0; q < 16; ++q) r[q] = tile[g + std::uint32_t(q)];
      for (int c = 0; c < 16; c += W) transpose(r + c);
      for (int l = 0; l < W; ++l)
        for (int c = 0; c < 16; c += W) stream(base + std::size_t(l) * stride + g + std::size_t(c), r[c + l]);
#else
      // As the kernel's AVX2 flush: ymm built from 4-float pieces of the tile, a 4 x 4 transpose
      // within the halves, each instance's line as two streaming stores back to back.
      const float* t = reinterpret_cast<const float*>(tile + g);
      for (int a = 0; a < W; a += 4) {
        __m256 o[2][4];
        for (int hh = 0; hh < 2; ++hh) {
          __m256 y[4];
          for (int q = 0; q < 4; ++q)
            y[q] = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_load_ps(t + (8 * hh + q) * W + a)), _mm_load_ps(t + (8 * hh + q + 4) * W + a), 1);
          const __m256 u0 = _mm256_unpacklo_ps(y[0], y[1]), u1 = _mm256_unpackhi_ps(y[0], y[1]);
          const __m256 u2 = _mm256_unpacklo_ps(y[2], y[3]), u3 = _mm256_unpackhi_ps(y[2], y[3]);
          o[hh][0] = _mm256_castpd_ps(_mm256_unpacklo_pd(_mm256_castps_pd(u0), _mm256_castps_pd(u2)));
          o[hh][1] = _mm256_castpd_ps(_mm256_unpackhi_pd(_mm256_castps_pd(u0), _mm256_castps_pd(u2)));
          o[hh][2] = _mm256_castpd_ps(_mm256_unpacklo_pd(_mm256_castps_pd(u1), _mm256_castps_pd(u3)));
          o[hh][3] = _mm256_castpd_ps(_mm256_unpackhi_pd(_mm256_castps_pd(u1), _mm256_castps_pd(u3)));
        }
        for (int i = 0; i < 4; ++i) {
          float* dst = base + std::size_t(a + i) * stride + g;
          _mm256_stream_ps(dst, o[0][i]);
          _mm256_stream_ps(dst + 8, o[1][i]);
        }
      }
#endif
    }
    for (std::uint32_t g = full; g < n; ++g)
      for (int l = 0; l < W; ++l) base[std::size_t(l) * stride + g] = tile[g][l];
    staged = 0;
  }
};

template <bool kInstanceMajor>
void dlb_lanes(const Peer& p, std::uint32_t blk, std::uint32_t h) {
  const std::uint32_t V = p.rest.vertex_count, S = p.rest.slots;
  const float* pal = p.dq.data() + std::size_t(blk) * p.joints * 8 * L + h;
  Out out{p, blk, h, kInstanceMajor};
  for (std::uint32_t v = 0; v < V; ++v) {
    const std::uint16_t* jv = &p.rest.joints[std::size_t(v) * S];
    const float* wv = &p.rest.relative_weights[std::size_t(v) * S];  // w_k / w_0, as the kernel
    const float* q0 = pal + std::size_t(jv[0]) * 8 * L;
    vf b[8];
    for (int c = 0; c < 8; ++c) b[c] = load(q0 + c * L);
    for (std::uint32_t k = 1; k < S; ++k) {
      const float* q = pal + std::size_t(jv[k]) * 8 * L;
      const vf d = fma(load(q0 + 3 * L), load(q + 3 * L), fma(load(q0 + 2 * L), load(q + 2 * L), fma(load(q0 + L), load(q + L), fma(load(q0), load(q), splat(0.f)))));
      // -w where d < 0: d's sign bit xored in. (The mask was once splat(-0.f), that is 0.f + -0.f = +0,
      // so the peer never flipped a sign and the compiler dropped the dots; checking every lane found it.)
      const vf w = (vf)((vi)splat(wv[k]) ^ ((vi)d & (vi{} + std::numeric_limits<int>::min())));
      for (int c = 0; c < 8; ++c) b[c] = fma(load(q + c * L), w, b[c]);
    }
    vf n2 = fma(b[3], b[3], fma(b[2], b[2], fma(b[1], b[1], b[0] * b[0])));
    const float* g = &p.rest.geom[std::size_t(v) * CS_GEOM_FLOATS];
    const Lanes bad = not_greater(n2, splat(g[CS_GEOM_THRESHOLD_RELATIVE]));
    if (any(bad)) {
      for (int c = 0; c < 8; ++c) b[c] = blend(bad, b[c], load(q0 + c * L));
      const vf m = fma(b[3], b[3], fma(b[2], b[2], fma(b[1], b[1], b[0] * b[0])));
      n2 = blend(bad, n2, m);
    }
    const vf kk = splat(2.f) * recip_nr(n2);
    const V3 d0{b[0], b[1], b[2]}, de{b[4], b[5], b[6]};
    const V3 pp{splat(g[0]), splat(g[1]), splat(g[2])}, nn{splat(g[3]), splat(g[4]), splat(g[5])};
    // as the kernel: d0 x (d0 x p + a0 p + de) + a0 de - ae d0, one cross product fewer
    V3 u = cross(d0, pp);
    const V3 w{fma(pp.x, b[3], u.x + de.x), fma(pp.y, b[3], u.y + de.y), fma(pp.z, b[3], u.z + de.z)};
    const V3 r = cross(d0, w);
    vf o[6];
    o[0] = fma(fma(de.x, b[3], fma(-b[7], d0.x, r.x)), kk, pp.x);
    o[1] = fma(fma(de.y, b[3], fma(-b[7], d0.y, r.y)), kk, pp.y);
    o[2] = fma(fma(de.z, b[3], fma(-b[7], d0.z, r.z)), kk, pp.z);
    u = cross(d0, nn);
    const V3 m = cross(d0, {fma(nn.x, b[3], u.x), fma(nn.y, b[3], u.y), fma(nn.z, b[3], u.z)});
    o[3] = fma(m.x, kk, nn.x);
    o[4] = fma(m.y, kk, nn.y);
    o[5] = fma(m.z, kk, nn.z);
    out.put(v, o);
  }
}

template <bool kInstanceMajor>
void lbs_lanes(const Peer& p, std::uint32_t blk, std::uint32_t h) {
  const std::uint32_t V = p.rest.vertex_count, S = p.rest.slots;
  const float* pal = p.lbs.data() + std::size_t(blk) * p.joints * 12 * L + h;
  Out out{p, blk, h, kInstanceMajor};
  for (std::uint32_t v = 0; v < V; ++v) {
    const std::uint16_t* jv = &p.rest.joints[std::size_t(v) * S];
    const float* wv = &p.rest.weights[std::size_t(v) * S];
    vf m[12];
    const float* q0 = pal + std::size_t(jv[0]) * 12 * L;
    for (int c = 0; c < 12; ++c) m[c] = load(q0 + c * L) * wv[0];
    for (std::uint32_t k = 1; k < S; ++k) {
      const float* q = pal + std::size_t(jv[k]) * 12 * L;
      for (int c = 0; c < 12; ++c) m[c] = fma(load(q + c * L), splat(wv[k]), m[c]);
    }
    const float* g = &p.rest.geom[std::size_t(v) * CS_GEOM_FLOATS];
    const vf px = splat(g[0]), py = splat(g[1]), pz = splat(g[2]);
    vf o[6];
    for (int r = 0; r < 3; ++r) o[r] = fma(m[4 * r], px, fma(m[4 * r + 1], py, fma(m[4 * r + 2], pz, m[4 * r + 3])));
    // cofactor normal n.x (c1 x c2) + n.y (c2 x c0) + n.z (c0 x c1), c the 3x3's columns
    const V3 c0{m[0], m[4], m[8]}, c1{m[1], m[5], m[9]}, c2{m[2], m[6], m[10]};
    const V3 a = cross(c1, c2), b2 = cross(c2, c0), c3 = cross(c0, c1);
    const vf nx = splat(g[3]), ny = splat(g[4]), nz = splat(g[5]);
    const V3 n{fma(a.x, nx, fma(b2.x, ny, c3.x * nz)), fma(a.y, nx, fma(b2.y, ny, c3.y * nz)), fma(a.z, nx, fma(b2.z, ny, c3.z * nz))};
    const vf inv = rsqrt_nr(fma(n.x, n.x, fma(n.y, n.y, n.z * n.z)));
    o[3] = n.x * inv;
    o[4] = n.y * inv;
    o[5] = n.z * inv;
    out.put(v, o);
  }
}

// A whole block of L lanes, W at a time.
template <bool kInstanceMajor>
void dlb_block(const Peer& p, std::uint32_t blk) {
  for (std::uint32_t h = 0; h < std::uint32_t(L); h += W) dlb_lanes<kInstanceMajor>(p, blk, h);
}
template <bool kInstanceMajor>
void lbs_block(const Peer& p, std::uint32_t blk) {
  for (std::uint32_t h = 0; h < std::uint32_t(L); h += W) lbs_lanes<kInstanceMajor>(p, blk, h);
}

// The peer's block 0 against the double reference (all 16 lanes, every vertex: each lane of a group
// comes out of a different unpack): a benchmark of a wrong peer would prove nothing. Returns the
// largest position error.
double verify(const Peer& p, bool dlb, bool instance_major) {
  dlb ? (instance_major ? dlb_block<true>(p, 0) : dlb_block<false>(p, 0)) : (instance_major ? lbs_block<true>(p, 0) : lbs_block<false>(p, 0));
  _mm_sfence();
  const std::uint32_t V = p.rest.vertex_count;
  double e = 0;
  for (std::uint32_t l = 0; l < std::uint32_t(L); ++l) {
    const auto want = dlb ? cs::ref::skin_dlb(p.mesh, p.dq_pal[l].dqs) : cs::ref::skin_lbs(p.mesh, p.lbs_pal[l].matrices);
    for (std::uint32_t v = 0; v < V; ++v) {
      glm::dvec3 got;
      for (int k = 0; k < 3; ++k)
        got[k] = p.out[cs::skin::output_index(instance_major ? cs::skin::Layout::kInstanceMajor : cs::skin::Layout::kVertexMajor, l, v,
                                            std::uint32_t(k), V, 6)];
      e = std::max(e, glm::length(got - want.positions[v]));
    }
  }
  return e;
}

template <void (*F)(const Peer&, std::uint32_t), bool kDlb, bool kInstanceMajor>
void BM_NativePeer(benchmark::State& st) {
  Peer& p = peer(std::uint32_t(st.range(0)));
  if (const double e = verify(p, kDlb, kInstanceMajor); !(e < 1e-4)) {
    st.SkipWithError(("native peer differs from the reference by " + std::to_string(e)).c_str());
    return;
  }
  const std::uint32_t blocks = p.lanes / L;
  for (auto _ : st) {
    std::thread t([&] {
      for (std::uint32_t b = 1; b < blocks; b += 2) F(p, b);
    });
    for (std::uint32_t b = 0; b < blocks; b += 2) F(p, b);
    t.join();
    _mm_sfence();
  }
  st.counters["vertices/s"] = benchmark::Counter(double(p.rest.vertex_count) * double(st.range(0)), benchmark::Counter::kIsIterationInvariantRate);
}
void dlb_vm(const Peer& p, std::uint32_t b) { dlb_block<false>(p, b); }
void dlb_im(const Peer& p, std::uint32_t b) { dlb_block<true>(p, b); }
void lbs_vm(const Peer& p, std::uint32_t b) { lbs_block<false>(p, b); }
void lbs_im(const Peer& p, std::uint32_t b) { lbs_block<true>(p, b); }
// The output buffer is 2 MiB aligned with huge pages advised, as the Service's on PoCL.
BENCHMARK_TEMPLATE(BM_NativePeer, dlb_im, true, true)->Name("BM_NativePeer/dlb/instance-major")->Arg(256)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_TEMPLATE(BM_NativePeer, lbs_im, false, true)->Name("BM_NativePeer/lbs/instance-major")->Arg(256)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_TEMPLATE(BM_NativePeer, dlb_vm, true, false)->Name("BM_NativePeer/dlb/vertex-major")->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_TEMPLATE(BM_NativePeer, lbs_vm, false, false)->Name("BM_NativePeer/lbs/vertex-major")->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

#else  // neither AVX-512 nor AVX2 + FMA on the build machine

namespace {
void BM_NativePeer(benchmark::State& st) { st.SkipWithError("the native peer needs AVX-512 or AVX2 + FMA (-march=native found neither)"); }
BENCHMARK(BM_NativePeer);
}  // namespace

#endif
