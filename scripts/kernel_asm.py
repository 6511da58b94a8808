#!/usr/bin/env python3
"""Instruction counts of a PoCL-compiled skinning kernel's vertex loop, from the disassembly.

Usage: scripts/kernel_asm.py KERNEL.so [--print]
Finds the kernel's work-group function, takes the backward-branch loop with the most FMAs (the vertex
loop: one iteration skins one vertex for 16 instances), and prints its instruction count, per skinned
vertex (/16 lanes), and a histogram by mnemonic. The .so files are in $POCL_CACHE_DIR (see
scripts/kernel_asm.sh, which builds and runs a kernel with a fresh cache and calls this).
"""
import collections, re, subprocess, sys

def main():
    so = sys.argv[1]
    text = subprocess.run(["objdump", "-d", "--no-show-raw-insn", so], capture_output=True, text=True, check=True).stdout
    funcs, cur = {}, None
    for line in text.splitlines():
        m = re.match(r"^([0-9a-f]+) <(.*)>:$", line)
        if m:
            cur = m.group(2); funcs[cur] = []; continue
        m = re.match(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if m and cur:
            funcs[cur].append((int(m.group(1), 16), m.group(2), m.group(3)))
    name = next((f for f in funcs if f.endswith("_workgroup_fast")), None) or next(f for f in funcs if "workgroup" in f)
    ins = funcs[name]
    best = None
    for i, (addr, mn, ops) in enumerate(ins):
        if not mn.startswith("j"): continue
        m = re.match(r"([0-9a-f]+) <", ops)
        if not m: continue
        target = int(m.group(1), 16)
        if target >= addr: continue
        body = [x for x in ins if target <= x[0] <= addr]
        fmas = sum(1 for x in body if "fma" in x[1] or "fnma" in x[1] or "fms" in x[1])
        if best is None or fmas > best[0]: best = (fmas, target, addr, body)
    if best is None: sys.exit("no loop found in " + name)
    fmas, lo, hi, body = best
    hist = collections.Counter(x[1] for x in body)
    vec = sum(c for m, c in hist.items() if m.startswith("v") or m.startswith("k"))
    print(f"{so}\n{name}: vertex loop 0x{lo:x}-0x{hi:x}: {len(body)} instructions per 16-lane vertex "
          f"({len(body) / 16:.1f} per skinned vertex), {vec} vector, {fmas} FMA")
    print("  " + ", ".join(f"{m} {c}" for m, c in hist.most_common()))
    if "--print" in sys.argv:
        for a, m, o in body: print(f"  {a:x}: {m} {o}")

main()
