cmake_minimum_required(VERSION 3.21)
project(crowdskin VERSION 0.2.0 LANGUAGES CXX)

# The library's own sources use C++20 (std::span); its public header needs C++17, which the target
# declares (cxx_std_17) to whoever links it.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
include(GNUInstallDirs)

option(CROWDSKIN_SHARED "Build libcrowdskin as a shared library (OFF: static)" ON)
option(CROWDSKIN_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
# Tests, benchmarks and tools only when crowdskin is the project being built, not when another
# project takes it in with add_subdirectory.
option(CROWDSKIN_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(CROWDSKIN_BUILD_BENCH "Build the Google Benchmark binary" ${PROJECT_IS_TOP_LEVEL})
option(CROWDSKIN_BUILD_EXAMPLES "Build examples/" ${PROJECT_IS_TOP_LEVEL})
option(CROWDSKIN_BUILD_CLI "Build the crowdskin command" ON)

find_package(OpenCL REQUIRED)
find_package(glm REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(OpenSSL REQUIRED)  # libcrypto's SHA-256 for the bake manifest
if(CROWDSKIN_BUILD_CLI OR CROWDSKIN_BUILD_TESTS)
  find_package(CLI11 CONFIG REQUIRED)  # the command line (Debian's libcli11-dev)
endif()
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

if(CROWDSKIN_SHARED)
  set(CROWDSKIN_LIBRARY_TYPE SHARED)
else()
  set(CROWDSKIN_LIBRARY_TYPE STATIC)
endif()
add_library(crowdskin_lib ${CROWDSKIN_LIBRARY_TYPE}
  ${CROWDSKIN_EMBEDDED}
  # io: output files and JSON
  host/io/write.cpp
  host/io/claim.cpp
  host/io/bytes.cpp
  host/io/json.cpp
  # asset: characters, clips, glTF in and out, the generated characters
  host/asset/character.cpp
  host/asset/clip.cpp
  host/asset/gltf_import.cpp
  host/asset/file_access.cpp
  host/asset/gltf_export.cpp
  host/asset/generate.cpp
  host/asset/scaled_rigs.cpp
  host/asset/lod.cpp
  host/asset/synthetic.cpp
  host/asset/look.cpp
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
  host/skin/rest_pool.cpp
  host/skin/dispatch.cpp
  # anim: poses and crowd palettes
  host/anim/two_phase_palette.cpp
  host/anim/pose.cpp
  host/anim/crowd.cpp
  host/anim/instance.cpp
  # sched, engine: batches and the Service
  host/sched/plan.cpp
  host/engine/thread_pool.cpp
  host/engine/service.cpp
  host/engine/service_frame.cpp
  host/engine/service_instances.cpp
  host/engine/service_plan.cpp
  host/engine/arena.cpp
  host/engine/dispatch_job.cpp
  host/engine/memory.cpp
  host/engine/palette_job.cpp
  # render, demo: pictures, the paper's demo
  host/render/raster.cpp
  host/demo/candy_wrapper.cpp
)
add_library(crowdskin::crowdskin ALIAS crowdskin_lib)
# Where the installed library (or a program linking it statically) finds share/crowdskin/assets.
file(RELATIVE_PATH CROWDSKIN_LIBDIR_TO_ASSETS ${CMAKE_INSTALL_FULL_LIBDIR} ${CMAKE_INSTALL_FULL_DATADIR}/crowdskin/assets)
file(RELATIVE_PATH CROWDSKIN_BINDIR_TO_ASSETS ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_DATADIR}/crowdskin/assets)
file(RELATIVE_PATH CROWDSKIN_BINDIR_TO_LIBDIR ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_LIBDIR})
set_target_properties(crowdskin_lib PROPERTIES OUTPUT_NAME crowdskin EXPORT_NAME crowdskin
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR} POSITION_INDEPENDENT_CODE ON)
# Public: include/ only, and the language level of the public header. Everything else (the internal
# headers, GLM's and the OpenCL C++ bindings' settings, the source paths) is private to the library
# and to crowdskin_internal below.
target_include_directories(crowdskin_lib
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/host ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_features(crowdskin_lib PUBLIC cxx_std_17)
set(CROWDSKIN_PRIVATE_DEFS ${CROWDSKIN_GLM_DEFS} ${CROWDSKIN_CL_DEFS})
target_compile_definitions(crowdskin_lib PRIVATE ${CROWDSKIN_PRIVATE_DEFS}
  CROWDSKIN_VERSION="${PROJECT_VERSION}" CROWDSKIN_SOURCE_ASSETS="${CMAKE_CURRENT_SOURCE_DIR}/assets"
  CROWDSKIN_LIBDIR_TO_ASSETS="${CROWDSKIN_LIBDIR_TO_ASSETS}" CROWDSKIN_BINDIR_TO_ASSETS="${CROWDSKIN_BINDIR_TO_ASSETS}"
  CROWDSKIN_INSTALL_ASSETS="${CMAKE_INSTALL_FULL_DATADIR}/crowdskin/assets")
target_compile_options(crowdskin_lib PRIVATE ${CROWDSKIN_WARNINGS})
# GLM (header-only) only while building; OpenCL, libcrypto and Debian's libtinygltf are linked (a
# static libcrowdskin passes them on: the package config finds them then).
target_link_libraries(crowdskin_lib PRIVATE $<BUILD_INTERFACE:glm::glm> TinyGLTF::TinyGLTF OpenCL::OpenCL OpenSSL::Crypto ${CMAKE_DL_LIBS})

# The library's own programs and tests: the public target plus the internal headers and settings.
add_library(crowdskin_internal INTERFACE)
target_include_directories(crowdskin_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/host ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(crowdskin_internal INTERFACE ${CROWDSKIN_PRIVATE_DEFS})
target_link_libraries(crowdskin_internal INTERFACE crowdskin_lib glm::glm OpenCL::OpenCL)

# The commands (host/app/): a static library of the command line's own, not part of libcrowdskin,
# so that the bake's file formats (OpenEXR and libpng for vertex animation textures) are no
# dependency of the library that engines link.
if(CROWDSKIN_BUILD_CLI OR CROWDSKIN_BUILD_TESTS OR CROWDSKIN_BUILD_BENCH)
  find_package(OpenEXR CONFIG REQUIRED)  # Debian's libopenexr-dev
  find_package(PNG REQUIRED)             # Debian's libpng-dev: 16-bit PNG, which stb cannot write
  # Debian's libxxhash-dev: XXH3 checksums of every file a bake writes, re-verified on a resume
  # (SHA-256 runs at a fraction of the disk's rate on machines without SHA instructions).
  find_path(XXHASH_INCLUDE_DIR xxhash.h REQUIRED)
  find_library(XXHASH_LIBRARY xxhash REQUIRED)
  add_library(crowdskin_app STATIC
    host/io/hash.cpp
    host/app/inspect.cpp
    host/app/options.cpp
    host/app/validate.cpp
    host/app/run.cpp
    host/app/commands.cpp
    host/app/progress.cpp
    host/app/placement.cpp
    host/app/vat.cpp
    host/app/bake.cpp
    host/app/render.cpp)
  target_compile_options(crowdskin_app PRIVATE ${CROWDSKIN_WARNINGS})
  target_compile_definitions(crowdskin_app PRIVATE CROWDSKIN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  target_include_directories(crowdskin_app PRIVATE ${XXHASH_INCLUDE_DIR})
  target_link_libraries(crowdskin_app PUBLIC crowdskin_internal PRIVATE OpenEXR::OpenEXR PNG::PNG OpenSSL::Crypto TinyGLTF::TinyGLTF ${XXHASH_LIBRARY})
endif()

if(CROWDSKIN_BUILD_CLI)
  add_executable(crowdskin host/cli/main.cpp)
  target_compile_options(crowdskin PRIVATE ${CROWDSKIN_WARNINGS})
  target_link_libraries(crowdskin PRIVATE crowdskin_app CLI11::CLI11)
  set_target_properties(crowdskin PROPERTIES INSTALL_RPATH "$ORIGIN/${CROWDSKIN_BINDIR_TO_LIBDIR}")
endif()
# Paired A/B of kernel variants (bench/ab/kernel_ab.cpp): how kernel changes are measured here. Needs
# only the library, so it is built (and tested) with or without the benchmarks.
if(CROWDSKIN_BUILD_TESTS OR CROWDSKIN_BUILD_BENCH)
  add_executable(crowdskin_kernel_ab bench/ab/kernel_ab.cpp)
  target_compile_options(crowdskin_kernel_ab PRIVATE ${CROWDSKIN_WARNINGS})
  target_link_libraries(crowdskin_kernel_ab PRIVATE crowdskin_internal)
endif()

# Installation: the library, the public header, the command, the bundled characters, a CMake
# package (find_package(crowdskin CONFIG) -> crowdskin::crowdskin) and crowdskin.pc.
include(CMakePackageConfigHelpers)
set(CROWDSKIN_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/crowdskin)
install(TARGETS crowdskin_lib EXPORT crowdskinTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(CROWDSKIN_BUILD_CLI)
  install(TARGETS crowdskin RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(DIRECTORY include/crowdskin DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
install(DIRECTORY assets/ DESTINATION ${CMAKE_INSTALL_DATADIR}/crowdskin/assets FILES_MATCHING PATTERN "*.glb")
install(PROGRAMS scripts/crowdskin_usd.py DESTINATION ${CMAKE_INSTALL_DATADIR}/crowdskin)
install(EXPORT crowdskinTargets NAMESPACE crowdskin:: DESTINATION ${CROWDSKIN_CMAKE_DIR})
configure_package_config_file(cmake/crowdskinConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/crowdskinConfig.cmake
  INSTALL_DESTINATION ${CROWDSKIN_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/crowdskinConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/crowdskinConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/crowdskinConfigVersion.cmake
  DESTINATION ${CROWDSKIN_CMAKE_DIR})
file(RELATIVE_PATH CROWDSKIN_PC_TO_PREFIX ${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
configure_file(cmake/crowdskin.pc.in ${CMAKE_CURRENT_BINARY_DIR}/crowdskin.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/crowdskin.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

if(CROWDSKIN_BUILD_TESTS)
  enable_testing()
  file(GLOB_RECURSE CROWDSKIN_TEST_SOURCES CONFIGURE_DEPENDS tests/*_test.cpp)
  add_executable(crowdskin_tests ${CROWDSKIN_TEST_SOURCES})
  # -O0 for the tests themselves (the code they test keeps its build type's flags): gcc takes
  # superlinear time on their long test bodies when it optimises, worst under ASan, and the tests'
  # own code does little work (docs/PERFORMANCE.md, "CI time").
  target_compile_options(crowdskin_tests PRIVATE ${CROWDSKIN_WARNINGS} -O0)
  # The headers most test files include, parsed once (docs/PERFORMANCE.md, "CI time").
  target_precompile_headers(crowdskin_tests PRIVATE <gtest/gtest.h> <nlohmann/json.hpp> <glm/glm.hpp> <glm/gtc/matrix_transform.hpp>
                            <filesystem> <fstream> <string> <vector> "${CMAKE_CURRENT_SOURCE_DIR}/tests/support/opencl.h")
  target_compile_definitions(crowdskin_tests PRIVATE
    CROWDSKIN_BINARY="$<TARGET_FILE:crowdskin>"
    CROWDSKIN_KERNEL_AB_BINARY="$<TARGET_FILE:crowdskin_kernel_ab>"
    CROWDSKIN_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  target_include_directories(crowdskin_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  target_link_libraries(crowdskin_tests PRIVATE crowdskin_app TinyGLTF::TinyGLTF GTest::gtest GTest::gtest_main)
  add_dependencies(crowdskin_tests crowdskin crowdskin_kernel_ab)
  include(GoogleTest)
  gtest_discover_tests(crowdskin_tests DISCOVERY_TIMEOUT 60)
  # The kernels' code paths for the machines the suite does not run on (AVX-512, AVX2, x86-64, PTX):
  # OpenCL C compiled by clang, no host code, so not again under the sanitizers.
  if(NOT CROWDSKIN_SANITIZE)
    add_test(NAME KernelTargets.CompileForAvx512Avx2X86AndPtx COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/kernel_targets.sh)
    set_tests_properties(KernelTargets.CompileForAvx512Avx2X86AndPtx PROPERTIES SKIP_RETURN_CODE 77)
  endif()
  # The public header compiles alone, with the compiler's own settings and include/ only.
  add_test(NAME PublicHeaders.CompileAloneAsCxx17
    COMMAND ${CMAKE_CXX_COMPILER} -std=c++17 -Wall -Wextra -Wpedantic -Werror -fsyntax-only -I${CMAKE_CURRENT_SOURCE_DIR}/include
            ${CMAKE_CURRENT_SOURCE_DIR}/tests/consumer/header_alone.cpp)
  # An external project builds and runs against the installed package and through add_subdirectory.
  # Not in a sanitizer build: its library needs the sanitizer runtime that a plain consumer lacks.
  if(NOT CROWDSKIN_SANITIZE AND CROWDSKIN_BUILD_CLI)
    add_test(NAME Consumer.FindPackageAndPkgConfigAgainstTheInstalledPackage COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/consumer_test.sh install ${CMAKE_CURRENT_BINARY_DIR})
    add_test(NAME Consumer.AddSubdirectory COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/consumer_test.sh subdirectory ${CMAKE_CURRENT_BINARY_DIR})
    add_test(NAME Consumer.StaticLibraryThroughFindPackage COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/consumer_test.sh static ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(Consumer.FindPackageAndPkgConfigAgainstTheInstalledPackage Consumer.AddSubdirectory Consumer.StaticLibraryThroughFindPackage
                         PROPERTIES TIMEOUT 900)
  endif()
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
  target_link_libraries(crowdskin_bench PRIVATE crowdskin_app benchmark::benchmark)
  # The native peer is the best plain C++ we can write for this machine.
  set_source_files_properties(bench/native_peer.cpp PROPERTIES COMPILE_OPTIONS "-O3;-march=native;-mprefer-vector-width=512")
endif()

if(CROWDSKIN_BUILD_EXAMPLES)
  add_executable(crowd_example examples/crowd_example.cpp)
  target_compile_options(crowd_example PRIVATE ${CROWDSKIN_WARNINGS})
  target_link_libraries(crowd_example PRIVATE crowdskin::crowdskin)  # the public interface only
  if(CROWDSKIN_BUILD_TESTS)
    add_test(NAME Example.FrameLoop COMMAND crowd_example)
    add_test(NAME Example.FrameLoopWithTwoLods COMMAND crowd_example ${CMAKE_CURRENT_SOURCE_DIR}/assets/crowd_walker.glb
                                                                     ${CMAKE_CURRENT_SOURCE_DIR}/assets/crowd_walker.glb)
  endif()
endif()
