#!/usr/bin/env python3
"""interFoam's damBreak at t = 0.05 .. 0.25 s: the centre of the rightmost bottom cell and
of the highest left-wall cell with alpha.water >= 0.5, the quantities bench_dambreak prints
for fluid-node. Usage: interfoam_shape.py CASE_DIR (after interFoam and
`postProcess -func writeCellCentres -time 0` ran in it)."""
import os
import re
import sys


def field(path):
    text = open(path).read()
    m = re.search(r"internalField\s+nonuniform\s+List<scalar>\s*(\d+)\s*\(", text)
    if not m:
        raise SystemExit(f"{path}: no nonuniform scalar internalField")
    n = int(m.group(1))
    return [float(v) for v in text[m.end():].split(")")[0].split()[:n]]


case = sys.argv[1]
cx, cy = field(os.path.join(case, "0", "Cx")), field(os.path.join(case, "0", "Cy"))
bottom, left = min(cy), min(cx)
for t in ["0.05", "0.1", "0.15", "0.2", "0.25"]:
    path = os.path.join(case, t, "alpha.water")
    if not os.path.exists(path):
        continue
    a = field(path)
    front = max((x for x, y, f in zip(cx, cy, a) if abs(y - bottom) < 1e-9 and f >= 0.5), default=float("nan"))
    height = max((y for x, y, f in zip(cx, cy, a) if abs(x - left) < 1e-9 and f >= 0.5), default=float("nan"))
    print(f"t = {float(t):.2f} s: front (bottom cell centre, alpha >= 0.5) x = {front:.4f} m, column at the left wall z = {height:.4f} m")
