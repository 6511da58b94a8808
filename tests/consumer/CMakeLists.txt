# An engine that uses crowdskin from outside: through the installed package (find_package), or with
# -DCROWDSKIN_SOURCE=<crowdskin's source tree> through add_subdirectory. scripts/consumer_test.sh
# builds and runs both (ctest: Consumer.*).
cmake_minimum_required(VERSION 3.21)
project(crowdskin_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)  # the public header's level
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CROWDSKIN_SOURCE "" CACHE PATH "crowdskin's source tree, to take it in with add_subdirectory")
if(CROWDSKIN_SOURCE)
  add_subdirectory(${CROWDSKIN_SOURCE} crowdskin)
else()
  find_package(crowdskin 0.2 CONFIG REQUIRED)
endif()
add_executable(consumer main.cpp)
target_compile_options(consumer PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(consumer PRIVATE crowdskin::crowdskin)
