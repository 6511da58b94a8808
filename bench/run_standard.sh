#!/usr/bin/env bash
# Runs the standard benchmark set and writes bench/results/<date>-<machine>.json plus a markdown
# summary next to it (bench/summarize.py). Usage: bench/run_standard.sh [extra benchmark flags]
# Needs a Release build (scripts/build.sh). Takes about 6 minutes on a 2-vCPU machine. The run takes
# 40 frames per method (medians per frame): 10 frames, about a second each, read 70-76 % end to end
# within an hour as the machine swung.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x build/crowdskin_bench ] || scripts/build.sh
machine="$(nproc)vcpu-$(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //; s/([^)]*)//g; s/[^A-Za-z0-9]\+/-/g; s/-\+$//' | cut -c1-40)"
out="bench/results/$(date +%Y-%m-%d)-${machine}.json"
./build/crowdskin_bench --benchmark_out="$out" --benchmark_out_format=json --benchmark_repetitions=5 \
  --benchmark_display_aggregates_only=true "$@"
./build/crowdskin run synthetic:5002,54,4 --instances 4096 --frames 40 --json > "${out%.json}-run.json"
python3 bench/summarize.py "$out" "${out%.json}-run.json" > "${out%.json}.md"
echo "wrote $out, ${out%.json}-run.json and ${out%.json}.md"
