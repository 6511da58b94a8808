#include "cl/devices.h"

#include "cl/errors.h"
#include "io/json.h"

#include <CL/opencl.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <unistd.h>

namespace cs::cl {
namespace {

std::string type_name(cl_device_type t) {
  if (t & CL_DEVICE_TYPE_CPU) return "CPU";
  if (t & CL_DEVICE_TYPE_GPU) return "GPU";
  if (t & CL_DEVICE_TYPE_ACCELERATOR) return "ACCELERATOR";
  if (t & CL_DEVICE_TYPE_CUSTOM) return "CUSTOM";
  return "DEFAULT";
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  return s;
}

std::string mib(std::uint64_t b) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.0f MiB", double(b) / (1024.0 * 1024.0));
  return buf;
}

// PoCL keeps its compiled kernels under $POCL_CACHE_DIR, else $XDG_CACHE_HOME/pocl, else
// $HOME/.cache/pocl, and reports no device at all where it cannot create that directory (a service
// account without a usable HOME). There a directory under the system's temporary one is given to
// it instead, before the first OpenCL call. Other platforms ignore the variable.
void give_pocl_a_cache() {
  namespace fs = std::filesystem;
  if (const char* e = std::getenv("POCL_CACHE_DIR"); e && *e) return;
  fs::path base;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x)
    base = x;
  else if (const char* h = std::getenv("HOME"); h && *h)
    base = fs::path(h) / ".cache";
  std::error_code ec;
  if (!base.empty()) {
    fs::create_directories(base / "pocl", ec);
    if (!ec && ::access((base / "pocl").c_str(), W_OK) == 0) return;
  }
  const fs::path tmp = fs::temp_directory_path(ec) / ("crowdskin-pocl-cache-" + std::to_string(::getuid()));
  fs::create_directories(tmp, ec);
  if (!ec) ::setenv("POCL_CACHE_DIR", tmp.c_str(), 0);
}

}  // namespace

std::vector<DeviceInfo> list_devices() {
  static std::once_flag cache_once;
  std::call_once(cache_once, give_pocl_a_cache);
  std::vector<::cl::Platform> platforms;
  try {
    ::cl::Platform::get(&platforms);
  } catch (const ::cl::Error& e) {
    if (e.err() == CL_PLATFORM_NOT_FOUND_KHR || e.err() == CL_INVALID_VALUE)
      throw NoPlatform("no OpenCL platform found (" + error_name(e.err()) +
                       "): install an ICD such as pocl-opencl-icd, or check OCL_ICD_VENDORS");
    throw std::runtime_error(std::string("clGetPlatformIDs failed: ") + error_name(e.err()));
  }
  if (platforms.empty())
    throw NoPlatform("no OpenCL platform found: install an ICD such as pocl-opencl-icd, or check OCL_ICD_VENDORS");
  std::vector<DeviceInfo> out;
  int global = 0;
  for (std::size_t p = 0; p < platforms.size(); ++p) {
    std::vector<::cl::Device> devices;
    try {
      platforms[p].getDevices(CL_DEVICE_TYPE_ALL, &devices);
    } catch (const ::cl::Error& e) {
      if (e.err() == CL_DEVICE_NOT_FOUND) continue;
      throw std::runtime_error("clGetDeviceIDs failed on platform " + std::to_string(p) + ": " + error_name(e.err()));
    }
    for (std::size_t d = 0; d < devices.size(); ++d) {
      const ::cl::Device& dev = devices[d];
      DeviceInfo i;
      i.platform_index = int(p);
      i.device_index = int(d);
      i.global_index = global++;
      i.platform_name = trim(platforms[p].getInfo<CL_PLATFORM_NAME>());
      i.platform_vendor = trim(platforms[p].getInfo<CL_PLATFORM_VENDOR>());
      i.platform_version = trim(platforms[p].getInfo<CL_PLATFORM_VERSION>());
      i.name = trim(dev.getInfo<CL_DEVICE_NAME>());
      i.vendor = trim(dev.getInfo<CL_DEVICE_VENDOR>());
      i.type = type_name(dev.getInfo<CL_DEVICE_TYPE>());
      i.device_version = trim(dev.getInfo<CL_DEVICE_VERSION>());
      i.driver_version = trim(dev.getInfo<CL_DRIVER_VERSION>());
      i.opencl_c_version = trim(dev.getInfo<CL_DEVICE_OPENCL_C_VERSION>());
      i.compute_units = dev.getInfo<CL_DEVICE_MAX_COMPUTE_UNITS>();
      i.global_mem_bytes = dev.getInfo<CL_DEVICE_GLOBAL_MEM_SIZE>();
      i.max_alloc_bytes = dev.getInfo<CL_DEVICE_MAX_MEM_ALLOC_SIZE>();
      i.local_mem_bytes = dev.getInfo<CL_DEVICE_LOCAL_MEM_SIZE>();
      i.max_clock_mhz = dev.getInfo<CL_DEVICE_MAX_CLOCK_FREQUENCY>();
      i.native_float_width = dev.getInfo<CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT>();
      i.max_work_group_size = dev.getInfo<CL_DEVICE_MAX_WORK_GROUP_SIZE>();
      i.host_unified_memory = dev.getInfo<CL_DEVICE_HOST_UNIFIED_MEMORY>() == CL_TRUE;
      i.base_align_bytes = std::max<cl_uint>(8, dev.getInfo<CL_DEVICE_MEM_BASE_ADDR_ALIGN>()) / 8;
      out.push_back(std::move(i));
    }
  }
  return out;
}

