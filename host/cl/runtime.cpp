#include "cl/runtime.h"

#include "cl/embedded.h"
#include "cl/errors.h"

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <iterator>
#include <sstream>

#include <sys/mman.h>

namespace cs::cl {
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return s;
}

std::string available(const std::vector<DeviceInfo>& all) {
  std::string s;
  for (const auto& d : all) s += "\n  [" + std::to_string(d.global_index) + "] " + d.name + " (" + d.platform_name + ", " + d.type + ")";
  return s;
}

std::uint64_t fnv1a(const std::string& s, std::uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::filesystem::path cache_dir() {
  namespace fs = std::filesystem;
  if (const char* e = std::getenv("CROWDSKIN_CACHE_DIR"); e && *e) return e;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return fs::path(x) / "crowdskin";
  if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".cache" / "crowdskin";
  return {};
}

::cl::Device device_at(const DeviceInfo& info) {
  std::vector<::cl::Platform> platforms;
  ::cl::Platform::get(&platforms);
  std::vector<::cl::Device> devices;
  platforms.at(std::size_t(info.platform_index)).getDevices(CL_DEVICE_TYPE_ALL, &devices);
  return devices.at(std::size_t(info.device_index));
}

}  // namespace

DeviceInfo select_device(const std::string& selector_in) {
  std::string selector = selector_in;
  std::string source = "--device";
  if (selector.empty()) {
    if (const char* e = std::getenv("CROWDSKIN_DEVICE"); e && *e) {
      selector = e;
      source = "CROWDSKIN_DEVICE";
    }
  }
  const auto all = list_devices();
  if (all.empty()) throw NoDevice("no OpenCL device found on any platform");
  if (selector.empty()) {
    for (const auto& d : all)
      if (d.type == "CPU") return d;
    return all.front();
  }
  const bool numeric = std::all_of(selector.begin(), selector.end(), [](unsigned char c) { return std::isdigit(c); });
  if (numeric) {
    const long k = std::strtol(selector.c_str(), nullptr, 10);
    for (const auto& d : all)
      if (d.global_index == k) return d;
  } else {
    const std::string s = lower(selector);
    for (const auto& d : all)
      if (lower(d.name).find(s) != std::string::npos || lower(d.platform_name).find(s) != std::string::npos ||
          lower(d.vendor).find(s) != std::string::npos)
        return d;
  }
  throw NoDevice(source + " '" + selector + "' matches no OpenCL device; there are:" + available(all));
}

Runtime::Runtime(const std::string& selector) {
  info_ = select_device(selector);
  try {
    device_ = device_at(info_);
    context_ = ::cl::Context(device_);
    queue_ = ::cl::CommandQueue(context_, device_, CL_QUEUE_PROFILING_ENABLE);
  } catch (const ::cl::Error& e) {
    fail(e, "creating the context and queue");
  }
}

Runtime::Runtime(cl_context context, cl_command_queue queue) {
  try {
    context_ = ::cl::Context(context, true);
    queue_ = ::cl::CommandQueue(queue, true);
    device_ = queue_.getInfo<CL_QUEUE_DEVICE>();
    profiling_ = (queue_.getInfo<CL_QUEUE_PROPERTIES>() & CL_QUEUE_PROFILING_ENABLE) != 0;
    const std::string name = device_.getInfo<CL_DEVICE_NAME>();
    for (const auto& d : list_devices())
      if (d.name == name.c_str()) info_ = d;
    if (info_.name.empty()) info_.name = name;
  } catch (const ::cl::Error& e) {
    fail(e, "adopting the caller's context and queue");
  }
}

::cl::Buffer Runtime::output_buffer(std::size_t bytes, cl_mem_flags flags) {
  constexpr std::size_t kHuge = std::size_t(2) << 20;
  if (info_.host_unified_memory && bytes >= kHuge) {
    const std::size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
    if (void* mem = std::aligned_alloc(kHuge, rounded)) {
      madvise(mem, rounded, MADV_HUGEPAGE);  // advice: without transparent huge pages it is a no-op
      try {
        ::cl::Buffer b(context_, flags | CL_MEM_USE_HOST_PTR, bytes, mem);
        const cl_int err = clSetMemObjectDestructorCallback(b(), [](cl_mem, void* p) { std::free(p); }, mem);
        if (err != CL_SUCCESS) {
          ::cl::Buffer fallback(context_, flags | CL_MEM_ALLOC_HOST_PTR, bytes);
          b = ::cl::Buffer();  // released first: the device no longer uses `mem`
          std::free(mem);
          return fallback;
        }
        return b;
      } catch (const ::cl::Error&) {
        std::free(mem);
      }
    }
  }
  return ::cl::Buffer(context_, flags | CL_MEM_ALLOC_HOST_PTR, bytes);
}

void Runtime::fail(const ::cl::Error& e, const std::string& what) const {
  ClError err(what + " failed on " + info_.name + ": " + error_name(e.err()) + " (in " + e.what() + ")");
  err.code = e.err();
  throw err;
}

