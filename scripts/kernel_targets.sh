#!/usr/bin/env bash
# Compiles kernels/skin.cl (with its headers), skin_small.cl, probe.cl and abi_check.cl with clang-15 (a dependency of Debian's PoCL) for the
# instruction sets the kernels have code paths for: AVX-512 (skylake-avx512), AVX2 (haswell), plain
# x86-64 and NVIDIA PTX, each with float16 and float8 work-items and every output layout, format,
# tangents and influence count (5 combinations that cover each option); fails on any error or warning, and when the AVX-512 or the AVX2
# build does not use its own rsqrt/rcp estimates. The test suite runs on one machine's device only,
# so this is what keeps the other machines' paths compiling. Exit 77 (skipped) without clang-15.
set -uo pipefail
cd "$(dirname "$0")/.."
clang=$(command -v clang-15 || true)
if [ -z "$clang" ]; then
  echo "SKIPPED: clang-15 not found (it comes with Debian's pocl-opencl-icd)"
  exit 77
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
fail=0
n=0
build() {  # target arch file options...
  local target=$1 arch=$2 file=$3
  shift 3
  local flags=(-x cl -cl-std=CL1.2 -Xclang -finclude-default-header -target "$target" -O1 -S -Wall -I kernels -D__OPENCL_VERSION__=120)
  [ -n "$arch" ] && flags+=(-march="$arch")
  local log
  rm -f "$out/k.s"
  if ! log=$("$clang" "${flags[@]}" "$@" -o "$out/k.s" "$file" 2>&1) || [ -n "$log" ]; then
    echo "FAIL: $file for $target ${arch:-} $*"
    echo "$log" | head -20
    fail=1
  fi
  n=$((n + 1))
}
for t in "x86_64-unknown-linux-gnu skylake-avx512" "x86_64-unknown-linux-gnu haswell" "x86_64-unknown-linux-gnu x86-64" "nvptx64-nvidia-nvcl -"; do
  set -- $t
  target=$1
  arch=$2
  [ "$arch" = "-" ] && arch=""
  cpu=""
  [ "$target" != "nvptx64-nvidia-nvcl" ] && cpu="-DCS_DEVICE_CPU=1"
  build "$target" "$arch" kernels/probe.cl $cpu
  build "$target" "$arch" kernels/abi_check.cl $cpu
  # The small-batch kernels: float8 on every target, each format, 4 and 8 influences.
  for variant in "-DCS_MAXINF=4" "-DCS_MAXINF=8" "-DCS_MAXINF=4 -DCS_FORMAT=1" "-DCS_MAXINF=4 -DCS_FORMAT=2"; do
    # shellcheck disable=SC2086
    build "$target" "$arch" kernels/skin_small.cl $cpu $variant
  done
  for vec in 16 8; do
    for variant in "-DCS_MAXINF=4" "-DCS_MAXINF=8 -DCS_LAYOUT=1 -DCS_TANGENTS=1" "-DCS_MAXINF=4 -DCS_FORMAT=1" "-DCS_MAXINF=4 -DCS_FORMAT=2" "-DCS_MAXINF=8 -DCS_TANGENTS=1"; do
      # shellcheck disable=SC2086
      build "$target" "$arch" kernels/skin.cl $cpu -DCS_VEC=$vec $variant
      case "$arch" in
        skylake-avx512) want='vrsqrt14ps' ;;
        haswell) want='vrsqrtps' ;;
        *) want='' ;;
      esac
      if [ -n "$want" ] && [ -s "$out/k.s" ] && ! grep -q "$want" "$out/k.s"; then
        echo "FAIL: skin.cl for $arch, CS_VEC=$vec $variant, does not use $want"
        fail=1
      fi
    done
  done
done
[ $fail -eq 0 ] && echo "kernel_targets: $n builds for AVX-512, AVX2, x86-64 and PTX compile without warnings"
exit $fail
