// Kernel benchmarks: every kernel on the bundled crowd character and on the synthetic 5002-vertex,
// 54-joint, 4-influence mesh (the paper's model size), at 1, 16, 256 and 4096 instances.
// Iteration time is the device time from OpenCL profiling events (manual time); wall time per launch
// is reported beside it as the counter wall_ms. Counters: vertices/s (skinned vertices per second of
// device time) and bytes_written/s. Run: build/crowdskin_bench --benchmark_filter=Kernel
//   --benchmark_out=results.json --benchmark_out_format=json
#include "app/run.h"
#include "anim/crowd.h"
#include "asset/generate.h"
#include "asset/gltf_import.h"
#include "asset/synthetic.h"
#include "cl/probe.h"
#include "skin/skinner.h"

#include <benchmark/benchmark.h>

#include "engine/service.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <map>
#include <memory>

namespace {

cs::cl::Runtime& runtime() {
  static cs::cl::Runtime rt("");
  return rt;
}

// 0: crowd_walker; 1..4: synthetic:5002,54,K with K = 4, 1, 2, 8.
const cs::asset::Character& workload(int w) {
  static const auto walker = cs::asset::load_gltf(cs::asset::default_model_path());
  static std::map<int, cs::asset::Character> synth;
  if (w == 0) return walker;
  const std::uint32_t k = w == 1 ? 4 : w == 2 ? 1 : w == 3 ? 2 : 8;
  auto it = synth.find(w);
  if (it == synth.end()) it = synth.emplace(w, cs::asset::make_synthetic(5002, 54, k)).first;
  return it->second;
}
const char* workload_name(int w) {
  static const char* names[] = {"crowd_walker", "synthetic:5002,54,4", "synthetic:5002,54,1", "synthetic:5002,54,2", "synthetic:5002,54,8"};
  return names[w];
}

void BM_Kernel(benchmark::State& st) {
  const int w = int(st.range(0));
  const auto method = cs::skin::kMethods[std::size_t(st.range(1))].value;
  const auto n = std::uint32_t(st.range(2));
  const auto layout = cs::skin::Layout(st.range(3));
  const auto format = cs::skin::Format(st.range(4));
  const bool implicit = st.range(5) != 0;  // skin_dlb_implicit (DLB, vertex-major, f32 only)
  const auto path = cs::skin::ScalePath(st.range(6));
  const bool small = st.range(7) != 0;  // the small-batch kernel (kernels/skin_small.cl)
  auto& rt = runtime();
  const auto& c = workload(w);
  cs::skin::Skinner sk(rt, cs::skin::pack_rest(c));
  const std::uint32_t stride = cs::skin::palette_stride(n);
  const auto specs = cs::anim::varied_instances(c, n, 3, true, method == cs::skin::Method::kDlbScale);
  std::vector<cs::skin::InstancePalette> pal;
  for (const auto& s : specs) pal.push_back(cs::anim::instance_palette(c, s, 0.1, method));
  const auto kpath = std::max(path, cs::skin::batch_path(method, pal));
  const auto host = small ? cs::skin::pack_small(method, pal, kpath) : cs::skin::pack_palettes(method, pal, stride, kpath);
  cl::Buffer palette(rt.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, host.size() * 4, const_cast<float*>(host.data()));
  const std::size_t out_bytes = sk.output_floats(layout, n, stride, false, format) * 4;
  // As the Service allocates outputs (huge pages on PoCL); CROWDSKIN_BENCH_PLAIN_OUTPUT=1 for plain
  // CL_MEM_ALLOC_HOST_PTR buffers, to measure the difference.
  cl::Buffer out = std::getenv("CROWDSKIN_BENCH_PLAIN_OUTPUT")
                       ? cl::Buffer(rt.context(), CL_MEM_WRITE_ONLY | CL_MEM_ALLOC_HOST_PTR, out_bytes)
                       : rt.output_buffer(out_bytes, CL_MEM_WRITE_ONLY);
  const auto joints = std::uint32_t(c.joints.size());
  auto launch = [&] {
    return implicit ? sk.enqueue_implicit_dlb(palette, joints, n, stride, out)
                    : sk.enqueue(method, layout, palette, cs::skin::palette_entries(method, kpath, joints), n, stride, out, false, nullptr, format, kpath,
                                 nullptr, small);
  };
  launch().wait();  // compile, first touch
  double wall_ms = 0;
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    cl::Event ev = launch();
    ev.wait();
    wall_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const double s = double(ev.getProfilingInfo<CL_PROFILING_COMMAND_END>() - ev.getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-9;
    st.SetIterationTime(s);
  }
  const double verts = double(sk.vertex_count()) * n;
  st.counters["vertices/s"] = benchmark::Counter(verts, benchmark::Counter::kIsIterationInvariantRate);
  st.counters["bytes_written/s"] = benchmark::Counter(double(n) * sk.vertex_count() * 4.0 * sk.stream_floats(false, format),
                                                      benchmark::Counter::kIsIterationInvariantRate);
  st.counters["wall_ms"] = benchmark::Counter(wall_ms, benchmark::Counter::kAvgIterations);
  st.SetLabel(std::string(workload_name(w)) + " " + cs::skin::method_name(method) + " " +
              cs::skin::layout_name(layout) + (format == cs::skin::Format::kF32 ? std::string() : std::string("/") + cs::skin::format_name(format)) + (implicit ? "/implicit" : "") +
              (path != cs::skin::ScalePath::kRigid ? std::string("/") + cs::skin::scale_path_name(path) : std::string()) + (small ? "/small" : "") +
              " N=" + std::to_string(n));
}

// Every kernel x {crowd_walker, synthetic with 4, 1, 2, 8 influences} x 1..4096 instances, instance-major;
// the vertex-major (lanes) layout at 4096, the oct16 format, the implicit-vectoriser DLB kernel, and
// the small-batch kernels at 1, 3 and 8 instances.
// Arguments: workload, method, instances, layout, format, implicit, scale path, small.
void Args(benchmark::internal::Benchmark* b) {
  auto add = [&](std::vector<std::int64_t> a) {
    a.resize(8, 0);
    b->Args(a);
  };
  for (int w : {0, 1, 2, 3, 4})
    for (int m = 0; m < 4; ++m)
      for (int n : {1, 16, 256, 4096}) add({w, m, n});
  for (int m = 0; m < 4; ++m) add({1, m, 4096, 1});
  for (int m = 0; m < 4; ++m) add({1, m, 4096, 0, 1});  // 16-byte oct16 output
  for (int m = 0; m < 4; ++m) add({1, m, 4096, 0, 2});  // 12-byte f16 output
  // DLB in the scalar style of PoCL's implicit vectoriser against the explicit float16 kernel, both
  // vertex-major (the implicit kernel's stores are only contiguous across work-items there).
  add({1, 1, 256, 1});  // (4096 is above)
  for (int n : {256, 4096}) add({1, 1, n, 1, 0, 1});
  // The scale paths of DLB and dlb-precomputed (anim/scale_split.h): shared (the scale after the
  // rigid blend), uniform (12 floats per joint) and general (the two-phase kernel), the rigid
  // palettes promoted to them.
  for (int m : {1, 2})
    for (int path : {1, 2, 3}) add({1, m, 4096, 0, 0, 0, path});
  // The small-batch kernels (lanes over vertices) against the 16-lane ones above at 1 instance.
  for (int m : {0, 1, 2})
    for (int n : {1, 3, 8}) add({1, m, n, 0, 0, 0, 0, 1});
}
BENCHMARK(BM_Kernel)->Apply(Args)->UseManualTime()->Unit(benchmark::kMillisecond)->MinTime(0.2);

// DLB / LBS time on the workload, measured as pairs: each iteration launches LBS then DLB on
// the same instances and layout and keeps both device times, so that the shared machine's swings
// (10-40 % between runs here) hit both sides of each ratio alike. Reports the median of the paired
// ratios and the median times. Arguments: instances, layout.
void BM_DlbLbsRatio(benchmark::State& st) {
  const auto n = std::uint32_t(st.range(0));
  const auto layout = cs::skin::Layout(st.range(1));
  auto& rt = runtime();
  const auto& c = workload(1);
  cs::skin::Skinner sk(rt, cs::skin::pack_rest(c));
  const std::uint32_t stride = cs::skin::palette_stride(n), joints = std::uint32_t(c.joints.size());
  const auto specs = cs::anim::varied_instances(c, n, 3, true, false);
  cl::Buffer pal[2];
  const cs::skin::Method methods[2] = {cs::skin::Method::kLbs, cs::skin::Method::kDlb};
  for (int k = 0; k < 2; ++k) {
    std::vector<cs::skin::InstancePalette> p;
    for (const auto& s : specs) p.push_back(cs::anim::instance_palette(c, s, 0.1, methods[k]));
    const auto host = cs::skin::pack_palettes(methods[k], p, stride);
    pal[k] = cl::Buffer(rt.context(), CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, host.size() * 4, const_cast<float*>(host.data()));
  }
  cl::Buffer out = rt.output_buffer(sk.output_floats(layout, n, stride, false) * 4, CL_MEM_WRITE_ONLY);
  auto device_s = [&](int k) {
    cl::Event ev = sk.enqueue(methods[k], layout, pal[k], joints, n, stride, out, false);
    ev.wait();
    return double(ev.getProfilingInfo<CL_PROFILING_COMMAND_END>() - ev.getProfilingInfo<CL_PROFILING_COMMAND_START>()) * 1e-9;
  };
  device_s(0);
  device_s(1);  // compile, first touch
  std::vector<double> ratio, lbs, dlb;
  for (auto _ : st) {
    const double a = device_s(0), b = device_s(1);
    lbs.push_back(a);
    dlb.push_back(b);
    ratio.push_back(b / a);
    st.SetIterationTime(a + b);
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
  };
  const double verts = double(sk.vertex_count()) * n;
  st.counters["dlb_over_lbs"] = median(ratio);
  st.counters["lbs_vertices/s"] = verts / median(lbs);
  st.counters["dlb_vertices/s"] = verts / median(dlb);
  st.SetLabel(std::string("synthetic:5002,54,4 ") + cs::skin::layout_name(layout) + " N=" + std::to_string(n) + ", paired launches");
}
BENCHMARK(BM_DlbLbsRatio)->ArgsProduct({{256, 4096}, {0, 1}})->UseManualTime()->Unit(benchmark::kMillisecond)->MinTime(1.0);

}  // namespace

