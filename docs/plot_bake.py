#!/usr/bin/env python3
"""Bar chart of bench/bench_bake.cpp's JSON: each bake format's MB/s beside the disk probe's MB/s of
the same iterations, with the bake's fraction of the disk and its frames/s.
Usage: docs/plot_bake.py bench/results/<file>.json docs/bake-throughput.png"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    data = json.load(open(sys.argv[1]))
    out = sys.argv[2] if len(sys.argv) > 2 else "docs/bake-throughput.png"
    rows = [b for b in data["benchmarks"] if b.get("aggregate_name") == "median" and b["run_name"].startswith("BM_Bake/")]
    names = [b["run_name"].split("/")[1] for b in rows]
    bake = [b["MB/s"] for b in rows]
    disk = [b["disk_MB/s"] for b in rows]
    fig, ax = plt.subplots(figsize=(8, 4.2))
    x = range(len(rows))
    ax.bar([i - 0.2 for i in x], disk, 0.4, label="disk probe, same bytes, same iteration", color="#bbbbbb")
    ax.bar([i + 0.2 for i in x], bake, 0.4, label="bake", color="#3b7dd8")
    for i, b in enumerate(rows):
        ax.text(i + 0.2, bake[i] + 10, f"{100 * b['of_disk']:.0f} %\n{b['frames/s']:.2f} fr/s", ha="center", va="bottom", fontsize=9)
    ax.set_xticks(list(x))
    ax.set_xticklabels(names)
    ax.set_ylabel("MB/s written (to the final sync)")
    inst = int(rows[0]["instances"]) if rows else 0
    reps = rows[0].get("repetitions", 1) if rows else 0
    ax.set_title(f"crowdskin bake, {inst} instances of the bundled character (medians of {reps})")
    ax.set_ylim(0, max(disk + bake) * 1.3)
    ax.legend(loc="upper right", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
