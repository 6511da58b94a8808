# The fuzz target, a project of its own (libFuzzer needs clang; the rest of crowdskin builds with
# gcc): scripts/fuzz.sh configures it with clang++-15 and runs it.
cmake_minimum_required(VERSION 3.18)
project(crowdskin_fuzz CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzz target needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++-15")
endif()
find_package(glm REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json REQUIRED)
set(SRC ${CMAKE_CURRENT_SOURCE_DIR}/../..)
# The loader and what it uses, instrumented; libtinygltf is Debian's (not instrumented: its crashes
# still stop the fuzzer, and the JSON nesting limit is checked before it is called).
add_executable(crowdskin_fuzz_gltf
  fuzz_gltf.cpp
  ${SRC}/host/asset/gltf_import.cpp
  ${SRC}/host/asset/file_access.cpp
  ${SRC}/host/asset/look.cpp
  ${SRC}/host/app/placement.cpp
  ${SRC}/host/asset/character.cpp
  ${SRC}/host/asset/clip.cpp
  ${SRC}/host/asset/synthetic.cpp)
target_include_directories(crowdskin_fuzz_gltf PRIVATE ${SRC}/host ${SRC} ${SRC}/include)
target_compile_definitions(crowdskin_fuzz_gltf PRIVATE GLM_ENABLE_EXPERIMENTAL GLM_FORCE_RADIANS GLM_FORCE_CTOR_INIT)
set(FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -g -O1)
target_compile_options(crowdskin_fuzz_gltf PRIVATE ${FUZZ_FLAGS})
target_link_options(crowdskin_fuzz_gltf PRIVATE ${FUZZ_FLAGS})
target_link_libraries(crowdskin_fuzz_gltf PRIVATE glm::glm TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json)