namespace {
void BM_Roofline(benchmark::State& st) {
  cs::cl::Roofline r;
  for (auto _ : st) r = cs::cl::measure_roofline(runtime());
  st.counters["write_GB/s"] = r.write_bytes_per_s / 1e9;
  st.counters["write_nt_GB/s"] = r.write_nt_bytes_per_s / 1e9;
  st.counters["write_nt_lanes_GB/s"] = r.write_nt_lanes_bytes_per_s / 1e9;  // the instance-major pattern
  st.counters["write_nt_lanes_even_GB/s"] = r.write_nt_lanes_even_bytes_per_s / 1e9;  // the same, an even line count apart
  st.counters["GFLOP/s"] = r.flops_per_s / 1e9;
  st.counters["fma_chains"] = r.fma_chains;  // the probe's accumulator count that gave it
  st.counters["dlb_roofline_Mv/s"] = cs::cl::roofline_vertices_per_s(r, 24, cs::skin::flops_per_vertex(cs::skin::Method::kDlb)) / 1e6;
  for (cs::skin::Method m : cs::skin::all_methods())  // for bench/summarize.py's per-row fractions
    st.counters[std::string("flop_per_vertex_") + cs::skin::method_name(m)] = cs::skin::flops_per_vertex(m);
}
BENCHMARK(BM_Roofline)->Iterations(1)->Unit(benchmark::kMillisecond);
}  // namespace

