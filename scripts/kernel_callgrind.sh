#!/usr/bin/env bash
# Exact instruction counts of the skinning kernels under valgrind --tool=callgrind: instructions per
# skinned vertex, counted inside the kernels' work-group functions only, repeatable whatever else the
# machine is doing. Usage: scripts/kernel_callgrind.sh [METHOD...] (default: lbs dlb dlb-precomputed
# dlb-scale). Needs a Release build with the benchmarks (scripts/build.sh). Takes a few minutes per
# method (PoCL compiles the kernels under valgrind once; they are cached in $CROWDSKIN_CACHE_DIR).
#
# valgrind 3.19 has no AVX-512, so under it PoCL compiles for AVX2 ("haswell"): these are counts of
# that build, not of the AVX-512 one that the benchmarks time (see docs/PERFORMANCE.md).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "kernel_callgrind.sh: valgrind is not installed" >&2; exit 2; }
[ -x build/crowdskin_kernel_ab ] || { echo "kernel_callgrind.sh: build/crowdskin_kernel_ab missing (scripts/build.sh)" >&2; exit 2; }
methods=("$@")
[ ${#methods[@]} -gt 0 ] || methods=(lbs dlb dlb-precomputed dlb-scale)
export CROWDSKIN_CACHE_DIR="${CROWDSKIN_CACHE_DIR:-${TMPDIR:-/tmp}/crowdskin-callgrind-cache}"
instances=256 vertices=5002 launches=2  # crowdskin_kernel_ab --rounds 1: one warm-up launch + one round
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for m in "${methods[@]}"; do
  valgrind --tool=callgrind --callgrind-out-file="$tmp/$m.out" --toggle-collect='_pocl_kernel_skin_*_workgroup*' \
    ./build/crowdskin_kernel_ab --rounds 1 --instances "$instances" --method "$m" - >"$tmp/$m.log" 2>&1 ||
    { echo "kernel_callgrind.sh: valgrind failed for $m (log: $tmp/$m.log)" >&2; cat "$tmp/$m.log" >&2; exit 1; }
  ir=$(callgrind_annotate "$tmp/$m.out" | awk '/PROGRAM TOTALS/ {gsub(",", "", $1); print $1}')
  awk -v m="$m" -v ir="$ir" -v n="$((instances * vertices * launches))" \
    'BEGIN { printf "%-16s %12d instructions, %6.2f per skinned vertex (AVX2 build, synthetic:5002,54,4)\n", m, ir, ir / n }'
done
