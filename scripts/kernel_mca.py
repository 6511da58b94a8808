#!/usr/bin/env python3
"""What limits a PoCL-compiled skinning kernel's vertex loop: its executed instructions, counted by
valgrind --tool=callgrind, fed through llvm-mca's model of the CPU.

Usage: scripts/kernel_mca.py [--method M]... [--vertex-format f32|oct16|f16] [--instances N] [--mcpu CPU]
                             [--ghz F] [--cores C] [--kernel-dir DIR] [--keep DIR] [--self-test]
--kernel-dir takes a folder of kernels (as crowdskin_kernel_ab's DIR) instead of the built-in ones,
so that a variant can be predicted before it is timed.

For each method (default: lbs dlb dlb-precomputed dlb-scale):
 1. runs `crowdskin_kernel_ab --rounds 1` under callgrind with --dump-instr=yes, so that every
    instruction of the kernel's work-group function has its execution count;
 2. splits the executed instructions by how often they ran per loop iteration (one iteration skins
    one vertex for 16 instances): the vertex path (ran every iteration), the flush of the staged tile
    (ran once per 16 staged values) and the rest (setup, rare fallbacks), each in address order;
 3. gives llvm-mca (-mcpu, default znver2) one tile of the loop as it runs: the vertex path once per
    vertex, the flush after the vertices that complete a group, as the kernel does (skin.cl CS_CHUNK);
 4. prints the instruction mix, llvm-mca's cycles per iteration (steady state, and one vertex alone),
    the dispatch bound (uops / dispatch width), the busiest FP pipe, why dispatch stalled, and the
    rate those cycles predict at --ghz on --cores (defaults: 2.5 GHz, the machine's CPU count).

llvm-mca is a static model (no caches, no branch misses, its own scheduler sizes): a prediction to set
beside the measured rate of the same build (bench/, crowdskin_kernel_ab), not a measurement.
Needs valgrind, llvm-mca (llvm-14-tools) and a Release build with the benchmarks (scripts/build.sh).
Takes about 10 seconds per method once the kernels are in PoCL's cache, up to 4 minutes on a cold
one (PoCL compiles them under valgrind; they are cached in $CROWDSKIN_CACHE_DIR). valgrind has no AVX-512, so the counts are of the AVX2 build.
"""
import argparse, collections, os, re, shutil, subprocess, sys, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FORMATS = {"f32": (6, 8), "oct16": (4, 8), "f16": (3, 16)}  # S (floats per vertex), tile vertices (skin.cl)
FP_ARITH = re.compile(r"^v(fn?m(add|sub)\d+[ps]s|mul[ps]s|add[ps]s|sub[ps]s|rcp|rsqrt|sqrt|div|min|max|cmp|blendv|cvt|round)")
FP_LOGIC = re.compile(r"^v(xor|and|andn|or|p(xor|and|andn|or)|ternlog)")
SHUFFLE = re.compile(r"^v(unpck|shuf|perm|insert|extract|broadcast|pshuf|blend[^v]|movsh|movsl|movdd)")


def tile_schedule(S, T):
    """For each vertex of a tile, whether a group of 16 staged values is written after it (skin.cl CS_CHUNK)."""
    out, g = [], 0
    for vl in range(T):
        done = (vl + 1) * S >= (g + 1) * 16
        out.append(done)
        g += done
    return out


def placeholder_latencies(text, mcpu):
    """Instructions to which llvm-mca's model gives no real cost (latency >= 100, as LLVM 14's znver2
    gives vperm2f128): a prediction that contains them overstates their time."""
    out = run_mca(text, mcpu, 1)
    bad = set()
    for line in out.split("Instructions:", 1)[-1].splitlines():
        m = re.match(r"^\s*\d+\s+(\d+)\s+\S+\s+(?:[*U]\s+)*(\S+)", line)
        if m and int(m.group(1)) >= 100:
            bad.add(m.group(2))
    return sorted(bad)


def parse_callgrind(path):
    """Self Ir per (object, function, instruction address) from a --dump-instr=yes callgrind file."""
    names = {"ob": {}, "fn": {}}
    ob = fn = None
    pos = 0
    skip_next = False
    counts = collections.Counter()
    with open(path) as f:
        for line in f:
            line = line.rstrip("\n")
            m = re.match(r"^(c?)(ob|fn|fl|fi|fe)=\((\d+)\)\s*(.*)$", line)
            if m:
                kind = m.group(2)
                if kind in ("ob", "fn"):
                    key = m.group(3)
                    if m.group(4):
                        names[kind][key] = m.group(4)
                    if not m.group(1):  # cob=/cfn= name the callee; only ob=/fn= set the context
                        if kind == "ob":
                            ob = names["ob"].get(key)
                        else:
                            fn = names["fn"].get(key)
                continue
            if line.startswith("calls="):
                skip_next = True
                continue
            m = re.match(r"^(0x[0-9a-fA-F]+|[+-]\d+|\*)\s+\S+\s*(\d*)", line)
            if not m:
                continue
            p = m.group(1)
            if p.startswith("0x"):
                pos = int(p, 16)
            elif p[0] in "+-":
                pos += int(p)
            if skip_next:  # the inclusive cost of a call, not this instruction's own
                skip_next = False
                continue
            if m.group(2):
                counts[(ob, fn, pos)] += int(m.group(2))
    return counts


