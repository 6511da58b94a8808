// The OpenCL host layer: device choice, context and in-order profiling queue, programs built from the
// embedded kernels (or from $CROWDSKIN_KERNEL_DIR during development) with a program-binary cache,
// and every OpenCL failure reported by its error name and the device's name.
//
// Thread-safety: a Runtime is not thread-safe; use one per thread or guard it.
#pragma once

#include "cl/devices.h"

#include <CL/opencl.hpp>

#include <map>
#include <stdexcept>
#include <string>

namespace cs::cl {

// An OpenCL failure: "<what> failed on <device>: CL_OUT_OF_RESOURCES".
struct ClError : std::runtime_error {
  using std::runtime_error::runtime_error;
  int code{0};
};
// No device matches the selector (or there is none at all).
struct NoDevice : std::runtime_error {
  using std::runtime_error::runtime_error;
};
// A kernel failed to compile; what() holds the device's build log.
struct BuildError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Picks a device. selector: a global index from `crowdskin devices` ("0"), or a case-insensitive
// substring of the platform or device name ("pocl", "nvidia", "H100"). An empty selector uses
// $CROWDSKIN_DEVICE, and when that is unset too, the first CPU device (else the first device).
// Throws NoDevice (listing what there is) or NoPlatform.
DeviceInfo select_device(const std::string& selector);

class Runtime {
 public:
  explicit Runtime(const std::string& selector = "");
  // Interop: use the caller's context and queue (the queue needs CL_QUEUE_PROFILING_ENABLE for
  // kernel timings; without it timings read 0).
  Runtime(cl_context context, cl_command_queue queue);

  const DeviceInfo& info() const { return info_; }
  ::cl::Context& context() { return context_; }
  ::cl::CommandQueue& queue() { return queue_; }
  ::cl::Device& device() { return device_; }
  bool profiling() const { return profiling_; }

  // Builds kernels/<name>.cl with `options` plus options derived from the device (OpenCL C version,
  // denormal support). Programs are cached in memory and as binaries on disk in
  // $CROWDSKIN_CACHE_DIR (default $XDG_CACHE_HOME/crowdskin or ~/.cache/crowdskin), keyed by a hash of
  // the source, options, device and driver; a second run loads the binary instead of compiling.
  // Throws BuildError with the build log.
  ::cl::Program program(const std::string& name, const std::string& options);
  // Whether the last program() call came from the disk or memory cache instead of the compiler.
  bool last_program_cached() const { return last_cached_; }
  std::string derived_options() const;

  // A buffer for large kernel outputs that the host reads. Where the device shares host memory
  // (host_unified_memory: PoCL's CPU device) it is host memory aligned to 2 MiB and advised to use
  // transparent huge pages (madvise MADV_HUGEPAGE; freed by a destructor callback when the buffer is
  // released), wrapped with CL_MEM_USE_HOST_PTR: the kernels' scattered non-temporal stores then
  // miss the TLB far less (docs/PERFORMANCE.md).
  // Elsewhere, and where the allocation fails, CL_MEM_ALLOC_HOST_PTR. Throws ::cl::Error.
  ::cl::Buffer output_buffer(std::size_t bytes, cl_mem_flags flags = CL_MEM_READ_WRITE);

  // Turns an exception from the C++ bindings into a ClError naming the call, the error and the device.
  [[noreturn]] void fail(const ::cl::Error& e, const std::string& what) const;

 private:
  void init_info();
  DeviceInfo info_;
  ::cl::Device device_;
  ::cl::Context context_;
  ::cl::CommandQueue queue_;
  bool profiling_{true};
  bool last_cached_{false};
  std::map<std::string, ::cl::Program> programs_;
};

// The kernel source for `name`: kernels/<name>.cl with its #include "..." files inlined (each once),
// read from $CROWDSKIN_KERNEL_DIR when set, else from the embedded copies. Self-contained, so the
// program cache's key covers every file. Throws std::runtime_error naming a file that cannot be read.
std::string kernel_source(const std::string& name);

}  // namespace cs::cl
