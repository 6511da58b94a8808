cmake_minimum_required(VERSION 3.20)
project(crowdskin VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(CROWDSKIN_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(CROWDSKIN_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CROWDSKIN_BUILD_BENCH "Build the Google Benchmark binary" ON)

find_package(OpenCL REQUIRED)
find_package(glm REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(OpenSSL REQUIRED)  # libcrypto's SHA-256 for the bake manifest
find_package(CLI11 CONFIG REQUIRED)  # the command line (Debian's libcli11-dev)
if(CROWDSKIN_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(CROWDSKIN_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

set(CROWDSKIN_WARNINGS -Wall -Wextra -Wpedantic)
if(CROWDSKIN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# GLM: experimental extensions (gtx/dual_quaternion) and radians everywhere.
set(CROWDSKIN_GLM_DEFS GLM_ENABLE_EXPERIMENTAL GLM_FORCE_RADIANS GLM_FORCE_CTOR_INIT)
# OpenCL C++ bindings: exceptions on, the 1.2 API (the floor we support; PoCL 3.1 and NVIDIA report 3.0).
set(CROWDSKIN_CL_DEFS CL_HPP_ENABLE_EXCEPTIONS CL_HPP_TARGET_OPENCL_VERSION=120
    CL_HPP_MINIMUM_OPENCL_VERSION=120 CL_TARGET_OPENCL_VERSION=120)

# Kernels embedded into the library at build time; CROWDSKIN_KERNEL_DIR overrides them at run time.
file(GLOB CROWDSKIN_KERNEL_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/kernels/*.cl ${CMAKE_CURRENT_SOURCE_DIR}/kernels/*.h)
set(CROWDSKIN_EMBEDDED ${CMAKE_CURRENT_BINARY_DIR}/generated/kernels_embedded.cpp)
add_custom_command(OUTPUT ${CROWDSKIN_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DKERNEL_DIR=${CMAKE_CURRENT_SOURCE_DIR}/kernels -DOUT=${CROWDSKIN_EMBEDDED}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_kernels.cmake
  DEPENDS ${CROWDSKIN_KERNEL_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_kernels.cmake
  COMMENT "Embedding OpenCL kernels")

add_library(crowdskin_core
  ${CROWDSKIN_EMBEDDED}
  # io: output files and JSON
  host/io/write.cpp
  host/io/json.cpp
  # asset: characters, clips, glTF in and out, the generated characters
  host/asset/character.cpp
  host/asset/clip.cpp
  host/asset/gltf_import.cpp
  host/asset/gltf_export.cpp
  host/asset/generate.cpp
  host/asset/scaled_rigs.cpp
  host/asset/synthetic.cpp
  # ref: the double-precision CPU reference
  host/ref/mesh.cpp
  host/ref/character_mesh.cpp
  host/ref/lbs.cpp
  host/ref/dlb.cpp
  host/ref/qlb.cpp
  host/ref/dib.cpp
  host/ref/two_phase.cpp
  # cl: the OpenCL runtime
  host/cl/devices.cpp
  host/cl/errors.cpp
  host/cl/runtime.cpp
  host/cl/probe.cpp
  # skin: the skinning contract and the Skinner
  host/skin/contract.cpp
  host/skin/decode.cpp
  host/skin/rest.cpp
  host/skin/scale_split.cpp
  host/skin/palette.cpp
  host/skin/variants.cpp
  host/skin/reference.cpp
  host/skin/skinner.cpp
  # anim: poses and crowd palettes
  host/anim/two_phase_palette.cpp
  host/anim/pose.cpp
  host/anim/crowd.cpp
  # sched, engine: batches and the Service
  host/sched/plan.cpp
  host/engine/thread_pool.cpp
  host/engine/service.cpp
  # render, demo, app: pictures, the paper's demo, the commands
  host/render/raster.cpp
  host/demo/candy_wrapper.cpp
  host/app/inspect.cpp
  host/app/options.cpp
  host/app/validate.cpp
  host/app/run.cpp
  host/app/bake.cpp
  host/app/render.cpp
)
target_include_directories(crowdskin_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/host ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(crowdskin_core PUBLIC ${CROWDSKIN_GLM_DEFS} ${CROWDSKIN_CL_DEFS}
  CROWDSKIN_VERSION="${PROJECT_VERSION}" CROWDSKIN_SOURCE_ASSETS="${CMAKE_CURRENT_SOURCE_DIR}/assets")
target_compile_options(crowdskin_core PRIVATE ${CROWDSKIN_WARNINGS})
target_link_libraries(crowdskin_core PUBLIC glm::glm OpenCL::OpenCL PRIVATE TinyGLTF::TinyGLTF OpenSSL::Crypto)

add_executable(crowdskin host/cli/main.cpp)
target_compile_options(crowdskin PRIVATE ${CROWDSKIN_WARNINGS})
target_link_libraries(crowdskin PRIVATE crowdskin_core CLI11::CLI11)
# Paired A/B of kernel variants (bench/ab/kernel_ab.cpp): how kernel changes are measured here. Needs
# only the core library, so it is built (and tested) with or without the benchmarks.
add_executable(crowdskin_kernel_ab bench/ab/kernel_ab.cpp)
target_compile_options(crowdskin_kernel_ab PRIVATE ${CROWDSKIN_WARNINGS})
target_link_libraries(crowdskin_kernel_ab PRIVATE crowdskin_core)

if(CROWDSKIN_BUILD_TESTS)
  enable_testing()
  file(GLOB_RECURSE CROWDSKIN_TEST_SOURCES CONFIGURE_DEPENDS tests/*_test.cpp)
  add_executable(crowdskin_tests ${CROWDSKIN_TEST_SOURCES})
  target_compile_options(crowdskin_tests PRIVATE ${CROWDSKIN_WARNINGS})
  target_compile_definitions(crowdskin_tests PRIVATE
    CROWDSKIN_BINARY="$<TARGET_FILE:crowdskin>"
    CROWDSKIN_KERNEL_AB_BINARY="$<TARGET_FILE:crowdskin_kernel_ab>"
    CROWDSKIN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  target_include_directories(crowdskin_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  target_link_libraries(crowdskin_tests PRIVATE crowdskin_core GTest::gtest GTest::gtest_main)
  add_dependencies(crowdskin_tests crowdskin crowdskin_kernel_ab)
  include(GoogleTest)
  gtest_discover_tests(crowdskin_tests DISCOVERY_TIMEOUT 60)
  # The kernels' code paths for the machines the suite does not run on (AVX-512, AVX2, x86-64, PTX).
  add_test(NAME KernelTargets.CompileForAvx512Avx2X86AndPtx COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/kernel_targets.sh)
  set_tests_properties(KernelTargets.CompileForAvx512Avx2X86AndPtx PROPERTIES SKIP_RETURN_CODE 77)
  # scripts/kernel_mca.py's parsers (the analysis itself needs valgrind and llvm-mca, and minutes).
  find_program(CROWDSKIN_PYTHON3 python3)
  if(CROWDSKIN_PYTHON3)
    add_test(NAME KernelMca.ParsesCallgrindAndSchedulesTheTile COMMAND ${CROWDSKIN_PYTHON3} ${CMAKE_SOURCE_DIR}/scripts/kernel_mca.py --self-test)
    # The module layering of host/ (docs/ARCHITECTURE.md): no include points up, so no cycle.
    add_test(NAME Layers.NoModuleIncludesOneAbove COMMAND ${CROWDSKIN_PYTHON3} ${CMAKE_SOURCE_DIR}/scripts/check_layers.py)
  endif()
endif()

if(CROWDSKIN_BUILD_BENCH)
  file(GLOB CROWDSKIN_BENCH_SOURCES CONFIGURE_DEPENDS bench/*.cpp)
  add_executable(crowdskin_bench ${CROWDSKIN_BENCH_SOURCES})
  target_compile_options(crowdskin_bench PRIVATE ${CROWDSKIN_WARNINGS})
  target_link_libraries(crowdskin_bench PRIVATE crowdskin_core benchmark::benchmark)
  # The native peer is the best plain C++ we can write for this machine.
  set_source_files_properties(bench/native_peer.cpp PROPERTIES COMPILE_OPTIONS "-O3;-march=native;-mprefer-vector-width=512")
endif()

add_executable(crowd_example examples/crowd_example.cpp)
target_compile_options(crowd_example PRIVATE ${CROWDSKIN_WARNINGS})
target_link_libraries(crowd_example PRIVATE crowdskin_core)
