#!/usr/bin/env python3
"""Markdown summary of a crowdskin_bench JSON file (medians of the repetitions) and a run JSON."""
import json
import sys


def main():
    bench = json.load(open(sys.argv[1]))
    run = json.load(open(sys.argv[2])) if len(sys.argv) > 2 else None
    rows = {}
    for b in bench["benchmarks"]:
        if b.get("aggregate_name", "median") != "median":
            continue
        rows[b["run_name"]] = b
    ctx = bench["context"]
    print(f"# crowdskin benchmarks, {ctx.get('date', '')}\n")
    print(f"Host: {ctx.get('host_name', '')}, {ctx.get('num_cpus', '')} CPUs at {ctx.get('mhz_per_cpu', '')} MHz. "
          "Medians of 3 repetitions; kernel times are device times from OpenCL profiling events.\n")
    roof = [b for n, b in rows.items() if n.startswith("BM_Roofline")]
    if roof:
        r = roof[0]
        print(f"Roofline probes: write {r['write_GB/s']:.1f} GB/s, non-temporal write {r['write_nt_GB/s']:.1f} GB/s, "
              f"FMA {r['GFLOP/s']:.0f} GFLOP/s; DLB roofline {r['dlb_roofline_Mv/s']:.0f} M vertices/s "
              "(24 bytes and about 185 flop per vertex).\n")
    print("| workload | method | layout | instances | device ms | M vertices/s | GB/s written |")
    print("|---|---|---|---:|---:|---:|---:|")
    for name, b in rows.items():
        if not name.startswith("BM_Kernel"):
            continue
        label = b.get("label", "").split()
        if len(label) < 4:
            continue
        print(f"| {label[0]} | {label[1]} | {label[2]} | {label[3][2:]} | {b['real_time']:.2f} | "
              f"{b['vertices/s'] / 1e6:.1f} | {b['bytes_written/s'] / 1e9:.2f} |")
    print("\n| other | time ms | rate |")
    print("|---|---:|---:|")
    for name, b in rows.items():
        if name.startswith(("BM_NativePeer", "BM_ServiceFrame", "BM_Pose", "BM_Ref")):
            rate = b.get("vertices/s") or b.get("instances/s") or 0
            unit = "instances/s" if "instances/s" in b else "vertices/s"
            print(f"| {name} ({b.get('label', '')}) | {b['real_time']:.2f} | {rate / 1e6:.2f} M {unit} |")
    if run:
        print(f"\n`crowdskin run {run['workload']['model']} --instances {run['workload']['instances']}` on {run['device']}:\n")
        print("| method | kernel M v/s | end-to-end M v/s | end-to-end / kernel | vs LBS | of roofline |")
        print("|---|---:|---:|---:|---:|---:|")
        for m in run["methods"]:
            k, e = m["kernel_vertices_per_s"], m["end_to_end_vertices_per_s"]
            print(f"| {m['method']} | {k / 1e6:.1f} | {e / 1e6:.1f} | {e / k:.0%} | {m['time_ratio_to_lbs']:.3f} | "
                  f"{m['fraction_of_roofline']:.0%} |")


if __name__ == "__main__":
    main()
