// Kernel sources embedded at build time (cmake/embed_kernels.cmake), each file verbatim.
#pragma once

#include <string>

namespace cs::cl {

// The text of kernels/<file> ("skin.cl", "abi.h"), or nullptr when there is no such file.
const char* embedded_kernel_file(const std::string& file);

}  // namespace cs::cl
