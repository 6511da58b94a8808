#!/usr/bin/env python3
"""Plots from the benchmark JSON (bench/run_standard.sh): skinned vertices per second against the
instance count, one line per method, with the roofline measured in the same run drawn across.
Usage: docs/plot_bench.py bench/results/<file>.json docs/throughput.png"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    data = json.load(open(sys.argv[1]))
    out = sys.argv[2] if len(sys.argv) > 2 else "docs/throughput.png"
    series, roof = {}, None
    has_agg = any(b.get("run_type") == "aggregate" for b in data["benchmarks"])
    for b in data["benchmarks"]:
        if has_agg and (b.get("run_type") != "aggregate" or b.get("aggregate_name") != "median"):
            continue
        if b["run_name"].startswith("BM_Roofline"):
            roof = b
        if not b["run_name"].startswith("BM_Kernel"):
            continue
        lab = b.get("label", "").split()
        if len(lab) < 4 or lab[2] != "instance-major":
            continue
        series.setdefault((lab[0], lab[1]), []).append((int(lab[3][2:]), b["vertices/s"] / 1e6))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for ax, workload in zip(axes, ["synthetic:5002,54,4", "crowd_walker"]):
        for (w, method), pts in sorted(series.items()):
            if w != workload:
                continue
            pts.sort()
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=method)
        if roof:
            ax.axhline(roof["dlb_roofline_Mv/s"], color="k", linestyle="--", label="DLB roofline (measured)")
            ax.axhline(roof["write_GB/s"] * 1e3 / 24, color="gray", linestyle=":", label="normal-store bandwidth / 24 B")
            if "write_nt_lanes_GB/s" in roof:
                ax.axhline(roof["write_nt_lanes_GB/s"] * 1e3 / 24, color="gray", linestyle="-.",
                           label="16-stream (instance-major) bandwidth / 24 B")
        ax.set_xscale("log", base=2)
        ax.set_xlabel("instances per launch")
        ax.set_title(workload)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("skinned vertices per second (M, kernel time)")
    axes[1].legend(fontsize=8)
    fig.suptitle("crowdskin kernels on " + data["context"].get("host_name", "") + " (PoCL, medians)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print("wrote", out)


if __name__ == "__main__":
    main()
