#!/usr/bin/env python3
"""Markdown summary of a crowdskin_bench JSON file and a `crowdskin run --json` file.

Usage: bench/summarize.py BENCH.json [RUN.json]
Figures are medians of the repetitions (the machines are shared and noisy); "best" is the fastest
repetition, for comparing changes. Every rate is given with its fraction of the roofline measured
by BM_Roofline in the same run: min(non-temporal write bandwidth / bytes per vertex, FMA peak /
flop per vertex).
"""
import json
import sys

BYTES = {"f32": 24, "oct16": 16, "f16": 12}


def main():
    bench = json.load(open(sys.argv[1]))
    run = json.load(open(sys.argv[2])) if len(sys.argv) > 2 else None
    med, best = {}, {}
    for b in bench["benchmarks"]:
        name = b["run_name"]
        if b.get("run_type") == "aggregate":
            if b.get("aggregate_name") == "median":
                med[name] = b
        else:
            if name not in best or b.get("vertices/s", 0) > best[name].get("vertices/s", 0):
                best[name] = b
    rows = med if med else best
    ctx = bench["context"]
    print(f"# crowdskin benchmarks, {ctx.get('date', '')}\n")
    print(f"Host: {ctx.get('host_name', '')}, {ctx.get('num_cpus', '')} CPUs at {ctx.get('mhz_per_cpu', '')} MHz. "
          "Medians of the repetitions (best: the fastest one); kernel times are device times from OpenCL profiling events.\n")
    roof = next((b for n, b in rows.items() if n.startswith("BM_Roofline")), None)

    def roofline(method, fmt):
        if not roof:
            return 0
        flop = roof.get("flop_per_vertex_" + method, 0)
        bw = roof["write_nt_GB/s"] * 1e9 / BYTES.get(fmt, 24)
        return min(bw, roof["GFLOP/s"] * 1e9 / flop) if flop else bw

    if roof:
        lanes = roof.get("write_nt_lanes_GB/s", 0)
        even = roof.get("write_nt_lanes_even_GB/s", 0)
        print(f"Roofline probes: write {roof['write_GB/s']:.1f} GB/s, non-temporal write {roof['write_nt_GB/s']:.1f} GB/s, "
              f"FMA {roof['GFLOP/s']:.0f} GFLOP/s; DLB roofline {roof['dlb_roofline_Mv/s']:.0f} M vertices/s "
              f"(24 bytes and about {roof.get('flop_per_vertex_dlb', 170):.0f} flop per vertex). "
              f"Non-temporal writes in the instance-major pattern (16 interleaved streams) reach {lanes:.1f} GB/s "
              f"({lanes * 1e9 / 24 / 1e6:.0f} M vertices/s at 24 bytes) with the instances an odd number of 64-byte lines "
              f"apart, as the outputs are, and {even:.1f} GB/s an even number apart; the roofline above uses neither.\n")
    kern = {}
    print("| workload | method | layout/format | instances | device ms | M vertices/s (median) | best | GB/s written | of roofline |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for name, b in rows.items():
        if not name.startswith("BM_Kernel"):
            continue
        label = b.get("label", "").split()
        if len(label) < 4:
            continue
        work, method, lay, n = label[0], label[1], label[2], label[3][2:]
        fmt = lay.split("/")[1] if "/" in lay and lay.split("/")[1] in BYTES else "f32"
        vps = b["vertices/s"]
        bb = best.get(name, b).get("vertices/s", vps)
        r = roofline(method, fmt)
        kern[(work, method, lay, n)] = b
        print(f"| {work} | {method} | {lay} | {n} | {b['real_time']:.2f} | {vps / 1e6:.0f} | {bb / 1e6:.0f} | "
              f"{b['bytes_written/s'] / 1e9:.1f} | {vps / r:.0%} |" if r else "| |")
    print("\n| other | time ms | rate |")
    print("|---|---:|---:|")
    for name, b in rows.items():
        if name.startswith("BM_DlbLbsRatio"):
            print(f"| {name} {b.get('label', '')} | {b['real_time']:.2f} | DLB/LBS {b['dlb_over_lbs']:.3f}; DLB "
                  f"{b['dlb_vertices/s'] / 1e6:.0f}, LBS {b['lbs_vertices/s'] / 1e6:.0f} M vertices/s |")
        if name.startswith(("BM_NativePeer", "BM_ServiceFrame", "BM_Pose", "BM_Ref")):
            rate = b.get("vertices/s") or b.get("instances/s") or 0
            unit = "instances/s" if "instances/s" in b else "vertices/s"
            print(f"| {name} {b.get('label', '')} | {b['real_time']:.2f} | {rate / 1e6:.2f} M {unit} |")

    # The targets, from this run.
    w = "synthetic:5002,54,4"
    print("\n## Targets (issue 05), from this run\n")
    print("| target | measured |")
    print("|---|---|")
    dlb = kern.get((w, "dlb", "instance-major", "4096"))
    if dlb:
        r = roofline("dlb", "f32")
        print(f"| DLB >= 1,200 M v/s of kernel time, 4096 instances, instance-major | {dlb['vertices/s'] / 1e6:.0f} M v/s "
              f"(best {best.get(dlb['run_name'], dlb)['vertices/s'] / 1e6:.0f}); {dlb['vertices/s'] / r:.0%} of this run's roofline ({r / 1e6:.0f}) |")
    for n in ("256", "4096"):
        a, l = kern.get((w, "dlb", "instance-major", n)), kern.get((w, "lbs", "instance-major", n))
        pair = {lay: b for name, b in rows.items() if name.startswith(f"BM_DlbLbsRatio/{n}/") for lay in [b.get("label", "").split()[1]]}
        text = ", ".join(f"{lay}: {b['dlb_over_lbs']:.2f} (DLB {b['dlb_vertices/s'] / 1e6:.0f}, LBS {b['lbs_vertices/s'] / 1e6:.0f} M v/s)"
                         for lay, b in sorted(pair.items()))
        if a and l:
            text += ("; " if text else "") + f"separate BM_Kernel runs: {a['real_time'] / l['real_time']:.2f}"
        if text:
            print(f"| DLB / LBS time <= 1.0 at {n} instances (median of paired launches) | {text} |")
    if run and isinstance(run["methods"], dict):  # schema_version 2: keyed by name (1: a list with "method")
        run["methods"] = [dict(v, method=k) for k, v in run["methods"].items()]
    if run:
        iso = {m: kern.get((w, m, "instance-major", str(run["workload"]["instances"]))) for m in [m["method"] for m in run["methods"]]}
        for m in run["methods"]:
            k, e = m["kernel_vertices_per_s"], m["end_to_end_vertices_per_s"]
            i = iso.get(m["method"])
            vs_iso = f"; {e / i['vertices/s']:.0%} of the kernel benchmark alone ({i['vertices/s'] / 1e6:.0f})" if i and run["workload"]["model"] == w else ""
            print(f"| end to end >= 70 % of kernel-only, {m['method']} | {e / k:.0%} of the kernel time in the run{vs_iso} |")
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
