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
exclude=()
if [ "${1:-}" = "--sanitize" ]; then
  # The longest checks of the OpenCL kernels' results (minutes of PoCL-compiled kernel code, whose
  # host side the other tests run as well): in the plain pass only, so that CI stays under 30 minutes.
  # KernelTargets.* (clang compiling the kernels for other ISAs) and Consumer.* (the library built
  # again as a package) run no host code that the sanitized suite does not run already.
  exclude=(-E '^(Validate\.EveryVertexFormatOnTheBundledCharacters|Validate\.BundledCharacters|Kernels\.EveryMethodMatchesTheReference|Kernels\.EightLanesPerWorkItemMatchSixteen|ValidateCommand\.TheTruthCheckFailsAWrongTreatmentOfScale|KernelTargets\..*|Consumer\..*)$')
fi
ctest --output-on-failure -j"$(nproc)" "${exclude[@]}"
