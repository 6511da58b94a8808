// OpenCL platform and device discovery (what `crowdskin devices` lists).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace cs::cl {

struct DeviceInfo {
  int platform_index{0};
  int device_index{0};      // within its platform
  int global_index{0};      // across all platforms, in listing order (what --device N selects)
  std::string platform_name, platform_vendor, platform_version;
  std::string name, vendor, type;  // type: "CPU", "GPU", "ACCELERATOR", "CUSTOM" or "DEFAULT"
  std::string device_version, driver_version, opencl_c_version;
  std::uint32_t compute_units{0};
  std::uint64_t global_mem_bytes{0}, max_alloc_bytes{0}, local_mem_bytes{0};
  std::uint32_t max_clock_mhz{0};
  std::uint32_t native_float_width{0};  // CL_DEVICE_NATIVE_VECTOR_WIDTH_FLOAT: 16 with AVX-512, 8 with AVX2 (PoCL)
  std::size_t max_work_group_size{0};
  std::uint32_t base_align_bytes{128};  // CL_DEVICE_MEM_BASE_ADDR_ALIGN in bytes: where a sub-buffer may start
  bool host_unified_memory{false};  // CL_DEVICE_HOST_UNIFIED_MEMORY: device and host share memory (CPU devices)
};

// Thrown when the ICD loader finds no OpenCL platform at all.
struct NoPlatform : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Every device of every platform. Throws NoPlatform when there is none; other OpenCL failures are
// std::runtime_error with the error's name.
std::vector<DeviceInfo> list_devices();

// Human-readable table and a JSON array of the devices.
std::string format_devices(const std::vector<DeviceInfo>& devices);
std::string devices_json(const std::vector<DeviceInfo>& devices);  // {"schema_version", "devices": [...]}


}  // namespace cs::cl
