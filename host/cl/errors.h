// OpenCL error codes as names ("CL_OUT_OF_RESOURCES"), never bare numbers.
#pragma once

#include <string>

namespace cs::cl {

// The symbolic name of an OpenCL error code; "CL_UNKNOWN_ERROR(<code>)" for codes it does not know.
std::string error_name(int code);

}  // namespace cs::cl