def disassemble(so, func):
    text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", so], capture_output=True, text=True, check=True).stdout
    body = text.split("<" + func + ">:\n", 1)[1].split("\n\n", 1)[0]
    out = []
    for line in body.splitlines():
        m = re.match(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if m:
            out.append((int(m.group(1), 16), m.group(2), m.group(3).split("<")[0].strip()))
    return out


def stand_in(mn, ops):
    """LLVM 14's znver2 model has no cost for the register forms of vbroadcastss/vbroadcastsd and for
    vperm2f128/vperm2i128 (a latency of 100, a placeholder): they are modelled as vshufps on the same
    registers, a one-uop shuffle of one cycle's latency: a stand-in, not a measured cost."""
    if mn in ("vbroadcastss", "vbroadcastsd") and "(" not in ops:
        src, dst = [o.strip() for o in ops.split(",")]
        src = src.replace("%xmm", "%ymm") if dst.startswith("%ymm") else src
        return "vshufps", f"$0x0,{src},{src},{dst}"
    if mn in ("vperm2f128", "vperm2i128"):
        return "vshufps", ops
    return mn, ops


def mca_input(instrs):
    """llvm-mca text for straight-line execution: branches and nops dropped (the path is already chosen)."""
    keep = [(mn, ops) for _, mn, ops in instrs if not mn.startswith(("j", "nop", "data16", "cs", "ret", "call"))]
    return "\n".join("%s %s" % stand_in(mn, ops) for mn, ops in keep)


def run_mca(text, mcpu, iterations, extra=()):
    with tempfile.NamedTemporaryFile("w", suffix=".s", delete=False) as f:
        f.write(text + "\n")
        name = f.name
    try:
        r = subprocess.run(["llvm-mca", f"-mcpu={mcpu}", f"-iterations={iterations}", *extra, name],
                           capture_output=True, text=True)
    finally:
        os.unlink(name)
    if r.returncode != 0:
        sys.exit("llvm-mca failed: " + r.stderr[:2000])
    return r.stdout


def mca_summary(text, mcpu):
    many = run_mca(text, mcpu, 100, ["-dispatch-stats"])
    one = run_mca(text, mcpu, 1)
    cyc = lambda out: int(re.search(r"Total Cycles:\s+(\d+)", out).group(1))
    res = {"steady": cyc(many) / 100, "alone": cyc(one),
           "uops": int(re.search(r"Total uOps:\s+(\d+)", many).group(1)) / 100,
           "width": int(re.search(r"Dispatch Width:\s+(\d+)", many).group(1))}
    stalls = {}
    for key in ("RAT", "RCU", "SCHEDQ", "LQ", "SQ"):
        m = re.search(rf"^{key}\s+-.*?:\s+(\d+)", many, re.M)
        stalls[key] = int(m.group(1)) / cyc(many) if m else 0.0
    res["stalls"] = stalls
    # resource pressure per iteration: the line after the header of resource indices
    m = re.search(r"Resource pressure per iteration:\n(\[.*\]\s*)\n(.*)\n", many)
    heads = re.findall(r"\[(\d+)\]\s+-\s+(\S+)", many.split("Resource pressure per iteration")[0])
    if m:
        vals = [0.0 if v == "-" else float(v) for v in m.group(2).split()]
        res["pressure"] = {name: vals[int(i)] for i, name in heads if int(i) < len(vals)}
    else:
        res["pressure"] = {}
    return res


def mix(instrs):
    c = collections.Counter()
    for _, mn, ops in instrs:
        if mn.startswith(("j", "nop")):
            continue
        spill = "(%rsp)" in ops
        if mn.startswith("vfm") or mn.startswith("vfnm"):
            c["fma"] += 1
        elif FP_ARITH.match(mn):
            c["other FP"] += 1
        elif FP_LOGIC.match(mn):
            c["FP logic"] += 1
        elif SHUFFLE.match(mn):
            c["shuffle/broadcast"] += 1
        elif mn.startswith("vmov"):
            if spill and ops.endswith("(%rsp)"):
                c["stack store"] += 1
            elif spill:
                c["stack load"] += 1
            elif ops.startswith("%") and ops.count("%") == 2 and "(" not in ops:
                c["register move"] += 1
            elif ops.startswith("%"):
                c["store"] += 1
            else:
                c["load"] += 1
        else:
            c["scalar/other"] += 1
    return c


def analyse(method, args, tmp):
    env = dict(os.environ)
    env.setdefault("CROWDSKIN_CACHE_DIR", os.path.join(tempfile.gettempdir(), "crowdskin-callgrind-cache"))
    out = os.path.join(tmp, method + ".callgrind")
    cmd = ["valgrind", "--tool=callgrind", "--dump-instr=yes", f"--callgrind-out-file={out}",
           "--toggle-collect=_pocl_kernel_skin_*_workgroup*", os.path.join(ROOT, "build", "crowdskin_kernel_ab"),
           "--rounds", "1", "--instances", str(args.instances), "--method", method, "--vertex-format", args.format,
           args.kernel_dir or "-"]
    print(f"# {method}: running the kernel under callgrind ...", file=sys.stderr, flush=True)
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"kernel_mca.py: valgrind failed for {method}:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    counts = parse_callgrind(out)
    kernel = collections.Counter()
    for (ob, fn, pos), n in counts.items():
        if ob and fn and "_pocl_kernel_skin_" in fn:
            kernel[(ob, fn)] += n
    if not kernel:
        sys.exit(f"kernel_mca.py: callgrind recorded no instruction of a skinning kernel for {method}")
    (so, func), total = kernel.most_common(1)[0]
    per_addr = {pos: n for (ob, fn, pos), n in counts.items() if ob == so and fn == func}
    instrs = disassemble(so, func)
    counted = [(a, mn, ops, per_addr.get(a, 0)) for a, mn, ops in instrs]
    # the loop's iteration count: the count that most instructions share (the vertex path's)
    iters = collections.Counter(n for *_, n in counted if n > 0).most_common(1)[0][0]
    lanes = 16
    S, T = FORMATS[args.format]
    flushes_per_vertex = (T * S // 16) / T
    on_vertex = lambda n: 0.9 * iters <= n <= 1.1 * iters  # ran once per iteration
    on_flush = lambda n: abs(n / iters - flushes_per_vertex) <= 0.15 * flushes_per_vertex  # once per group written
    vertex = [(a, mn, ops) for a, mn, ops, n in counted if on_vertex(n)]
    flush = [(a, mn, ops) for a, mn, ops, n in counted if on_flush(n)]
    covered = sum(n for *_, n in counted if on_vertex(n) or on_flush(n))
    tile, g = [], 0
    for flush_after in tile_schedule(S, T):
        tile += vertex + (flush if flush_after else [])
        g += flush_after
    if args.keep:  # the paths as llvm-mca input, for its -timeline or -bottleneck-analysis views
        for name, path in (("vertex", vertex), ("flush", flush), ("tile", tile)):
            with open(os.path.join(args.keep, f"{method}-{args.format}-{name}.s"), "w") as f:
                f.write(mca_input(path) + "\n")
    odd = placeholder_latencies(mca_input(vertex + flush), args.mcpu)  # after the stand-ins: none expected
    stood_in = sum(1 for _, mn, ops in vertex + flush if stand_in(mn, ops) != (mn, ops))
    vm = mca_summary(mca_input(vertex), args.mcpu)
    tm = mca_summary(mca_input(tile), args.mcpu)
    fm = mca_summary(mca_input(flush), args.mcpu) if flush else None
    per_iter = tm["steady"] / T
    rate = args.cores * args.ghz * 1e9 * lanes / per_iter / 1e6
    mx = mix(vertex)
    fp_pipes = {k: v for k, v in vm["pressure"].items() if "FP" in k}
    busiest = max(fp_pipes.items(), key=lambda kv: kv[1]) if fp_pipes else ("?", 0)
    print(f"\n{method} ({args.format}, {os.path.basename(so)}, {func})")
    print(f"  executed: {total / (iters * lanes):.2f} instructions per skinned vertex; the vertex path and the flush "
          f"cover {100 * covered / total:.1f} % of them")
    print(f"  vertex path: {len(vertex)} instructions per iteration ({lanes} lanes): " +
          ", ".join(f"{k} {v}" for k, v in mx.most_common()))
    if flush:
        print(f"  flush: {len(flush)} instructions, {flushes_per_vertex:.3f} per iteration "
              f"(llvm-mca: {fm['steady']:.1f} cycles each alone)")
    print(f"  llvm-mca {args.mcpu}, vertex path alone: {vm['steady']:.1f} cycles per iteration steady, "
          f"{vm['alone']} for one iteration alone; dispatch bound {vm['uops'] / vm['width']:.1f} "
          f"({vm['width']} wide), busiest FP pipe {busiest[0]} {busiest[1]:.1f}")
    print(f"  dispatch stalled (share of cycles): " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in vm["stalls"].items() if v > 0.005))
    print(f"  llvm-mca, whole tile ({T} vertices + {g} flushes): {per_iter:.1f} cycles per iteration, "
          f"{per_iter / lanes:.2f} per skinned vertex -> {rate:.0f} M skinned vertices/s at {args.ghz} GHz on {args.cores} cores")
    if stood_in:
        print(f"  {stood_in} instructions of the vertex path and the flush modelled by a stand-in (see stand_in)")
    if odd:
        print(f"  warning: llvm-mca gives {', '.join(odd)} a placeholder latency (>= 100 cycles); the prediction overstates them")


SAMPLE = """# callgrind format
version: 1
positions: instr line
events: Ir
ob=(1) /lib/other.so
fn=(1) elsewhere
0x10 0 5
ob=(2) /tmp/k.so
fl=(3) ???
fn=(2) _pocl_kernel_skin_dlb_workgroup
0x2620 0 3
+4 0 3
cob=(1)
cfn=(1)
calls=3 0x10 0
+2 0 999
+3 0 7
* 0 1
-5 0 2
fn=(1)
0x12 0 4
ob=(2)
fn=(2)
0x2620 0 1
"""


def self_test():
    """Checks the callgrind parser (compressed names, relative positions, call costs) and the tile schedule."""
    with tempfile.NamedTemporaryFile("w", suffix=".callgrind", delete=False) as f:
        f.write(SAMPLE)
        name = f.name
    try:
        got = parse_callgrind(name)
    finally:
        os.unlink(name)
    k, o = ("/tmp/k.so", "_pocl_kernel_skin_dlb_workgroup"), ("/lib/other.so", "elsewhere")
    want = {(*k, 0x2620): 4, (*k, 0x2624): 5, (*k, 0x2629): 8, (*o, 0x10): 5, ("/tmp/k.so", "elsewhere", 0x12): 4}
    assert dict(got) == want, f"parse_callgrind: {dict(got)} != {want}"
    assert tile_schedule(6, 8) == [False, False, True, False, False, True, False, True], tile_schedule(6, 8)
    assert sum(tile_schedule(4, 8)) == 2 and sum(tile_schedule(3, 16)) == 3
    assert stand_in("vbroadcastss", "%xmm2,%ymm5") == ("vshufps", "$0x0,%ymm2,%ymm2,%ymm5")
    assert stand_in("vbroadcastss", "0x8(%rax),%ymm5") == ("vbroadcastss", "0x8(%rax),%ymm5")
    assert mix([(0, "vmovaps", "%ymm1,0x40(%rsp)"), (0, "vmovaps", "0x40(%rsp),%ymm1"), (0, "vfmadd231ps", "%ymm1,%ymm2,%ymm3"),
                (0, "vmovaps", "%ymm1,%ymm2"), (0, "vmovups", "(%rdi),%ymm2"), (0, "jb", "3f10")]) == \
        collections.Counter({"stack store": 1, "stack load": 1, "fma": 1, "register move": 1, "load": 1})
    print("kernel_mca.py self-test: ok")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--method", action="append")
    ap.add_argument("--vertex-format", dest="format", default="f32", choices=sorted(FORMATS))
    ap.add_argument("--instances", type=int, default=16)
    ap.add_argument("--mcpu", default="znver2")
    ap.add_argument("--ghz", type=float, default=2.5)
    ap.add_argument("--cores", type=int, default=os.cpu_count())
    ap.add_argument("--kernel-dir")
    ap.add_argument("--keep", help="keep the callgrind files and the llvm-mca inputs (METHOD-FORMAT-vertex.s, "
                    "-flush.s, -tile.s) in this folder")
    ap.add_argument("--self-test", action="store_true", help="check the parsers and exit")
    args = ap.parse_args()
    if args.self_test:
        return self_test()
    for tool in ("valgrind", "llvm-mca", "objdump"):
        if not shutil.which(tool):
            sys.exit(f"kernel_mca.py: {tool} is not installed")
    if not os.access(os.path.join(ROOT, "build", "crowdskin_kernel_ab"), os.X_OK):
        sys.exit("kernel_mca.py: build/crowdskin_kernel_ab missing (scripts/build.sh)")
    tmp = args.keep or tempfile.mkdtemp()
    os.makedirs(tmp, exist_ok=True)
    try:
        for m in args.method or ["lbs", "dlb", "dlb-precomputed", "dlb-scale"]:
            analyse(m, args, tmp)
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
