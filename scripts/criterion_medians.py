#!/usr/bin/env python3
"""Prints the median of every criterion benchmark under target/criterion (or argv[1])."""
import json, pathlib, sys

root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "target/criterion")
for f in sorted(root.glob("*/*/new/estimates.json")):
    d = json.loads(f.read_text())
    ns = d["median"]["point_estimate"]
    unit, div = ("ms", 1e6) if ns >= 1e5 else ("µs", 1e3)
    print(f"{f.parent.parent.parent.name}/{f.parent.parent.name:<40} median {ns / div:9.3f} {unit}")
