#!/usr/bin/env bash
# Fuzzes the glTF loader, the bake's image path (load_look) and the placement parser with libFuzzer (clang-15 from Debian: clang-15 and libclang-common-15-dev).
#   scripts/fuzz.sh [SECONDS] [libFuzzer options...]
# Builds tests/fuzz/ into build-fuzz/ (ASan + UBSan + libFuzzer), seeds a working corpus from
# tests/fuzz/make_corpus.py's hostile files and the project's generated assets (assets/*.glb), and
# runs for SECONDS (default 60; CI runs 60, a long run is e.g. `scripts/fuzz.sh 3600 -jobs=2`). A
# finding stops it with the input saved as build-fuzz/crash-* (or leak-*, timeout-*, oom-*); add it to
# make_corpus.py so that the regression test keeps it.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
packages=(clang-15 libclang-common-15-dev)
missing=()
for p in "${packages[@]}"; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
cmake -S tests/fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++-15 -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build build-fuzz -j"$(nproc)"
corpus=build-fuzz/corpus
mkdir -p "$corpus"
python3 tests/fuzz/make_corpus.py build-fuzz/seeds >/dev/null
# The seeds that load (and the small hostile ones); the multi-megabyte hostile files stay in the regression test.
find build-fuzz/seeds \( -name '*.gl*' -o -name 'placement*' \) -size -64k -exec cp {} "$corpus"/ \;
cp assets/*.glb "$corpus"/
cd build-fuzz
echo "fuzzing the glTF loader, the image path and the placement parser for ${seconds} s (corpus $(ls corpus | wc -l) files)"
set +e
ASAN_OPTIONS=detect_leaks=1 ./crowdskin_fuzz_gltf -max_total_time="$seconds" -max_len=65536 -rss_limit_mb=2048 -timeout=20 \
  -print_final_stats=1 "$@" corpus > fuzz.log 2>&1
rc=$?
set -e
grep -E "^(Done|stat::number_of_executed_units|stat::peak_rss_mb|==[0-9]+==ERROR|SUMMARY|artifact_prefix|Test unit written)" fuzz.log || true
[ "$rc" -eq 0 ] || { echo "fuzz: the loader failed on an input (build-fuzz/fuzz.log has the report)" >&2; tail -40 fuzz.log >&2; }
exit "$rc"
