// Reference (double-precision CPU) skinning throughput: the baseline the kernels are compared with.
// Counter: skinned vertices per second ("vertices/s").
#include "demo/candy_wrapper.h"
#include "ref/skin.h"

#include <benchmark/benchmark.h>

namespace {

const cs::demo::CandyWrapper& arm() {
  static const auto c = cs::demo::make_candy_wrapper(201, 64, glm::dvec3(0.0, 1.0, 0.0));
  return c;
}

void BM_RefLbs(benchmark::State& st) {
  const auto pal = cs::demo::twist_palette_matrices(arm(), 1.0);
  for (auto _ : st) benchmark::DoNotOptimize(cs::ref::skin_lbs(arm().mesh, pal));
  st.counters["vertices/s"] = benchmark::Counter(double(arm().mesh.vertex_count()), benchmark::Counter::kIsIterationInvariantRate);
}
void BM_RefDlb(benchmark::State& st) {
  const auto pal = cs::demo::twist_palette(arm(), 1.0);
  for (auto _ : st) benchmark::DoNotOptimize(cs::ref::skin_dlb(arm().mesh, pal));
  st.counters["vertices/s"] = benchmark::Counter(double(arm().mesh.vertex_count()), benchmark::Counter::kIsIterationInvariantRate);
}
void BM_RefDib(benchmark::State& st) {
  const auto pal = cs::demo::twist_palette(arm(), 1.0);
  for (auto _ : st) benchmark::DoNotOptimize(cs::ref::skin_dib(arm().mesh, pal));
  st.counters["vertices/s"] = benchmark::Counter(double(arm().mesh.vertex_count()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_RefLbs)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RefDlb)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RefDib)->Unit(benchmark::kMillisecond);

}  // namespace


