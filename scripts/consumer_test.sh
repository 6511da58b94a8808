#!/usr/bin/env bash
# Builds and runs tests/consumer/ the ways an engine takes crowdskin in. Usage:
#   scripts/consumer_test.sh install BUILD_DIR       install BUILD_DIR into a temporary prefix; build the
#                                                    consumer with find_package and with pkg-config; run
#                                                    both and the installed command
#   scripts/consumer_test.sh subdirectory BUILD_DIR  the consumer with add_subdirectory(<source tree>)
#   scripts/consumer_test.sh static BUILD_DIR        a static libcrowdskin (CROWDSKIN_SHARED=OFF) built,
#                                                    installed into the prefix it is configured for, and the
#                                                    consumer with find_package against it
set -euo pipefail
mode=$1
build=$(cd "$2" && pwd)
src=$(cd "$(dirname "$0")/.." && pwd)
work="$build/consumer-$mode"
rm -rf "$work"
mkdir -p "$work"
jobs=$(nproc)
# The two modes that compile crowdskin again do it unoptimised (a Debug build without -g): they test how
# an engine takes the library in, not its speed, and at -O3 they were two of CI's longest tests.
quick=(-DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG=-O0)
case "$mode" in
  install)
    prefix="$work/prefix"
    cmake --install "$build" --prefix "$prefix" >"$work/install.log"
    echo "installed into $prefix:"
    (cd "$prefix" && find . -type f -o -type l | sort | sed 's/^/  /')
    # Nothing internal is installed: the public header only.
    if [ "$(cd "$prefix/include" && find . -type f | sort)" != "./crowdskin/crowdskin.h" ]; then
      echo "FAIL: headers other than crowdskin/crowdskin.h were installed"; exit 1
    fi
    cmake -S "$src/tests/consumer" -B "$work/cmake" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release >"$work/configure.log"
    cmake --build "$work/cmake" -j"$jobs" >"$work/build.log"
    echo "find_package consumer:"
    "$work/cmake/consumer" "$prefix"
    pc_dir=$(dirname "$(find "$prefix" -name crowdskin.pc)")
    flags=$(PKG_CONFIG_PATH="$pc_dir" pkg-config --cflags --libs crowdskin)
    libdir=$(PKG_CONFIG_PATH="$pc_dir" pkg-config --variable=libdir crowdskin)
    echo "pkg-config crowdskin: $flags (version $(PKG_CONFIG_PATH="$pc_dir" pkg-config --modversion crowdskin))"
    c++ -std=c++17 -Wall -Wextra -Werror "$src/tests/consumer/main.cpp" $flags -Wl,-rpath,"$libdir" -o "$work/consumer_pc"
    echo "pkg-config consumer:"
    "$work/consumer_pc" "$prefix"
    echo "installed command:"
    "$prefix/bin/crowdskin" --version
    "$prefix/bin/crowdskin" inspect | head -3
    ;;
  subdirectory)
    cmake -S "$src/tests/consumer" -B "$work/cmake" -DCROWDSKIN_SOURCE="$src" "${quick[@]}" >"$work/configure.log"
    # crowdskin is not the top-level project: no tests, benchmarks or examples among its targets.
    if cmake --build "$work/cmake" --target help | grep -E "crowdskin_tests|crowdskin_bench|crowd_example"; then
      echo "FAIL: add_subdirectory brought in crowdskin's tests, benchmarks or examples"; exit 1
    fi
    cmake --build "$work/cmake" --target consumer -j"$jobs" >"$work/build.log"
    echo "add_subdirectory consumer:"
    "$work/cmake/consumer"
    ;;
  static)
    prefix="$work/prefix"
    cmake -S "$src" -B "$work/lib" "${quick[@]}" -DCROWDSKIN_SHARED=OFF -DCROWDSKIN_BUILD_TESTS=OFF -DCROWDSKIN_BUILD_BENCH=OFF \
      -DCROWDSKIN_BUILD_EXAMPLES=OFF -DCROWDSKIN_BUILD_CLI=OFF -DCMAKE_INSTALL_PREFIX="$prefix" >"$work/configure-lib.log"
    cmake --build "$work/lib" -j"$jobs" >"$work/build-lib.log"
    cmake --install "$work/lib" >"$work/install.log"
    [ -f "$(find "$prefix" -name libcrowdskin.a | head -1)" ] || { echo "FAIL: no libcrowdskin.a installed"; exit 1; }
    cmake -S "$src/tests/consumer" -B "$work/cmake" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release >"$work/configure.log"
    cmake --build "$work/cmake" -j"$jobs" >"$work/build.log"
    echo "static find_package consumer:"
    "$work/cmake/consumer" "$prefix"
    ;;
  *)
    echo "usage: $0 install|subdirectory|static BUILD_DIR" >&2; exit 2 ;;
esac
rm -rf "$work"
