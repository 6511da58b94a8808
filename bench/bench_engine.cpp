// The engine's runtime paths end to end (skin() + finish(), wall time per frame): a mixed crowd
// against the same vertices in one character, visibility, removal and repacking, blends, engine-fed
// poses and LOD switching. Counters: vertices/s (skinned vertices per second of wall time) and
// pose_us/instance where the host side is what changes. Run:
//   build/crowdskin_bench --benchmark_filter='Engine' --benchmark_repetitions=5 --benchmark_report_aggregates_only
#include "anim/pose.h"
#include "asset/synthetic.h"
#include "cl/runtime.h"
#include "engine/service.h"

#include <benchmark/benchmark.h>

#include <functional>
#include <map>
#include <memory>
#include <vector>

namespace {

const cs::asset::Character& synthetic(std::uint32_t vertices) {
  static std::map<std::uint32_t, cs::asset::Character> made;
  auto it = made.find(vertices);
  if (it == made.end()) it = made.emplace(vertices, cs::asset::make_synthetic(vertices, 54, 4)).first;
  return it->second;
}

crowdskin::InstanceDesc spread(int ch, int i) {
  crowdskin::InstanceDesc d;
  d.character = ch;
  d.time_offset = 0.037 * i;
  d.speed = 0.9 + 0.0003 * (i % 1000);
  d.root = crowdskin::Mat4::translation(i % 64, 0, i / 64);
  return d;
}

// Frames of `svc` until the benchmark stops; vertices/s counts `vertices` per frame.
void frames(benchmark::State& st, crowdskin::Service& svc, double vertices, const std::function<void(int)>& before = {}) {
  svc.skin();
  svc.finish();
  int f = 0;
  double pose_ms = 0, kernel_ms = 0, launches = 0;
  for (auto _ : st) {
    if (before) before(f);
    svc.advance(1.0 / 30);
    svc.skin();
    const auto s = svc.finish();
    pose_ms += s.pose_ms;
    kernel_ms += s.kernel_ms;
    launches += double(s.launches);
    ++f;
  }
  st.counters["vertices/s"] = benchmark::Counter(vertices, benchmark::Counter::kIsIterationInvariantRate);
  st.counters["pose_ms"] = benchmark::Counter(pose_ms, benchmark::Counter::kAvgIterations);
  st.counters["kernel_ms"] = benchmark::Counter(kernel_ms, benchmark::Counter::kAvgIterations);
  st.counters["launches"] = benchmark::Counter(launches, benchmark::Counter::kAvgIterations);
}

// A mixed crowd against the same vertices in one character, DLB (issue 15's baseline):
//   0: 20 characters of 1000..4800 vertices x 50 instances + 1 hero of 20000 vertices (2.92 M
//      vertices a frame; batches of 50 and a batch of 1, the small-batch kernel's);
//   1: one character of 2920 vertices x 1000 instances (the same vertices in full batches);
//   2: 50 characters of 1000..5900 vertices x 20 instances (3.45 M vertices a frame);
//   3: one character of 3450 vertices x 1000 instances (the same vertices);
//   4: a hero of 20000 vertices and a crowd character of 2900 vertices x 1000 (2.92 M vertices);
//   5: one character of 2920 vertices x 1000 instances (the same vertices as 4, as 1).
void BM_EngineMixedCrowd(benchmark::State& st) {
  crowdskin::Service svc;
  double vertices = 0;
  auto add = [&](std::uint32_t v, int n) {
    const int ch = crowdskin::add_character(svc, synthetic(v));
    for (int i = 0; i < n; ++i) svc.add_instance(spread(ch, i));
    vertices += double(n) * v;
  };
  switch (st.range(0)) {
    case 0:
      for (int k = 0; k < 20; ++k) add(std::uint32_t(1000 + 200 * k), 50);
      add(20000, 1);
      st.SetLabel("20 characters x 50 + 1 hero, 2.92 M vertices, DLB");
      break;
    case 2:
      for (int k = 0; k < 50; ++k) add(std::uint32_t(1000 + 100 * k), 20);
      st.SetLabel("50 characters x 20, 3.45 M vertices, DLB");
      break;
    case 3:
      add(3450, 1000);
      st.SetLabel("1 character x 1000, 3.45 M vertices, DLB");
      break;
    case 4:
      add(20000, 1);
      add(2900, 1000);
      st.SetLabel("1 hero + 1 character x 1000, 2.92 M vertices, DLB");
      break;
    default:
      add(2920, 1000);
      st.SetLabel("1 character x 1000, 2.92 M vertices, DLB");
  }
  frames(st, svc, vertices);
}
BENCHMARK(BM_EngineMixedCrowd)->DenseRange(0, 5)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);