std::string format_devices(const std::vector<DeviceInfo>& devices) {
  std::ostringstream o;
  int last_platform = -1;
  for (const DeviceInfo& d : devices) {
    if (d.platform_index != last_platform) {
      o << "platform " << d.platform_index << ": " << d.platform_name << " (" << d.platform_vendor << ", "
        << d.platform_version << ")\n";
      last_platform = d.platform_index;
    }
    o << "  [" << d.global_index << "] " << d.name << "\n"
      << "      type " << d.type << ", " << d.compute_units << " compute units, " << d.max_clock_mhz << " MHz\n"
      << "      global memory " << mib(d.global_mem_bytes) << ", max allocation " << mib(d.max_alloc_bytes)
      << ", local memory " << d.local_mem_bytes / 1024 << " KiB, max work-group " << d.max_work_group_size << "\n"
      << "      " << d.device_version << "; " << d.opencl_c_version << "; driver " << d.driver_version << "\n";
  }
  if (devices.empty()) o << "no OpenCL devices\n";
  return o.str();
}

std::string devices_json(const std::vector<DeviceInfo>& devices) {
  std::ostringstream o;
  o << "{\"schema_version\": " << io::kJsonSchemaVersion << ", \"devices\": [";
  for (std::size_t k = 0; k < devices.size(); ++k) {
    const DeviceInfo& d = devices[k];
    o << (k ? ",\n " : "\n ") << "{\"index\": " << d.global_index << ", \"platform_index\": " << d.platform_index
      << ", \"device_index\": " << d.device_index << ", \"platform\": \"" << io::json_escape(d.platform_name)
      << "\", \"platform_vendor\": \"" << io::json_escape(d.platform_vendor) << "\", \"platform_version\": \""
      << io::json_escape(d.platform_version) << "\", \"name\": \"" << io::json_escape(d.name) << "\", \"vendor\": \""
      << io::json_escape(d.vendor) << "\", \"type\": \"" << d.type << "\", \"compute_units\": " << d.compute_units
      << ", \"max_clock_mhz\": " << d.max_clock_mhz << ", \"global_mem_bytes\": " << d.global_mem_bytes
      << ", \"max_alloc_bytes\": " << d.max_alloc_bytes << ", \"local_mem_bytes\": " << d.local_mem_bytes
      << ", \"max_work_group_size\": " << d.max_work_group_size << ", \"native_float_width\": " << d.native_float_width
      << ", \"device_version\": \""
      << io::json_escape(d.device_version) << "\", \"opencl_c_version\": \"" << io::json_escape(d.opencl_c_version)
      << "\", \"driver_version\": \"" << io::json_escape(d.driver_version) << "\"}";
  }
  o << (devices.empty() ? "]}\n" : "\n]}\n");
  return o.str();
}

}  // namespace cs::cl
