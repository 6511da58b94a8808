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
  args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo -DCROWDSKIN_SANITIZE=ON -DCROWDSKIN_BUILD_BENCH=OFF)
fi
cmake -S . -B "$dir" "${args[@]}" >/dev/null
cmake --build "$dir" -j"$(nproc)"