std::string Runtime::derived_options() const {
  std::string o = "-cl-std=CL1.2";
  try {
    const cl_device_fp_config fp = device_.getInfo<CL_DEVICE_SINGLE_FP_CONFIG>();
    if (!(fp & CL_FP_DENORM)) o += " -cl-denorms-are-zero";
  } catch (const ::cl::Error&) {
  }
  if (info_.type == "CPU") o += " -DCS_DEVICE_CPU=1";
  // Extra options for experiments (e.g. -cl-fast-relaxed-math), measured in docs/PERFORMANCE.md.
  if (const char* e = std::getenv("CROWDSKIN_CL_OPTIONS"); e && *e) o += std::string(" ") + e;
  return o;
}

namespace {
// kernels/<file> from `dir` (empty: the embedded copy); throws naming who included it.
std::string kernel_file(const std::string& dir, const std::string& file, const std::string& included_from) {
  const std::string from = included_from.empty() ? std::string() : " (included from " + included_from + ")";
  if (!dir.empty()) {
    const std::string path = dir + "/" + file;
    std::ifstream f(path);
    if (!f) throw std::runtime_error("CROWDSKIN_KERNEL_DIR is set but " + path + " cannot be read" + from);
    return std::string(std::istreambuf_iterator<char>(f), {});
  }
  const char* src = embedded_kernel_file(file);
  if (!src) throw std::runtime_error("no kernel file kernels/" + file + " is embedded" + from);
  return src;
}

// Appends `file` to `out` with every #include "x" line replaced by x's text, each file once.
void inline_includes(const std::string& dir, const std::string& file, const std::string& included_from, std::set<std::string>& seen,
                     std::string& out) {
  if (!seen.insert(file).second) return;
  if (seen.size() > 64) throw std::runtime_error("kernels/" + file + ": more than 64 included files");
  std::istringstream in(kernel_file(dir, file, included_from));
  for (std::string line; std::getline(in, line);) {
    const auto a = line.find_first_not_of(" \t");
    if (a != std::string::npos && line.compare(a, 10, "#include \"") == 0) {
      const auto b = line.find('"', a + 10);
      if (b != std::string::npos) {
        inline_includes(dir, line.substr(a + 10, b - a - 10), file, seen, out);
        continue;
      }
    }
    out += line;
    out += '\n';
  }
}
}  // namespace

std::string kernel_source(const std::string& name) {
  const char* dir = std::getenv("CROWDSKIN_KERNEL_DIR");
  std::set<std::string> seen;
  std::string out;
  inline_includes(dir && *dir ? dir : "", name + ".cl", "", seen, out);
  return out;
}

::cl::Program Runtime::program(const std::string& name, const std::string& options) {
  const std::string src = kernel_source(name);
  const std::string opts = derived_options() + " " + options;
  const std::string key_text = src + "\n" + opts + "\n" + info_.name + "\n" + info_.driver_version + "\n" + info_.platform_version;
  const std::uint64_t key = fnv1a(key_text);
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(key));
  const std::string mem_key = hex;
  if (auto it = programs_.find(mem_key); it != programs_.end()) {
    last_cached_ = true;
    return it->second;
  }
  namespace fs = std::filesystem;
  const fs::path dir = cache_dir();
  const fs::path bin_path = dir.empty() ? fs::path() : dir / (name + "-" + mem_key + ".bin");
  std::error_code ec;
  if (!bin_path.empty() && fs::is_regular_file(bin_path, ec)) {
    std::ifstream f(bin_path, std::ios::binary);
    std::vector<unsigned char> bin((std::istreambuf_iterator<char>(f)), {});
    try {
      ::cl::Program::Binaries bins{bin};
      ::cl::Program p(context_, {device_}, bins);
      p.build({device_}, opts.c_str());
      programs_[mem_key] = p;
      last_cached_ = true;
      return p;
    } catch (const ::cl::Error&) {
      fs::remove(bin_path, ec);  // stale or foreign binary: rebuild from source
    }
  }
  ::cl::Program p(context_, src);
  try {
    p.build({device_}, opts.c_str());
  } catch (const ::cl::BuildError& e) {
    std::string log;
    for (const auto& [dev, text] : e.getBuildLog()) log += text;
    throw BuildError("building kernels/" + name + ".cl for " + info_.name + " failed (" + error_name(e.err()) +
                     ") with options '" + opts + "'; build log:\n" + log);
  } catch (const ::cl::Error& e) {
    std::string log;
    try {
      log = p.getBuildInfo<CL_PROGRAM_BUILD_LOG>(device_);
    } catch (const ::cl::Error&) {
    }
    throw BuildError("building kernels/" + name + ".cl for " + info_.name + " failed (" + error_name(e.err()) +
                     ") with options '" + opts + "'; build log:\n" + log);
  }
  last_cached_ = false;
  programs_[mem_key] = p;
  if (!bin_path.empty()) {
    try {
      const auto bins = p.getInfo<CL_PROGRAM_BINARIES>();
      if (!bins.empty() && !bins[0].empty()) {
        fs::create_directories(dir, ec);
        const fs::path tmp = bin_path.string() + ".tmp";
        {
          std::ofstream f(tmp, std::ios::binary);
          f.write(reinterpret_cast<const char*>(bins[0].data()), std::streamsize(bins[0].size()));
        }
        fs::rename(tmp, bin_path, ec);
      }
    } catch (const ::cl::Error&) {
      // no binary to cache: fine, PoCL keeps its own cache too
    }
  }
  return p;
}

}  // namespace cs::cl
