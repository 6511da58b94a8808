#!/usr/bin/env python3
"""Checks the module layering of host/ (docs/ARCHITECTURE.md): a module's files include only its own
headers, the bottom modules (BASE) and the modules below it, so there is no cycle. Exit 1 naming each
include that breaks it. Run from anywhere; ctest runs it as Layers.NoModuleIncludesOneAbove."""
import os
import re
import sys

# Each module and the modules it may include besides itself and the bottom ones every module may
# include (BASE: the public header's types, the kernels' ABI, file writing and JSON helpers), lowest first.
BASE = {"kernels", "io", "crowdskin"}  # crowdskin: the public header (include/crowdskin/)
ALLOWED = {
    "io": [],
    "dq": [],
    "asset": ["dq"],
    "ref": ["asset", "dq"],
    "cl": [],
    "skin": ["cl", "ref", "asset", "dq"],
    "anim": ["skin", "ref", "asset", "dq"],
    "sched": ["skin"],
    "render": [],
    "demo": ["ref", "dq"],
    "engine": ["anim", "sched", "skin", "cl", "ref", "asset", "dq"],
    "app": ["engine", "render", "anim", "sched", "skin", "cl", "ref", "asset", "dq", "demo"],
    "cli": ["app", "engine", "render", "anim", "sched", "skin", "cl", "ref", "asset", "dq", "demo"],
}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"/]+)/[^"]+"', re.M)
# <module/...> too (<crowdskin/crowdskin.h>, <engine/...>); other angle includes are libraries.
ANGLE = re.compile(r'^\s*#\s*include\s+<([^>/]+)/[^>]+>', re.M)


def main():
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "host")
    bad = []
    for module in sorted(os.listdir(root)):
        folder = os.path.join(root, module)
        if not os.path.isdir(folder):
            continue
        if module not in ALLOWED:
            bad.append(f"host/{module}/: a module the layering does not know (add it to scripts/check_layers.py)")
            continue
        for name in sorted(os.listdir(folder)):
            with open(os.path.join(folder, name), encoding="utf-8") as f:
                text = f.read()
                deps = INCLUDE.findall(text) + [d for d in ANGLE.findall(text) if d in ALLOWED or d in BASE]
                for dep in deps:
                    if dep != module and dep not in BASE and dep not in ALLOWED[module]:
                        bad.append(f"host/{module}/{name} includes {dep}/, which is not below {module}")
    for b in bad:
        print(b)
    if not bad:
        print(f"layers: {len(ALLOWED)} modules, every include points down")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
