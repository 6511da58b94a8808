// The peer to beat: the same DLB and LBS math in plain C++ (compiled -O3 -march=native, 2 threads),
// with the kernels' instance-vectorised layout: tiled palettes (16 instances per block, joint-major,
// lanes innermost), rest data uniform across the lanes, tiled vertex-major output with streaming
// stores. GCC vectorises the 16-lane loops.
#include "app/workload.h"
#include "asset/synthetic.h"
#include "cl/skinner.h"

#include <benchmark/benchmark.h>

#include <immintrin.h>

#include <cmath>
#include <thread>
#include <vector>

namespace {

constexpr int L = CS_LANES;

struct Peer {
  cs::cl::RestData rest;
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
  p->rest = cs::cl::pack_rest(c);
  p->joints = std::uint32_t(c.joints.size());
  p->lanes = cs::cl::palette_stride(n);
  const auto specs = cs::app::varied_instances(c, n, 3, true, false);
  std::vector<cs::cl::InstancePalette> d, m;
  for (const auto& s : specs) {
    d.push_back(cs::app::instance_palette(c, s, 0.1, cs::cl::Method::kDlb));
    m.push_back(cs::app::instance_palette(c, s, 0.1, cs::cl::Method::kLbs));
  }
  p->dq = cs::cl::pack_palettes(cs::cl::Method::kDlb, d, p->lanes);
  p->lbs = cs::cl::pack_palettes(cs::cl::Method::kLbs, m, p->lanes);
  p->out_floats = std::size_t(p->lanes) * p->rest.vertex_count * 6;
  p->out = static_cast<float*>(std::aligned_alloc(64, p->out_floats * 4));
  std::fill(p->out, p->out + p->out_floats, 0.f);
  return *p;
}

void stream16(float* dst, const float* v) { _mm512_stream_ps(dst, _mm512_loadu_ps(v)); }

void dlb_block(const Peer& p, std::uint32_t blk) {
  const std::uint32_t V = p.rest.vertex_count, S = p.rest.slots;
  const float* pal = p.dq.data() + std::size_t(blk) * p.joints * 8 * L;
  for (std::uint32_t v = 0; v < V; ++v) {
    alignas(64) float b[8][L] = {}, q0[8][L], o[6][L];
    const float* g = &p.rest.geom[std::size_t(v) * 6];
    for (std::uint32_t k = 0; k < S; ++k) {
      const float w = p.rest.weights[v * S + k];
      if (w == 0.f) continue;
      const float* q = pal + std::size_t(p.rest.joints[v * S + k]) * 8 * L;
      if (k == 0)
        for (int c = 0; c < 8; ++c)
          for (int l = 0; l < L; ++l) q0[c][l] = q[c * L + l];
      for (int l = 0; l < L; ++l) {
        const float d = q0[0][l] * q[l] + q0[1][l] * q[L + l] + q0[2][l] * q[2 * L + l] + q0[3][l] * q[3 * L + l];
        const float ws = d < 0 ? -w : w;
        for (int c = 0; c < 8; ++c) b[c][l] += ws * q[c * L + l];
      }
    }
    for (int l = 0; l < L; ++l) {
      const float inv = 1.f / std::sqrt(b[0][l] * b[0][l] + b[1][l] * b[1][l] + b[2][l] * b[2][l] + b[3][l] * b[3][l]);
      const float x = b[0][l] * inv, y = b[1][l] * inv, z = b[2][l] * inv, a = b[3][l] * inv;
      const float ex = b[4][l] * inv, ey = b[5][l] * inv, ez = b[6][l] * inv, ea = b[7][l] * inv;
      for (int s = 0; s < 2; ++s) {
        const float px = g[3 * s], py = g[3 * s + 1], pz = g[3 * s + 2];
        const float cx = y * pz - z * py + a * px, cy = z * px - x * pz + a * py, cz = x * py - y * px + a * pz;
        float rx = px + 2 * (y * cz - z * cy), ry = py + 2 * (z * cx - x * cz), rz = pz + 2 * (x * cy - y * cx);
        if (s == 0) {
          rx += 2 * (a * ex - ea * x + y * ez - z * ey);
          ry += 2 * (a * ey - ea * y + z * ex - x * ez);
          rz += 2 * (a * ez - ea * z + x * ey - y * ex);
        }
        o[3 * s][l] = rx;
        o[3 * s + 1][l] = ry;
        o[3 * s + 2][l] = rz;
      }
    }
    float* dst = p.out + (std::size_t(blk) * V + v) * 6 * L;
    for (int k = 0; k < 6; ++k) stream16(dst + k * L, o[k]);
  }
}

void lbs_block(const Peer& p, std::uint32_t blk) {
  const std::uint32_t V = p.rest.vertex_count, S = p.rest.slots;
  const float* pal = p.lbs.data() + std::size_t(blk) * p.joints * 12 * L;
  for (std::uint32_t v = 0; v < V; ++v) {
    alignas(64) float m[12][L] = {}, o[6][L];
    const float* g = &p.rest.geom[std::size_t(v) * 6];
    for (std::uint32_t k = 0; k < S; ++k) {
      const float w = p.rest.weights[v * S + k];
      if (w == 0.f) continue;
      const float* q = pal + std::size_t(p.rest.joints[v * S + k]) * 12 * L;
      for (int c = 0; c < 12; ++c)
        for (int l = 0; l < L; ++l) m[c][l] += w * q[c * L + l];
    }
    for (int l = 0; l < L; ++l) {
      for (int r = 0; r < 3; ++r) o[r][l] = m[4 * r][l] * g[0] + m[4 * r + 1][l] * g[1] + m[4 * r + 2][l] * g[2] + m[4 * r + 3][l];
      // cofactor normal
      const float a0 = m[0][l], a1 = m[1][l], a2 = m[2][l], b0 = m[4][l], b1 = m[5][l], b2 = m[6][l], c0 = m[8][l], c1 = m[9][l], c2 = m[10][l];
      const float nx = g[3], ny = g[4], nz = g[5];
      float ox = (b1 * c2 - b2 * c1) * nx + (b2 * c0 - b0 * c2) * ny + (b0 * c1 - b1 * c0) * nz;
      float oy = (a2 * c1 - a1 * c2) * nx + (a0 * c2 - a2 * c0) * ny + (a1 * c0 - a0 * c1) * nz;
      float oz = (a1 * b2 - a2 * b1) * nx + (a2 * b0 - a0 * b2) * ny + (a0 * b1 - a1 * b0) * nz;
      const float inv = 1.f / std::sqrt(ox * ox + oy * oy + oz * oz);
      o[3][l] = ox * inv;
      o[4][l] = oy * inv;
      o[5][l] = oz * inv;
    }
    float* dst = p.out + (std::size_t(blk) * V + v) * 6 * L;
    for (int k = 0; k < 6; ++k) stream16(dst + k * L, o[k]);
  }
}

template <void (*F)(const Peer&, std::uint32_t)>
void BM_NativePeer(benchmark::State& st) {
  Peer& p = peer(std::uint32_t(st.range(0)));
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
  st.SetLabel("native C++ -O3 -march=native, 2 threads, synthetic:5002,54,4, vertex-major lanes");
}
BENCHMARK_TEMPLATE(BM_NativePeer, dlb_block)->Arg(256)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_TEMPLATE(BM_NativePeer, lbs_block)->Arg(256)->Arg(4096)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
