#!/usr/bin/env bash
# Set up, build and run the whole test suite. Usage: scripts/test.sh [--sanitize]
# With --sanitize the suite runs under ASan + UBSan and any report fails the run.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh "$@"
dir=build
if [ "${1:-}" = "--sanitize" ]; then
  dir=build-asan
  export ASAN_OPTIONS=halt_on_error=1:abort_on_error=1:detect_leaks=1
  export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
  export LSAN_OPTIONS=suppressions=$PWD/scripts/lsan.supp:print_suppressions=0
fi
cd "$dir"
ctest --output-on-failure -j"$(nproc)"