// One hero alone: DLB and LBS at 1 instance of synthetic:5002,54,4 end to end (the small-batch kernel).
void BM_EngineHero(benchmark::State& st) {
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, synthetic(5002));
  svc.set_method(ch, st.range(0) ? crowdskin::Method::kLbs : crowdskin::Method::kDlb);
  svc.add_instance(spread(ch, 0));
  st.SetLabel(std::string("1 instance of synthetic:5002,54,4, ") + (st.range(0) ? "LBS" : "DLB"));
  frames(st, svc, 5002);
}
BENCHMARK(BM_EngineHero)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond)->UseRealTime()->MinTime(0.3);

// What PoCL's commands cost a frame (issue 15's fixed cost), each round ending in a wait as a frame's
// finish() does: 0: one launch of a kernel that writes 64 bytes; 1: a mapped 4 KiB buffer unmapped,
// mapped again ahead (non-blocking) and the launch, as the Service's frame on a host-unified device;
// 2: a 4 KiB non-blocking write and the launch (what a staging copy would take instead).
void BM_DeviceCommandCost(benchmark::State& st) {
  cs::cl::Runtime rt("");
  ::cl::Program p = rt.program("probe", "");
  ::cl::Kernel k(p, "probe_write");
  ::cl::Buffer out(rt.context(), CL_MEM_WRITE_ONLY, 256 * 16 * sizeof(float));
  ::cl::Buffer frame(rt.context(), CL_MEM_READ_ONLY | CL_MEM_ALLOC_HOST_PTR, 4096);
  std::vector<float> staging(1024, 1.f);
  k.setArg(0, out);
  k.setArg(1, 1.0f);
  auto& q = rt.queue();
  void* mapped = q.enqueueMapBuffer(frame, CL_TRUE, CL_MAP_WRITE_INVALIDATE_REGION, 0, 4096);
  for (auto _ : st) {
    if (st.range(0) == 1) {
      q.enqueueUnmapMemObject(frame, mapped);
      mapped = q.enqueueMapBuffer(frame, CL_FALSE, CL_MAP_WRITE_INVALIDATE_REGION, 0, 4096);
    } else if (st.range(0) == 2) {
      q.enqueueWriteBuffer(frame, CL_FALSE, 0, 4096, staging.data());
    }
    ::cl::Event e;
    q.enqueueNDRangeKernel(k, ::cl::NullRange, ::cl::NDRange(1), ::cl::NDRange(1), nullptr, &e);
    e.wait();
  }
  q.enqueueUnmapMemObject(frame, mapped);
  q.finish();
  st.SetLabel(st.range(0) == 0 ? "one launch" : st.range(0) == 1 ? "unmap + map ahead + launch" : "write + launch");
}
BENCHMARK(BM_DeviceCommandCost)->DenseRange(0, 2)->Unit(benchmark::kMicrosecond)->UseRealTime()->MinTime(0.3);

// 4096 instances of synthetic:5002,54,4 with 10 %, 50 % or 100 % of them visible (every k-th):
// the invisible ones cost nothing (vertices/s counts the visible).
void BM_EngineVisibility(benchmark::State& st) {
  const int percent = int(st.range(0));
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, synthetic(5002));
  int visible = 0;
  for (int i = 0; i < 4096; ++i) {
    svc.add_instance(spread(ch, i));
    const bool v = (i * percent) % 100 < percent;
    svc.set_visible(i, v);
    visible += v;
  }
  st.SetLabel(std::to_string(percent) + " % of 4096 visible, DLB");
  frames(st, svc, 5002.0 * visible);
}
BENCHMARK(BM_EngineVisibility)->Arg(10)->Arg(50)->Arg(100)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);

// Removal and repacking: every frame one instance removed and one added (1024 instances of
// synthetic:5002,54,4), against the same frames without (argument 0).
void BM_EngineRemoveRepack(benchmark::State& st) {
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, synthetic(5002));
  std::vector<int> ids;
  for (int i = 0; i < 1024; ++i) ids.push_back(svc.add_instance(spread(ch, i)));
  std::size_t next = 0;
  st.SetLabel(st.range(0) ? "remove + add one of 1024 per frame, DLB" : "1024 instances, no change, DLB");
  frames(st, svc, 5002.0 * 1024, [&](int f) {
    if (!st.range(0)) return;
    svc.remove_instance(ids[next]);
    ids[next] = svc.add_instance(spread(ch, f));
    next = (next + 1) % ids.size();
  });
}
BENCHMARK(BM_EngineRemoveRepack)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);

