// Kernel sources embedded at build time (cmake/embed_kernels.cmake), abi.h inlined.
#pragma once

#include <string>

namespace cs::cl {

// The text of kernels/<name>.cl, or nullptr when there is no such kernel file.
const char* embedded_kernel(const std::string& name);

}  // namespace cs::cl
