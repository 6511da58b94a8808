// OpenCL availability for tests: a shared Runtime on the default device, or a visible skip.
#pragma once

#include "cl/runtime.h"

#include <gtest/gtest.h>

#include <memory>

namespace cs::test {

inline cs::cl::Runtime* runtime() {
  static std::unique_ptr<cs::cl::Runtime> rt;
  static std::string why;
  static bool tried = false;
  if (!tried) {
    tried = true;
    try {
      rt = std::make_unique<cs::cl::Runtime>("");
    } catch (const std::exception& e) {
      why = e.what();
    }
  }
  if (!rt) std::printf("SKIPPED: no OpenCL device: %s\n", why.c_str());
  return rt.get();
}

#define CROWDSKIN_REQUIRE_OPENCL()                                  \
  cs::cl::Runtime* rt = cs::test::runtime();                        \
  if (!rt) GTEST_SKIP() << "SKIPPED: no OpenCL device available";

}  // namespace cs::test