// Blends: 1024 instances playing 1, 2 or 3 weighted layers (pose_ms is the host's share; the kernels
// do not change).
void BM_EngineBlend(benchmark::State& st) {
  const int layers = int(st.range(0));
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, synthetic(5002));
  for (int i = 0; i < 1024; ++i) {
    auto d = spread(ch, i);
    for (int l = 0; l < layers && layers > 1; ++l) {
      crowdskin::ClipLayer cl;
      cl.weight = 1.0 + l;
      cl.time_offset = 0.3 * l + 0.01 * i;
      d.layers.push_back(cl);
    }
    svc.add_instance(d);
  }
  st.SetLabel(std::to_string(layers) + (layers == 1 ? " clip" : " blended layers") + " x 1024, DLB");
  frames(st, svc, 5002.0 * 1024);
}
BENCHMARK(BM_EngineBlend)->Arg(1)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);

// Engine-fed poses end to end: 1024 instances, each frame every instance's joint model matrices
// (argument 1) or local transforms (2) handed in, against the clip-sampled poses (0).
void BM_EngineFedPoses(benchmark::State& st) {
  const int mode = int(st.range(0));
  const auto& c = synthetic(5002);
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, c);
  for (int i = 0; i < 1024; ++i) svc.add_instance(spread(ch, i));
  // The engine's poses: the clip at 8 times, as floats.
  const std::size_t J = c.joints.size();
  std::vector<std::vector<float>> matrices(8, std::vector<float>(J * 16)), locals(8, std::vector<float>(J * 10));
  for (int k = 0; k < 8; ++k) {
    const auto pose = cs::anim::evaluate(c, 0, 0.1 * k, cs::asset::Wrap::kLoop);
    for (std::size_t j = 0; j < J; ++j) {
      const auto node = std::size_t(c.joints[j].node);
      for (int e = 0; e < 16; ++e) matrices[std::size_t(k)][j * 16 + std::size_t(e)] = float(pose.model[node][e / 4][e % 4]);
      const auto& l = pose.locals[node];
      const float v[10] = {float(l.translation.x), float(l.translation.y), float(l.translation.z), float(l.rotation.x), float(l.rotation.y),
                           float(l.rotation.z),    float(l.rotation.w),    float(l.scale.x),       float(l.scale.y),    float(l.scale.z)};
      std::copy(v, v + 10, locals[std::size_t(k)].begin() + std::ptrdiff_t(j * 10));
    }
  }
  st.SetLabel(mode == 0 ? "clip-sampled x 1024, DLB" : mode == 1 ? "engine-fed model matrices x 1024, DLB" : "engine-fed locals x 1024, DLB");
  frames(st, svc, 5002.0 * 1024, [&](int f) {
    for (int i = 0; i < 1024 && mode; ++i) {
      const auto& src = mode == 1 ? matrices[std::size_t((f + i) % 8)] : locals[std::size_t((f + i) % 8)];
      if (mode == 1) svc.set_pose_matrices(i, src.data(), J);
      else svc.set_pose_locals(i, src.data(), J);
    }
  });
}
BENCHMARK(BM_EngineFedPoses)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);

// LOD switching: 2048 instances of a two-LOD character (synthetic 5002 and 1250 vertices) on a
// 64-wide grid, switching at 16 m from the camera; argument 0: the camera still, 1: it moves 4 m a
// frame along the grid (about a tenth of the instances change LOD each frame).
void BM_EngineLodSwitch(benchmark::State& st) {
  crowdskin::Service svc;
  const int ch = crowdskin::add_character(svc, std::vector<cs::asset::Character>{synthetic(5002), synthetic(1250)});
  for (int i = 0; i < 2048; ++i) svc.add_instance(spread(ch, i));
  svc.set_lod_distances(ch, {16.0});
  st.SetLabel(st.range(0) ? "2 LODs, 2048 instances, camera moving, DLB" : "2 LODs, 2048 instances, camera still, DLB");
  double vertices = 0;
  frames(st, svc, 0, [&](int f) {
    if (st.range(0)) svc.set_camera(32, 0, double((f * 4) % 64) - 16);
  });
  for (const auto& o : svc.outputs()) vertices += double(o.skinned.size()) * svc.vertex_count(ch, o.lod);
  st.counters["vertices/s"] = benchmark::Counter(vertices, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_EngineLodSwitch)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(0.5);

}  // namespace
