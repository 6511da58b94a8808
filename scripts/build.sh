#!/usr/bin/env bash
# Configures and builds crowdskin. Usage: scripts/build.sh [--sanitize]
#   default:     Release build in build/
#   --sanitize:  AddressSanitizer + UndefinedBehaviorSanitizer build (RelWithDebInfo) in build-asan/
set -euo pipefail
cd "$(dirname "$0")/.."
dir=build
args=(-DCMAKE_BUILD_TYPE=Release)
if [ "${1:-}" = "--sanitize" ]; then
  dir=build-asan
  # -O1 -g1 (line tables): much quicker to compile under ASan than -O2 -g (docs/PERFORMANCE.md), and
  # the reports keep their file:line stacks.
  args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" -DCROWDSKIN_SANITIZE=ON -DCROWDSKIN_BUILD_BENCH=OFF)
fi
cmake -S . -B "$dir" "${args[@]}" >/dev/null
cmake --build "$dir" -j"$(nproc)"
