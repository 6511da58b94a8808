#!/usr/bin/env python3
"""Validates bake manifests against docs/manifest.schema.json (JSON Schema 2020-12, the jsonschema
package). Usage: check_manifest.py MANIFEST... Exit 0 all valid, 1 some invalid (each error named
with its path in the document), 77 jsonschema is not installed."""
import json
import os
import sys

try:
    import jsonschema
except ImportError:
    print("check_manifest: the jsonschema package is not installed (python3 -m pip install jsonschema)", file=sys.stderr)
    sys.exit(77)

SCHEMA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "docs", "manifest.schema.json")


def main(paths):
    with open(SCHEMA) as f:
        schema = json.load(f)
    validator = jsonschema.Draft202012Validator(schema)
    bad = 0
    for p in paths:
        with open(p) as f:
            doc = json.load(f)
        for e in sorted(validator.iter_errors(doc), key=lambda e: list(e.absolute_path)):
            bad += 1
            where = "/".join(str(x) for x in e.absolute_path) or "(top)"
            print(f"{p}: {where}: {e.message}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