namespace {
// The scheduler end to end: pose evaluation, palette upload, kernels and results ready, per frame.
void BM_ServiceFrame(benchmark::State& st) {
  const auto method = cs::skin::kMethods[std::size_t(st.range(0))].value;
  const auto n = std::uint32_t(st.range(1));
  const auto& c = workload(1);
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, c);
  cs::app::add_instances(svc, ch, cs::anim::varied_descs(c, ch, n, 3, true, method == cs::skin::Method::kDlbScale));
  svc.skin(method);
  svc.finish();
  double t = 0, kernel_ms = 0, pose_ms = 0;
  for (auto _ : st) {
    svc.set_time(t += 1.0 / 30);
    svc.skin(method);
    const auto f = svc.finish();
    kernel_ms += f.kernel_ms;
    pose_ms += f.pose_ms;
  }
  st.counters["vertices/s"] = benchmark::Counter(double(c.mesh.vertex_count()) * n, benchmark::Counter::kIsIterationInvariantRate);
  st.counters["kernel_ms"] = benchmark::Counter(kernel_ms, benchmark::Counter::kAvgIterations);
  st.counters["pose_ms"] = benchmark::Counter(pose_ms, benchmark::Counter::kAvgIterations);
  st.SetLabel(std::string("Service end to end synthetic:5002,54,4 ") + cs::skin::method_name(method) + " N=" + std::to_string(n));
}
BENCHMARK(BM_ServiceFrame)->ArgsProduct({{0, 1, 2, 3}, {256, 4096}})->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.3);

// Pose evaluation alone: clip sampling, local-to-model and palette building for N instances, 1 thread.
// Second argument 1: without the character's bind, so DLB takes the matrix path instead of the dual
// quaternion one (anim::rigid_dq_skinning), for the comparison.
void BM_Pose(benchmark::State& st) {
  const auto method = cs::skin::kMethods[std::size_t(st.range(0))].value;
  const bool matrix_path = st.range(1) != 0;
  const auto& c = workload(1);
  const auto specs = cs::anim::varied_instances(c, 256, 3, true, method == cs::skin::Method::kDlbScale);
  const auto bind = cs::anim::two_phase_bind(c);
  double t = 0;
  for (auto _ : st) {
    t += 1.0 / 30;
    for (const auto& s : specs) benchmark::DoNotOptimize(cs::anim::instance_palette(c, s, t, method, matrix_path ? nullptr : &bind));
  }
  st.counters["instances/s"] = benchmark::Counter(256.0, benchmark::Counter::kIsIterationInvariantRate);
  st.SetLabel(std::string("pose evaluation, 1 thread, 54 joints, ") + cs::skin::method_name(method) + (matrix_path ? ", matrix path" : ""));
}
BENCHMARK(BM_Pose)->ArgsProduct({{0, 1, 2, 3}, {0}})->Args({1, 1})->Args({2, 1})->Unit(benchmark::kMillisecond);
}  // namespace
