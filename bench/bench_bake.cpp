// Offline bakes are bound by writing: each format's MB/s and frames/s for a crowd of the bundled
// character, against the disk's own rate measured in the same iteration (disk_seconds() writes the
// same number of bytes in frame-sized files through the bake's own writer); `of_disk` is the bake's
// fraction of it. Every measurement starts after a sync and ends with one, so that what the page
// cache holds is counted as written only once it is on disk.
// Run (several minutes at 2000 instances; CROWDSKIN_BAKE_INSTANCES and CROWDSKIN_BAKE_FRAMES change
// the crowd, CROWDSKIN_BAKE_DIR where it goes, /tmp by default):
//   build/crowdskin_bench --benchmark_filter='Bake' --benchmark_repetitions=3 --benchmark_report_aggregates_only
#include "app/bake.h"
#include "asset/generate.h"
#include "io/write.h"

#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

namespace {

namespace fs = std::filesystem;

std::uint32_t env_or(const char* name, std::uint32_t fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::uint32_t(std::strtoul(v, nullptr, 10)) : fallback;
}
std::uint32_t instances() { return env_or("CROWDSKIN_BAKE_INSTANCES", 2000); }
std::uint32_t frames() { return env_or("CROWDSKIN_BAKE_FRAMES", 8); }
fs::path scratch(const std::string& name) {
  const char* d = std::getenv("CROWDSKIN_BAKE_DIR");
  return fs::path(d && *d ? d : fs::temp_directory_path().string()) / ("crowdskin-bench-" + name + "-" + std::to_string(getpid()));
}

// The bundled character's raw frame for the crowd: vertices x (position, normal, tangent) floats.
std::size_t frame_bytes() { return std::size_t(instances()) * 5108 * 10 * sizeof(float); }

// Every byte under `dir` (a bake's frames, pages or layers, and its manifest).
std::uint64_t bytes_under(const fs::path& dir) {
  std::uint64_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) n += e.file_size();
  return n;
}

// Seconds to write `bytes_total` in frame-sized files through the bake's own writer, then sync: the
// disk's rate for what a bake writes, measured next to each bake (a shared disk's rate drifts).
double disk_seconds(std::uint64_t bytes_total) {
  const fs::path dir = scratch("disk");
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<char> frame(frame_bytes(), 1);
  ::sync();
  const auto t0 = std::chrono::steady_clock::now();
  for (std::uint64_t done = 0, f = 0; done < bytes_total; done += frame.size(), ++f) {
    const std::size_t n = std::size_t(std::min<std::uint64_t>(frame.size(), bytes_total - done));
    cs::io::write_file(dir / ("f" + std::to_string(f)), frame.data(), n);
  }
  ::sync();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fs::remove_all(dir);
  ::sync();
  return s;
}

// Each iteration bakes the crowd (timed, to the final sync) and then writes as many bytes with the
// disk probe: MB/s of the bake, the probe's MB/s and the bake's fraction of it, pair by pair.
void bake_format(benchmark::State& st, cs::app::BakeFormat format) {
  cs::app::BakeOptions o;
  o.model = cs::asset::default_model_path();
  o.instances = instances();
  o.frame_begin = 0;
  o.frame_end = frames();
  o.format = format;
  o.progress = cs::app::ProgressMode::kOff;
  const fs::path dir = scratch(cs::app::bake_format_name(format));
  o.out_dir = dir.string();
  std::uint64_t bytes = 0;
  double bake_s = 0, disk_s = 0;
  for (auto _ : st) {
    fs::remove_all(dir);
    ::sync();
    const auto t0 = std::chrono::steady_clock::now();
    cs::app::bake(o);
    ::sync();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    st.SetIterationTime(s);
    const std::uint64_t b = bytes_under(dir);
    fs::remove_all(dir);
    bytes += b;
    bake_s += s;
    disk_s += disk_seconds(b);
  }
  st.counters["MB/s"] = double(bytes) / 1e6 / bake_s;
  st.counters["disk_MB/s"] = double(bytes) / 1e6 / disk_s;
  st.counters["of_disk"] = disk_s / bake_s;
  st.counters["frames/s"] = double(frames()) * double(st.iterations()) / bake_s;
  st.counters["instances"] = instances();
}

}  // namespace

BENCHMARK_CAPTURE(bake_format, raw, cs::app::BakeFormat::kRaw)->Name("BM_Bake/raw")->Unit(benchmark::kSecond)->Iterations(1)->UseManualTime();
BENCHMARK_CAPTURE(bake_format, vat, cs::app::BakeFormat::kVat)->Name("BM_Bake/vat")->Unit(benchmark::kSecond)->Iterations(1)->UseManualTime();
BENCHMARK_CAPTURE(bake_format, glb, cs::app::BakeFormat::kGlb)->Name("BM_Bake/glb")->Unit(benchmark::kSecond)->Iterations(1)->UseManualTime();
BENCHMARK_CAPTURE(bake_format, usd, cs::app::BakeFormat::kUsd)->Name("BM_Bake/usd")->Unit(benchmark::kSecond)->Iterations(1)->UseManualTime();
