#!/usr/bin/env python3
"""docs/VALIDATION.md from runs of the laboratory cases, never by hand.

    python3 tools/validation.py run   [--root runs/validation] [--only GROUP ...] [--jobs N]
                                      [--orchestrator BIN] [--retry-failed] [--dry-run]
    python3 tools/validation.py write [--root runs/validation] [--output docs/VALIDATION.md]

`run` makes every run of the groups below that has not ended yet, up to N side by side,
printing the estimated time left after each; each run writes its folder when it ends, so an
interrupted validation continues where it stopped and loses no finished run (a run cut
short goes on from its last checkpoint, `run --resume`) (delete a run's
folder to run it again; a failed run is a result, run again only with --retry-failed). A
study value equal to the case file's own is a copy of the case's defaults run. Each job's
table is made from its runs once all have ended. `--orchestrator` takes a copy of the
release binary (with a COMMIT file beside it naming its commit), so a validation of many
hours runs one program while the tree is rebuilt. `write` makes the document from what is
under ROOT; a section whose runs are not there keeps what the previous document said, marked
as made by an earlier version, or says it is not run yet; it is never filled in.

ROOT holds the runs' logs and fields (gigabytes, not committed). The small outputs of each
ended run (summary.json, timeseries.csv gzipped, the last failure map, the tables) are
copied into docs/validation-runs/ as it ends: committed, they survive a fresh checkout, and
`run` and `write` restore them into ROOT first, so an ended run is never run again for want
of its folder. Runs whose results the previous document already holds (a carried row) run
after those that have none.

Groups:
  defaults     every case file with its defaults (`orchestrator table`)
  pfem         the uncoupled cases (A1, B1a-c) with the PFEM rockfill
  convergence  B of A2.1 and B2a.1 (and A1 with the PFEM rockfill) against m, the solid mesh,
               the coupling step and the failure threshold (`orchestrator study`)
  formulation  (drag exchange) x (yield slope) for A2.1-A2.3 and B2a.1-B2a.3
  laws         A2.1 and B2a.1 with the optional rockfill laws (Barton-Kjaernsli, mu(I), both),
               illustrative parameters (solid-node README, "The optional laws")
  sensitivity  A1's steady heads against the cell size, the porosity and D50 (the source's
               Figs. 10-13), one profile plot per study
  three_d      A1 and B1a in 3D beside their 2D runs: the 2D-against-3D heads during the
               filling and at the steady state, the three sensor lines, B1a 3D at 5, 4, 3 cm

Only the Python standard library; the numbers come from each run's summary.json and the
tables `orchestrator table` and `study` write.
"""

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
ORCH_COMMIT = "unknown"
# The orchestrator the runs use (`--orchestrator`): by default the release build; a copy of
# it keeps a long validation on one program while the tree is rebuilt.
ORCH = REPO / "target" / "release" / "orchestrator"
# The committed record of the ended runs: their small outputs, in ROOT's layout.
RECORD = REPO / "docs" / "validation-runs"
# The document `write` makes (`--output`); `run` reads the rows it carries.
OUTPUT = REPO / "docs" / "VALIDATION.md"
# What of a run the record keeps (each file under 1 MB; the timeseries gzipped).
RECORD_FILES = ["summary.json", "validation-run.json", "table.md", "table.csv", "study.md",
                "study.csv"]

# The solid mesh of each case file and the study values around it (half, default, twice).
MESH = {"a2_1": 3400, "b2a_1": 8000, "a1": 3400}
CONVERGENCE_CASES = [
    ("a2_1", []),
    ("b2a_1", []),
    ("a1", ["solid.model=\"pfem\""]),
]
FORMULATION_CASES = ["a2_1", "a2_2", "a2_3", "b2a_1", "b2a_2", "b2a_3"]
EXCHANGES = ["momentum_consistent", "source"]
YIELD_SLOPES = ["tan_phi", "sin_phi"]
LAW_CASES = ["a2_1", "b2a_1"]
# A1's sensitivities as the source reports them (its Figs. 10-13): (study parameter, values,
# what). The porosity across the range and finely around the source's 0.38.
SENSITIVITY = [
    ("resolution", ["0.04", "0.02", "0.01"], "the cell size [m]"),
    ("porosity", ["0.30", "0.33", "0.36", "0.37", "0.38", "0.39", "0.41", "0.45"],
     "the porosity n"),
    ("d50", ["0.01", "0.02", "0.03", "0.05", "0.08"], "the grain size D50 [m]"),
]
# The 3D runs: (name, case, --set values, what). B1a's mesh study at the source's sizes.
THREE_D = [
    ("a1", "a1", [], "A1 in 2D (2 cm cells)"),
    ("a1_4cm", "a1", ["grid.nx=163", "grid.nz=40"], "A1 in 2D at the 3D run's 4 cm cells"),
    ("a1_3d", "a1_3d", [], "A1 in 3D (4 cm cells, 404,240)"),
    ("b1a", "b1a", [], "B1a in 2D (2 cm cells)"),
    ("b1a_3d_5cm", "b1a_3d", [], "B1a in 3D, 5 cm cells (135,240)"),
    ("b1a_3d_4cm", "b1a_3d", ["grid.nx=115", "grid.ny=62", "grid.nz=38", "grid.z_max=1.52",
                              "solid.extrusion.layers=62"], "B1a in 3D, 4 cm cells (270,940)"),
    ("b1a_3d_3cm", "b1a_3d", ["grid.nx=153", "grid.ny=82", "grid.nz=50",
                              "solid.extrusion.layers=82"], "B1a in 3D, 3 cm cells (627,300)"),
]
# The source's 2D-against-3D comparison times during A1's filling [s].
FILLING_TIMES = [10.0, 25.0, 50.0, 75.0]
# Illustrative, not measured limestone: the envelope passes through the cases' 41 degrees at
# p' = 5 kPa (phi_b 30, R 8 degrees a decade: S = 5 kPa x 10^(11/8)), capped at Leps' 55; the
# mu(I) rise and I_0 are the glass beads' of Jop et al. (2006). solid-node README has why.
BARTON_KJAERNSLI = ("solid.material.barton_kjaernsli={basic_angle_deg=30.0, roughness_deg=8.0, "
                    "strength=1.186e5, max_angle_deg=55.0}")
MU_I = "solid.material.mu_i={friction_rise=0.261, inertial_number_scale=0.279}"
LAWS = [
    ("default", [], "the default law (constant phi' = 41 degrees)"),
    ("bk", [BARTON_KJAERNSLI], "the Barton-Kjaernsli envelope (41 degrees at 5 kPa)"),
    ("mui", [MU_I], "mu(I) flow"),
    ("both", [BARTON_KJAERNSLI, MU_I], "the envelope and mu(I)"),
]


# The study values of each convergence parameter: (short name, key, values, what). The
# mesh values are half, the default and twice the case's (MESH).
def convergence_studies(case):
    t = MESH[case]
    return [
        ("m", "solid.material.m", ["1e3", "1e4", "1e5"], "the regularisation m [s]"),
        ("mesh", "solid.target_triangles", [str(t // 2), str(t), str(2 * t)],
         "the solid mesh (triangles)"),
        ("dt", "coupling.solid_dt", ["0.1", "0.05", "0.025"],
         "the coupling step dt_s [s], R = 10"),
        ("threshold", "solid.failure_threshold", ["0.02", "0.03", "0.04"],
         "the failure threshold [m]"),
    ]


# The value of each study key in the case files, when a study value equals it the run is
# the case's defaults run (copied, not run again: the same case gives the same run).
CASE_DEFAULTS = {"solid.material.m": "1e4", "coupling.solid_dt": "0.1",
                 "solid.failure_threshold": "0.03"}


def table_job(group, name, sub, cases, sets, what, order=None, defaults_run=False):
    """A table: one unit per case (each into ROOT/<sub>/<case>/, in `order`), then the table
    of all. `defaults_run`: each run is the case's defaults run (no --set), copied."""
    extra = [a for x in sets for a in ("--set", x)]
    files = [f"cases/{c}.toml" for c in cases]
    units = [(c, f"{sub}/{c}", ["table", f"cases/{c}.toml", "--out", "{dir}", "--quiet",
                                "--keep-completed"] + extra, c,
              f"defaults/{c}" if defaults_run and not sets else None) for c in order or cases]
    final = ["table"] + files + ["--out", "{dir}", "--quiet", "--from-existing"] + extra
    return (group, name, sub, final, what, units)


def dir_piece(v):
    return "".join("_" if c in "/\\" or c.isspace() else c for c in v)


def study_job(group, name, sub, case, key, values, sets, what, defaults_of=None):
    """A study: one unit per value (each into ROOT/<sub>/study_<case>_<key>/<key>=<v>/),
    then the study's table and plot over every value."""
    extra = [a for x in sets for a in ("--set", x)]
    base = f"{sub}/study_{case}_{key}"
    units = []
    for v in values:
        same = defaults_of if (defaults_of and CASE_DEFAULTS.get(key) == v) else None
        if defaults_of and key == "solid.target_triangles" and v == str(MESH[case]):
            same = defaults_of
        units.append((f"{key}={v}", f"{base}/{key}={dir_piece(v)}",
                      ["study", f"cases/{case}.toml", "--param", key, "--values", v,
                       "--out", "{dir}", "--quiet", "--keep-completed"] + extra, case, same))
    final = ["study", f"cases/{case}.toml", "--param", key, "--values", ",".join(values),
             "--out", "{dir}", "--quiet", "--keep-completed"] + extra
    return (group, name, sub, final, what, units)


ALL_CASES = sorted(p.stem for p in (REPO / "cases").glob("*.toml"))
# The order the defaults run in: the six coupled cases first (their B is what users look at
# first), the 3D cases last (an hour each on 2 cores).
RUN_FIRST = ["a2_1", "b2a_1", "a2_2", "a2_3", "b2a_2", "b2a_3", "a_hydrograph"]
RUN_LAST = ["b1a_3d", "a1_3d"]
DEFAULTS_ORDER = RUN_FIRST + [c for c in ALL_CASES if c not in RUN_FIRST + RUN_LAST] + [
    c for c in RUN_LAST if c in ALL_CASES]


def jobs():
    """Every job: (group, name, folder under ROOT, the command that makes its table, what it
    is, its units). A unit is one run: (name, its folder under ROOT, the command that makes
    it, the case, the defaults run it equals or None)."""
    out = [
        table_job("defaults", "table", "defaults", ALL_CASES, [],
                  "every case file with its defaults", DEFAULTS_ORDER),
        table_job("pfem", "table", "pfem", ["a1", "b1a", "b1b", "b1c"],
                  ['solid.model="pfem"'], "the uncoupled cases with the PFEM rockfill"),
    ]
    for case, sets in CONVERGENCE_CASES:
        for short, key, values, what in convergence_studies(case):
            out.append(study_job(
                "convergence", f"{case} {short}", f"convergence/{case}_{short}", case, key,
                values, sets, f"{case}{' (PFEM)' if sets else ''}: B against {what}",
                defaults_of=None if sets else f"defaults/{case}"))
    for case in FORMULATION_CASES:
        for slope in YIELD_SLOPES:
            out.append(study_job(
                "formulation", f"{case} {slope}", f"formulation/{case}_{slope}", case,
                "solid.drag_exchange", [f'"{e}"' for e in EXCHANGES],
                [f'solid.material.yield_slope="{slope}"'],
                f"{case}: the drag exchanges with yield_slope = {slope}"))
    for case in LAW_CASES:
        for short, sets, what in LAWS:
            out.append(table_job("laws", f"{case} {short}", f"laws/{case}_{short}", [case],
                                 sets, f"{case} with {what}", defaults_run=True))
    for short, values, what in SENSITIVITY:
        out.append(study_job("sensitivity", f"a1 {short}", f"sensitivity/a1_{short}", "a1",
                             short, values, [], f"a1: the steady heads against {what}"))
    for name, case, sets, what in THREE_D:
        extra = [a for x in sets for a in ("--set", x)]
        cmd = ["run", f"cases/{case}.toml", "--out", "{dir}", "--quiet", "--overwrite"] + extra
        out.append(("three_d", name, f"three_d/{name}", cmd, what,
                    [(name, f"three_d/{name}", cmd, case, None)]))
    return out


def summaries(folder):
    """Every summary.json under folder, by its path relative to folder."""
    found = {}
    for p in sorted(Path(folder).rglob("summary.json")):
        try:
            found[str(p.parent.relative_to(folder))] = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError) as e:
            found[str(p.parent.relative_to(folder))] = {"status": f"unreadable: {e}"}
    return found


def run_done(folder):
    """A run is done when its summary says it completed (an interrupted or failed run is run
    again)."""
    try:
        return json.loads((Path(folder) / "summary.json").read_text()).get("status") == "completed"
    except (OSError, json.JSONDecodeError):
        return False


# What a summary's error says when the run was stopped from outside (Ctrl-C, a kill, the end
# of a session), not by its own failure.
STOPPED_FROM_OUTSIDE = ("SIGTERM", "SIGINT", "SIGKILL", "interrupted")


def run_ended(folder):
    """A run has ended when it wrote a summary, completed or failed by itself (a failed run is
    a result to report, not to run again unless asked: `run --retry-failed`); a run stopped
    from outside has not ended: it goes on from its checkpoint."""
    try:
        s = json.loads((Path(folder) / "summary.json").read_text())
    except (OSError, json.JSONDecodeError):
        return False
    if s.get("status") is None:
        return False
    return s.get("status") == "completed" or not any(
        w in (s.get("error") or "") for w in STOPPED_FROM_OUTSIDE)


def done(folder):
    """A job is done when it wrote its table (table.md or study.md), a single run when its
    summary says it ended."""
    if any(Path(folder).rglob("table.md")) or any(Path(folder).rglob("study.md")):
        return True
    return run_ended(folder)


def series(folder):
    """timeseries.csv of a run: (header, rows of floats)."""
    lines = (Path(folder) / "timeseries.csv").read_text().splitlines()
    header = lines[0].split(",")
    rows = [[float(v) if v else float("nan") for v in line.split(",")] for line in lines[1:]]
    return header, rows


def row_at(rows, t):
    """The row nearest to time t [s], if the run reached it."""
    best = min(rows, key=lambda r: abs(r[0] - t))
    return best if abs(best[0] - t) < 0.051 else None


def heads(header, row):
    """{sensor name: head} of a row."""
    return {h[len("head_"):-len("_m")]: v for h, v in zip(header, row) if h.startswith("head_")}


def run_facts(folder):
    """Cells, wall time, steady time, balance and status of a single run."""
    s = json.loads((Path(folder) / "summary.json").read_text())
    wb = s.get("water_balance", {})
    return (f"{s.get('status')}, t = {s.get('sim_time_s', 0):.1f} s, "
            f"steady {'yes' if s.get('steady') else 'no'}, wall {s.get('wall_time_s', 0):.0f} s, "
            f"balance error {wb.get('relative_error') or 0:.2e}, "
            f"{s.get('coupling', {}).get('fluid_steps')} fluid / "
            f"{s.get('coupling', {}).get('solid_steps')} solid steps")


def steady_heads(folder):
    """{sensor name: mean head over the last window} of a run (its summary)."""
    s = json.loads((Path(folder) / "summary.json").read_text())
    return {h["name"]: h.get("head_mean_m") if h.get("head_mean_m") is not None
            else h.get("head_m") for h in s.get("sensors", [])}


LINES = ("0.04", "1.23", "2.42")


def line_heads(h3, x):
    """The 3D heads at x on the three sensor lines (None where a line has no sensor)."""
    return [h3.get(f"y{y}x{x}") for y in LINES]


def pct(a, b):
    return f"{100 * (a - b) / b:+.2f} %" if b and abs(b) > 1e-9 else "-"


def svg_profiles(path, curves, title, xlabel="x [m]", ylabel="bottom head [m]"):
    """A plain SVG of curves from zero up: curves = [(label, colour, dashed, [(x, y)])]."""
    pts = [p for _, _, _, c in curves for p in c]
    if not pts:
        return False
    x0, x1 = min(p[0] for p in pts), max(p[0] for p in pts)
    h1 = max(max(p[1] for p in pts), 1e-3) * 1.1
    w, h, m = 760, 440, 60
    sx = lambda x: m + (x - x0) / max(x1 - x0, 1e-9) * (w - 2 * m)
    sy = lambda v: h - m - v / h1 * (h - 2 * m)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" '
           f'font-family="sans-serif" font-size="12">',
           f'<rect width="{w}" height="{h}" fill="white"/>',
           f'<text x="{w / 2}" y="20" text-anchor="middle" font-size="14">{title}</text>',
           f'<line x1="{m}" y1="{h - m}" x2="{w - m}" y2="{h - m}" stroke="black"/>',
           f'<line x1="{m}" y1="{m}" x2="{m}" y2="{h - m}" stroke="black"/>',
           f'<text x="{w / 2}" y="{h - 20}" text-anchor="middle">{xlabel}</text>',
           f'<text x="15" y="{h / 2}" transform="rotate(-90 15 {h / 2})" '
           f'text-anchor="middle">{ylabel}</text>']
    for k in range(6):
        x = x0 + k * (x1 - x0) / 5
        v = k * h1 / 5
        out.append(f'<text x="{sx(x):.1f}" y="{h - m + 15}" text-anchor="middle">{x:.2f}</text>')
        out.append(f'<text x="{m - 5}" y="{sy(v) + 4:.1f}" text-anchor="end">{v:.2f}</text>')
    for i, (label, colour, dashed, c) in enumerate(curves):
        d = " ".join(f"{sx(x):.1f},{sy(v):.1f}" for x, v in c)
        dash = ' stroke-dasharray="6,4"' if dashed else ""
        out.append(f'<polyline points="{d}" fill="none" stroke="{colour}" stroke-width="2"{dash}/>')
        ly = m + 16 * i
        out.append(f'<line x1="{w - m - 190}" y1="{ly}" x2="{w - m - 160}" y2="{ly}" '
                   f'stroke="{colour}" stroke-width="2"{dash}/>')
        out.append(f'<text x="{w - m - 155}" y="{ly + 4}">{label}</text>')
    out.append("</svg>")
    Path(path).write_text("\n".join(out) + "\n")
    return True


def three_d_lines(root):
    """The 2D-against-3D tables: A1's heads during the filling and at the steady state on
    each sensor line, B1a's steady heads at each 3D cell size."""
    out = []
    d2, d3 = root / "three_d" / "a1", root / "three_d" / "a1_3d"
    if done(d2) and done(d3):
        (h2, r2), (h3, r3) = series(d2), series(d3)
        out += ["#### A1: 2D (2 cm) against 3D (4 cm), bottom heads [m]", "",
                "During the filling (the source's times): the 2D head, the 3D centreline "
                "(y = 1.23 m) head and their difference relative to the 2D head.", "",
                "| t [s] | x [m] | 2D | 3D y = 1.23 | 3D - 2D |", "|---|---|---|---|---|"]
        for t in FILLING_TIMES:
            a, b = row_at(r2, t), row_at(r3, t)
            if a is None or b is None:
                continue
            ha, hb = heads(h2, a), heads(h3, b)
            for name, v in ha.items():
                x = name[1:]
                c = hb.get(f"y1.23x{x}")
                if c is not None and x in ("1.90", "2.20", "2.50", "2.70", "3.00", "3.40"):
                    out.append(f"| {t:.0f} | {x} | {v:.4f} | {c:.4f} | {pct(c, v)} |")
        colours = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd"]
        curves = []
        for k, t in enumerate(FILLING_TIMES + [None]):
            a = row_at(r2, t) if t is not None else None
            b = row_at(r3, t) if t is not None else None
            ha = heads(h2, a) if a else steady_heads(d2)
            hb = heads(h3, b) if b else steady_heads(d3)
            label = f"t = {t:.0f} s" if t is not None else "steady"
            two = sorted((float(n[1:]), v) for n, v in ha.items() if v is not None)
            three = sorted((float(n.split("x")[1]), v) for n, v in hb.items()
                           if n.startswith("y1.23x") and v is not None)
            curves += [(f"{label} 2D", colours[k], False, two),
                       (f"{label} 3D centreline", colours[k], True, three)]
        figure = REPO / "docs" / "figures" / "a1_2d_against_3d.svg"
        figure.parent.mkdir(parents=True, exist_ok=True)
        if svg_profiles(figure, curves, "A1: 2D (2 cm, solid) against 3D (4 cm, dashed)"):
            out += ["", "Plotted: `docs/figures/a1_2d_against_3d.svg` (the profiles above, "
                    "2D solid, the 3D centreline dashed).", ""]
        s2, s3 = steady_heads(d2), steady_heads(d3)
        d4 = root / "three_d" / "a1_4cm"
        s4 = steady_heads(d4) if done(d4) else {}
        out += ["", "At the steady state (each run's mean over its last window): the three "
                "3D lines, the centreline against 2D at 2 cm and at the same 4 cm cells, and "
                "the lines' spread (largest minus smallest, relative to the centreline).", "",
                "| x [m] | 2D 2 cm | 2D 4 cm | 3D y = 0.04 | 3D y = 1.23 | 3D y = 2.42 "
                "| 3D - 2D (2 cm) | 3D - 2D (4 cm) | spread |",
                "|---|---|---|---|---|---|---|---|---|"]
        for name, v in s2.items():
            x = name[1:]
            ls = line_heads(s3, x)
            if v is None or any(l is None for l in ls):
                continue
            v4 = s4.get(name)
            spread = (max(ls) - min(ls)) / ls[1] if ls[1] > 1e-9 else 0.0
            out.append(f"| {x} | {v:.4f} | " + (f"{v4:.4f}" if v4 is not None else "-") + " | " +
                       " | ".join(f"{l:.4f}" for l in ls) +
                       f" | {pct(ls[1], v)} | " + (pct(ls[1], v4) if v4 is not None else "-") +
                       f" | {100 * spread:.2f} % |")
        out.append("")
    d2 = root / "three_d" / "b1a"
    sizes = [(n, root / "three_d" / f"b1a_3d_{n}") for n in ("5cm", "4cm", "3cm")]
    sizes = [(n, d) for n, d in sizes if done(d)]
    if done(d2) and sizes:
        s2 = steady_heads(d2)
        s3 = {n: steady_heads(d) for n, d in sizes}
        out += ["#### B1a: steady bottom heads [m], 2D (2 cm) and the 3D centreline at each cell size", "",
                "| x [m] | 2D | " + " | ".join(f"3D {n}" for n, _ in sizes) +
                " | spread of the lines (finest) |", "|---" * (len(sizes) + 3) + "|"]
        finest = sizes[-1][0]
        for name, v in s2.items():
            x = name[1:]
            cells = [s3[n].get(f"y1.23x{x}") for n, _ in sizes]
            ls = line_heads(s3[finest], x)
            if v is None or any(c is None for c in cells):
                continue
            spread = ((max(ls) - min(ls)) / ls[1] if None not in ls and ls[1] > 1e-9 else 0.0)
            out.append(f"| {x} | {v:.4f} | " + " | ".join(f"{c:.4f}" for c in cells) +
                       f" | {100 * spread:.2f} % |")
        out.append("")
    return out


def command_line(args, folder):
    return "orchestrator " + " ".join(
        a.replace("{dir}", str(folder)) if "{dir}" in a else
        (f"'{a}'" if any(c in a for c in ' "') else a) for a in args)


# A first guess of a run's wall time on 2 cores [s], by case, until a run of that case has
# finished here (then its mean wall time is the guess): the ETA printed between runs.
FIRST_GUESS_S = {"a1": 300, "a1_3d": 3600, "a2_1": 900, "a2_2": 900, "a2_3": 900,
                 "a_hydrograph": 1200, "b1a": 300, "b1a_3d": 1800, "b1b": 300, "b1c": 300,
                 "b2a_1": 400, "b2a_2": 600, "b2a_3": 900}


def wall_guesses(root):
    """{case: mean wall time [s] of its completed runs under root}."""
    walls = {}
    for s in summaries(root).values():
        if s.get("status") == "completed" and s.get("case") and s.get("wall_time_s"):
            walls.setdefault(s["case"].split("/")[-1], []).append(s["wall_time_s"])
    return {c: sum(v) / len(v) for c, v in walls.items()}


def loadavg():
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def argv_of(args, folder):
    return [str(ORCH)] + [a.replace("{dir}", str(folder)) for a in args]


def hours(s):
    return f"{s / 3600:.1f} h" if s >= 5400 else f"{s / 60:.0f} min"


def record_run(root, folder):
    """Copy the small outputs of an ended run (and any table beside it) into RECORD."""
    import gzip
    dst = RECORD / folder.relative_to(root)
    dst.mkdir(parents=True, exist_ok=True)
    for name in RECORD_FILES:
        if (folder / name).is_file():
            shutil.copyfile(folder / name, dst / name)
    ts = folder / "timeseries.csv"
    if ts.is_file():
        # mtime 0: the same series gives the same bytes, so a re-record changes nothing.
        with open(dst / "timeseries.csv.gz", "wb") as raw:
            with gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=9, mtime=0) as gz:
                gz.write(ts.read_bytes())
    pngs = sorted((folder / "plots").glob("failure_*.png"),
                  key=lambda p: float(p.stem.split("_")[1].rstrip("s")))
    if pngs:
        (dst / "plots").mkdir(exist_ok=True)
        for old in (dst / "plots").glob("failure_*.png"):
            old.unlink()
        deflated_png(pngs[-1], dst / "plots" / pngs[-1].name)


def record_tables(root, sub):
    """Copy a job's tables (table.md/csv, study.md/csv anywhere under ROOT/sub) into RECORD."""
    for t in (root / sub).rglob("*"):
        if t.is_file() and t.name in RECORD_FILES[2:]:
            dst = RECORD / t.relative_to(root)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(t, dst)


def restore_record(root):
    """Put the recorded runs into ROOT where ROOT lacks them (a fresh checkout): a recorded
    run has ended, whatever its folder holds."""
    import gzip
    if not RECORD.is_dir():
        return 0
    restored = 0
    for summary in sorted(RECORD.rglob("summary.json")):
        src = summary.parent
        dst = root / src.relative_to(RECORD)
        if run_ended(dst):
            continue
        dst.mkdir(parents=True, exist_ok=True)
        for f in src.rglob("*"):
            if not f.is_file():
                continue
            target = dst / f.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            if f.name == "timeseries.csv.gz":
                target.with_suffix("").write_bytes(gzip.decompress(f.read_bytes()))
            else:
                shutil.copyfile(f, target)
        restored += 1
    for t in RECORD.rglob("*"):
        if t.is_file() and t.name in RECORD_FILES[2:] and not (root / t.relative_to(RECORD)).exists():
            (root / t.relative_to(RECORD)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(t, root / t.relative_to(RECORD))
    return restored


EARLIER = "an earlier version's ("


def carried_rows_of(body):
    """{run name: its row} of the failure table in a section's lines (rows marked *earlier*
    keep their run's name)."""
    rows = [l for l in body if l.startswith("| ") and not l.startswith("| run |")
            and not l.startswith("|---")]
    return {l.split("|")[1].strip().split(" ")[0]: l.replace(" *earlier*", "", 1)
            for l in rows}


def carried_rows(path):
    """{section: {run name: its row}} of the failure tables of an existing VALIDATION.md:
    what an earlier version's runs gave, kept until the run is repeated."""
    return {what: carried_rows_of(body) for what, body in old_sections(path).items()}


def run(root, only, dry_run, n_jobs, retry_failed):
    """Every unit not ended yet, up to n_jobs side by side; each job's table once all its
    units have ended. A unit equal to a defaults run is a copy of it."""
    if not ORCH.is_file():
        sys.exit(f"{ORCH} is missing: cargo build --release --workspace --bins")
    n = restore_record(root)
    if n:
        print(f"validation: {n} ended runs restored from {RECORD.relative_to(REPO)}",
              file=sys.stderr)
    selected = [j for j in jobs() if not only or j[0] in only]
    carried = carried_rows(OUTPUT)
    pending, later = [], []
    for group, name, sub, final, what, units in selected:
        for uname, usub, uargs, case, same in units:
            folder = root / usub
            if run_done(folder) or (run_ended(folder) and not retry_failed):
                continue
            u = (group, name, uname, folder, uargs, case, same, root / sub)
            # A run whose result the document already holds from an earlier version (and a
            # copy of such a run) waits until the runs with no result at all have run.
            has_row = uname in carried.get(what, {}) or (
                same is not None and Path(same).name in carried.get(
                    "every case file with its defaults", {}))
            (later if has_row else pending).append(u)
    pending += later
    print(f"validation: {len(pending)} runs to go", file=sys.stderr)
    running = []  # (Popen, unit, start time, start load)

    def eta():
        guess = {**FIRST_GUESS_S, **wall_guesses(root)}
        left = sum(guess.get(u[5], 900) for u in pending)
        left += sum(max(guess.get(u[5], 900) - (time.time() - t0), 60)
                    for _, u, t0, _ in running)
        return left / max(n_jobs, 1)

    def finish(p, u, t0, load0):
        group, name, uname, folder = u[:4]
        (folder / "validation-run.json").write_text(json.dumps({
            "commit": ORCH_COMMIT, "exit_code": p.returncode, "wall_s": time.time() - t0,
            "load_at_start": load0, "load_at_end": loadavg()}) + "\n")
        if run_ended(folder):
            record_run(root, folder)
        print(f"validation: {group} {name} {uname}: ended (exit {p.returncode}) after "
              f"{hours(time.time() - t0)}; about {hours(eta())} left", file=sys.stderr)

    tabled = set()

    def tables_now():
        """Each job's table as soon as every unit of it has ended (failed units give failed
        rows): a unit's own `table` run leaves only its row in the job's folder."""
        for group, name, sub, final, what, units in selected:
            if dry_run or sub in tabled or sub.startswith("three_d/"):
                continue
            if not all(run_ended(root / u[1]) for u in units):
                continue
            subprocess.run(argv_of(final, root / sub), cwd=REPO, stdout=subprocess.DEVNULL)
            record_tables(root, sub)
            tabled.add(sub)

    while pending or running:
        while pending and len(running) < n_jobs:
            u = pending.pop(0)
            group, name, uname, folder, uargs, case, same, out_root = u
            if same and run_done(root / same):
                print(f"validation: {group} {name} {uname}: the same as {same}, copied",
                      file=sys.stderr)
                if not dry_run:
                    if folder.exists():
                        shutil.rmtree(folder)
                    shutil.copytree(root / same, folder, ignore=shutil.ignore_patterns("run.lock"))
                    record_run(root, folder)
                continue
            print(f"validation: {group} {name} {uname}: {command_line(uargs, out_root)} "
                  f"(about {hours(eta())} left)", file=sys.stderr)
            if dry_run:
                continue
            out_root.mkdir(parents=True, exist_ok=True)
            argv = argv_of(uargs, out_root)
            if (folder / "checkpoint" / "checkpoint.cbor").is_file():
                # An interrupted run goes on from its last checkpoint (same case, same
                # binary: the orchestrator refuses any other).
                argv = [str(ORCH), "run", "--resume", str(folder), "--quiet"]
                if uargs[0] == "study":
                    # A study's own value: an orchestrator before the checkpoint kept it
                    # among the overrides left it out (given again, it changes nothing).
                    key = uargs[uargs.index("--param") + 1]
                    value = uargs[uargs.index("--values") + 1]
                    argv += ["--set", f"{key}={value}"]
                print(f"validation: {group} {name} {uname}: resumed from its checkpoint",
                      file=sys.stderr)
            p = subprocess.Popen(argv, cwd=REPO)
            running.append((p, u, time.time(), loadavg()))
        if not running:
            break
        time.sleep(5)
        for r in list(running):
            if r[0].poll() is not None:
                running.remove(r)
                finish(*r)
                tables_now()
    tables_now()


def machine():
    cpu = "unknown processor"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 2**20:.0f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return f"{os.cpu_count()} cores ({cpu}){mem}, {platform.system()} {platform.release()}"


def commit():
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO,
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def unit_facts(folders):
    """The commit and the machine load of the runs in folders (validation-run.json of each),
    as a phrase."""
    commits, loads = set(), []
    for f in folders:
        try:
            r = json.loads((Path(f) / "validation-run.json").read_text())
        except (OSError, json.JSONDecodeError):
            continue
        commits.add(r.get("commit") or "unknown")
        loads += [x for x in (r.get("load_at_start"), r.get("load_at_end")) if x is not None]
    if not commits:
        return ""
    text = "commit " + ", ".join(sorted(commits))
    if loads:
        text += f"; machine load {min(loads):.1f}-{max(loads):.1f} on 2 cores"
    return text


def failure_lines(summary_by_run):
    """The failure's measurements of each run that reports them."""
    keys = FAILURE_KEYS
    rows = []
    for run_name, s in sorted(summary_by_run.items()):
        if s.get("advance_of_failure_m") is None:
            continue
        cells = []
        for k, _ in keys:
            v = s
            for part in k.split("."):
                v = v.get(part) if isinstance(v, dict) else None
            cells.append("-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v)))
        shown = run_name
        if s.get("status") != "completed":
            # A run that did not complete says so where its numbers are read.
            shown += f" (**{s.get('status')}** at t = {s.get('sim_time_s', 0):.1f} s)"
        rows.append(f"| {shown} | " + " | ".join(cells) + " |")
    if not rows:
        return []
    return failure_header() + rows


FAILURE_KEYS = [
    ("advance_of_failure_m", "B [m]"),
    ("failure_onset_s", "onset [s]"),
    ("failure_stopped_s", "stopped [s]"),
    ("failure_depth_m", "depth [m]"),
    ("failed_area_m2", "failed area [m2/m]"),
    ("toe_advance_m", "toe advance [m]"),
    ("coupling.solid_fallbacks", "lagged answers"),
    ("coupling.solid_halved_steps", "halved solid steps"),
    ("coupling.solid_substeps", "solid sub-steps"),
    ("wall_time_s", "wall [s]"),
]


def failure_header():
    keys = FAILURE_KEYS
    head = "| run | " + " | ".join(h for _, h in keys) + " |"
    return [head, "|---" * (len(keys) + 1) + "|"]


# The cross-section area of each case's dam [m2/m] (docs/CASES.md): with the triangles, the
# solid mesh's spacing, the resolution with which B is measured.
DAM_AREA_M2 = {"a1": 1.9, "a2_1": 1.9, "b2a_1": 1.05}
# The six coupled cases whose B(t) is drawn together.
COUPLED = ["a2_1", "a2_2", "a2_3", "b2a_1", "b2a_2", "b2a_3"]
COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]


def mesh_step(case, triangles):
    """The spacing of an equilateral mesh of `triangles` over the dam [m]."""
    return (4 * DAM_AREA_M2[case] / (3 ** 0.5 * triangles)) ** 0.5


def verdict(case, short, values, runs):
    """The convergence verdict of a study: the two finest levels' B within 5 % or one mesh
    step, or not. runs = {value: summary}; `values` in the study's order, finest last."""
    bs = [(v, runs.get(v, {}).get("advance_of_failure_m")) for v in values]
    if any(b is None for _, b in bs):
        return "Verdict: not reached (a run gave no B: see its row)."
    listed = ", ".join(f"{b:.3f} m at {v}" for v, b in bs)
    if short == "threshold":
        spread = max(b for _, b in bs) - min(b for _, b in bs)
        return (f"Verdict: a measurement, not a discretisation: B = {listed}; it moves by "
                f"{spread:.3f} m across the thresholds.")
    (v1, b1), (v2, b2) = bs[-2], bs[-1]
    tri = MESH[case] * (2 if short == "mesh" and v1 == str(2 * MESH[case]) else 1)
    if short == "mesh":
        tri = int(v1)
    h = mesh_step(case, tri)
    diff = abs(b2 - b1)
    rel = diff / max(abs(b1), abs(b2)) if max(abs(b1), abs(b2)) > 0 else 0.0
    ok = rel <= 0.05 or diff <= h
    return (f"Verdict: {'converged' if ok else 'not converged'}: B = {listed}; the two finest "
            f"levels differ by {diff:.3f} m ({100 * rel:.1f} %; one mesh step of B's "
            f"measurement is {h:.3f} m).")


def old_sections(path):
    """{### heading: its lines} of an existing VALIDATION.md, to carry a section over when its
    runs are not on this machine."""
    out, key = {}, None
    try:
        text = Path(path).read_text().splitlines()
    except OSError:
        return out
    for line in text:
        if line.startswith("## ") or line.startswith("#### "):
            key = None
        elif line.startswith("### "):
            key = line[4:].strip()
            out[key] = []
        elif key is not None:
            out[key].append(line)
    return out


def deflated_png(src, dst):
    """Copy a PNG with its image data deflated at level 9 (the failure maps are written with
    stored blocks by older builds: 1.7 MB instead of about 0.1 MB)."""
    import struct
    import zlib
    data = Path(src).read_bytes()
    sig, pos, chunks, idat = data[:8], 8, [], b""
    while pos + 8 <= len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IDAT":
            idat += body
            if not any(k == b"IDAT" for k, _ in chunks):
                chunks.append((b"IDAT", None))
        else:
            chunks.append((kind, body))
    out = bytearray(sig)
    for kind, body in chunks:
        if kind == b"IDAT":
            body = zlib.compress(zlib.decompress(idat), 9)
        out += struct.pack(">I", len(body)) + kind + body
        out += struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)
    Path(dst).write_bytes(bytes(out))


def figures(root):
    """B(t) of the six coupled cases in one plot, and each one's last failure map, into
    docs/figures/; the lines that link them."""
    fig = REPO / "docs" / "figures"
    fig.mkdir(parents=True, exist_ok=True)
    curves, maps = [], []
    for k, case in enumerate(COUPLED):
        d = root / "defaults" / case
        if not run_ended(d) or not (d / "timeseries.csv").is_file():
            continue
        header, rows = series(d)
        if "advance_of_failure_m" not in header:
            continue
        i = header.index("advance_of_failure_m")
        curves.append((case, COLOURS[k], case.startswith("b"),
                       [(r[0], r[i]) for r in rows if r[i] == r[i]]))
        pngs = sorted((d / "plots").glob("failure_*.png"),
                      key=lambda p: float(p.stem.split("_")[1].rstrip("s")))
        if pngs:
            deflated_png(pngs[-1], fig / f"failure_{case}.png")
            maps.append(f"[{case}](figures/failure_{case}.png)")
    out = []
    if curves and svg_profiles(fig / "b_of_t.svg", curves,
                               "B(t) of the coupled cases with their defaults (B dams dashed)",
                               xlabel="t [s]", ylabel="advance of failure B [m]"):
        out += ["B(t) of the coupled cases: [docs/figures/b_of_t.svg](figures/b_of_t.svg).", ""]
    if maps:
        out += ["Each case's failure map at its end (what failed, over the water): " +
                ", ".join(maps) + ".", ""]
    return out


def write(root, output):
    old = old_sections(output)
    old_commit = None
    try:
        head = Path(output).read_text()[:2000]
        if "Commit " in head:
            old_commit = head.split("Commit ", 1)[1].split(",", 1)[0].strip()
    except OSError:
        pass
    lines = [
        "# Validation: what the laboratory cases give",
        "",
        "Made by `python3 tools/validation.py run` (the runs, hours on 2 cores) and",
        "`python3 tools/validation.py write` (this file, from the runs' outputs); never edited by",
        f"hand, on {machine()}. Each section names the command that made it and the commit",
        "and machine load of its runs; wall times depend on what else ran beside. A section",
        "whose runs were made by an earlier version and not yet repeated says so. The results",
        "of earlier versions are in `CHANGELOG.md`.",
        "",
    ]
    titles = {
        "defaults": "Every case with its defaults",
        "pfem": "The uncoupled discharges with the PFEM rockfill",
        "convergence": "Convergence of B",
        "formulation": "Drag exchange x yield slope",
        "laws": "The optional rockfill laws",
        "sensitivity": "A1's sensitivities (the source's Figs. 10-13)",
        "three_d": "The water in 3D",
    }
    current = None
    for group, name, sub, final, what, units in jobs():
        if group != current:
            lines += [f"## {titles[group]}", ""]
            if group == "defaults":
                # Figures not drawn again (their runs are not here) keep their old links.
                lines += figures(root) or old_figure_lines(output)
            if group == "laws":
                lines += ["The Barton-Kjaernsli envelope and mu(I) have no defaults: their "
                          "parameters for this rockfill cannot be cited, so these rows are a "
                          "sensitivity of B to illustrative values, not the model.", ""]
            current = group
        folder = root / sub
        shown = folder.relative_to(REPO) if folder.is_relative_to(REPO) else folder
        # The command a user types to make the section's runs (the tool itself assembles the
        # table from them with --from-existing).
        shown_cmd = [("--keep-completed" if a == "--from-existing" else a) for a in final]
        lines += [f"### {what}", "", "    " + command_line(shown_cmd, shown), ""]
        ended = [u for u in units if run_ended(root / u[1])]
        if not ended:
            if old.get(what) and any(l.strip() and not l.startswith("    orchestrator")
                                     and not l.startswith("Not run yet")
                                     and not l.startswith("Made by an earlier version")
                                     for l in old[what]):
                body = [l for l in old[what] if not l.startswith("    orchestrator")]
                if not any(l.startswith("Made by an earlier version") for l in body):
                    body = ["", "Made by an earlier version" +
                            (f" (commit {old_commit})" if old_commit else "") +
                            ", whose solid could fall back to lagged answers; not yet "
                            "repeated with the current defaults."] + body
                lines += [l for l in body if l is not None]
                while lines and lines[-1] == "":
                    lines.pop()
                lines.append("")
            else:
                lines += [f"Not run yet: `python3 tools/validation.py run --only {group}`.", ""]
            continue
        facts = unit_facts(root / u[1] for u in ended)
        # Rows of runs an earlier version made and this one has not repeated yet.
        ended_names = {str((root / u[1]).relative_to(folder)) for u in ended}
        old_rows = {k: v for k, v in carried_rows_of(old.get(what, [])).items()
                    if k not in ended_names and k in {str((root / u[1]).relative_to(folder))
                                                      for u in units}}
        old_facts = next((l.split(EARLIER, 1)[1].split(")", 1)[0] if EARLIER in l else
                          l.split("(", 1)[1].split(";", 1)[0].rstrip(")")
                          for l in old.get(what, []) if "commit " in l and "(" in l), None)
        if len(ended) < len(units):
            carried_note = (f"; the rows of {len(old_rows)} more are {EARLIER}"
                            f"{old_facts or 'its commit unknown'}), marked *earlier*"
                            if old_rows else "")
            lines += [f"Partly run: {len(ended)} of {len(units)} runs ended ({facts})"
                      f"{carried_note}; the others run with "
                      f"`python3 tools/validation.py run --only {group}`.", ""]
        elif facts:
            lines += [f"Runs: {facts}.", ""]
        if len(ended) == len(units):
            for table in sorted(list(folder.rglob("table.md")) + list(folder.rglob("study.md"))):
                lines += [table.read_text().rstrip(), ""]
        if group == "three_d":
            lines += [run_facts(folder) + ".", ""]
            continue
        if group == "sensitivity" and len(ended) == len(units):
            lines += sensitivity_lines(root, name.split(" ")[1], units)
            continue
        by_run = {str((root / u[1]).relative_to(folder)): json.loads(
            (root / u[1] / "summary.json").read_text()) for u in ended}
        fl = failure_lines(by_run)
        if old_rows:
            marked = [r.replace(f"| {k} |", f"| {k} *earlier* |", 1)
                      for k, r in sorted(old_rows.items())]
            fl = (fl or failure_header()) + marked
        if fl:
            lines += ["The failure of each run:", ""] + fl + [""]
        if group == "convergence" and len(ended) == len(units):
            case, short = name.split(" ")
            values = [u[0].split("=", 1)[1] for u in units]
            runs = {u[0].split("=", 1)[1]: by_run[str((root / u[1]).relative_to(folder))]
                    for u in units}
            if case in DAM_AREA_M2:
                lines += [verdict(case, short, values, runs), ""]
    three = three_d_lines(root)
    if three:
        lines += three
    else:
        lines += carried_three_d(output)
    tidy = []
    for line in lines:
        if line == "" and tidy and tidy[-1] == "":
            continue
        tidy.append(line)
    Path(output).write_text("\n".join(tidy).rstrip("\n") + "\n")
    print(f"validation: wrote {output}", file=sys.stderr)


def sensitivity_lines(root, short, units):
    """One profile plot of the steady bottom heads per value, and what the source found:
    heads rise at every sensor as the porosity falls; D50 above 5 cm barely matters."""
    profiles = {}
    for uname, usub, _, _, _ in units:
        v = uname.split("=", 1)[1]
        s = json.loads((root / usub / "summary.json").read_text())
        if s.get("status") != "completed":
            continue
        profiles[v] = {float(h["name"][1:]): h.get("head_mean_m", h.get("head_m"))
                       for h in s.get("sensors", []) if h["name"].startswith("x")}
    colours = COLOURS + ["#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]
    curves = [(f"{short} = {v}", colours[k % len(colours)], False,
               sorted((x, h) for x, h in p.items() if h is not None))
              for k, (v, p) in enumerate(profiles.items())]
    fig = REPO / "docs" / "figures" / f"a1_{short}.svg"
    out = []
    if svg_profiles(fig, curves, f"A1: steady bottom heads against {short}"):
        out += [f"Plotted: [docs/figures/a1_{short}.svg](figures/a1_{short}.svg).", ""]
    vals = sorted(profiles, key=float)
    xs = sorted(set.intersection(*(set(p) for p in profiles.values()))) if profiles else []
    if short == "porosity" and len(vals) > 1 and xs:
        # Upstream of the dam's exit every head should rise as n falls.
        falls = [(x, all((profiles[a][x] or 0) >= (profiles[b][x] or 0) - 1e-4
                         for a, b in zip(vals, vals[1:]))) for x in xs]
        bad = [x for x, ok in falls if not ok]
        out += ["The source found the heads rising uniformly as the porosity falls. Here: " +
                ("so at every sensor." if not bad else
                 "not at x = " + ", ".join(f"{x:.2f}" for x in bad) + " m.") +
                f" Largest rise from n = {vals[-1]} to {vals[0]}: "
                f"{max((profiles[vals[0]][x] or 0) - (profiles[vals[-1]][x] or 0) for x in xs):.4f} m.", ""]
    if short == "d50" and "0.05" in profiles and "0.08" in profiles and xs:
        d = max(abs((profiles["0.08"][x] or 0) - (profiles["0.05"][x] or 0)) for x in xs)
        d1 = max(abs((profiles[vals[1]][x] or 0) - (profiles[vals[0]][x] or 0)) for x in xs)
        out += [f"The source found D50 above 5 cm barely mattering. Here the steady heads at "
                f"5 and 8 cm differ by at most {d:.4f} m, against {d1:.4f} m between "
                f"{vals[0]} and {vals[1]} m.", ""]
    return out


def old_figure_lines(path):
    """The lines of an existing VALIDATION.md that link the figures of the defaults runs."""
    try:
        text = Path(path).read_text().splitlines()
    except OSError:
        return []
    out = []
    for line in text:
        if line.startswith("B(t) of the coupled cases") or line.startswith(
                "Each case's failure map"):
            out += [line, ""]
    return out


def carried_three_d(path):
    """The 2D-against-3D tables (#### sections after "The water in 3D") of an existing
    VALIDATION.md, when their runs are not on this machine."""
    try:
        text = Path(path).read_text().splitlines()
    except OSError:
        return []
    out, keep = [], False
    for line in text:
        if line.startswith("#### "):
            keep = True
        elif line.startswith("## ") or line.startswith("### "):
            keep = False
        if keep:
            out.append(line)
    return out + [""] if out else []


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["run", "write"])
    ap.add_argument("--root", default="runs/validation", type=Path)
    ap.add_argument("--only", nargs="*", default=[],
                    choices=["defaults", "pfem", "convergence", "formulation", "laws",
                             "sensitivity", "three_d"])
    ap.add_argument("--dry-run", action="store_true", help="print the commands only")
    ap.add_argument("--jobs", type=int, default=1,
                    help="runs side by side (2 on 2 cores halves the speed of each)")
    ap.add_argument("--retry-failed", action="store_true",
                    help="run again the runs that ended failed (default: a failure is a result)")
    ap.add_argument("--output", default=str(REPO / "docs" / "VALIDATION.md"))
    ap.add_argument("--orchestrator", type=Path, default=ORCH,
                    help="the orchestrator binary the runs use (default: the release build)")
    a = ap.parse_args()
    globals()["ORCH"] = a.orchestrator.resolve()
    globals()["OUTPUT"] = Path(a.output)
    # The commit the binary was built from: COMMIT beside a frozen copy, else the tree's.
    marker = ORCH.parent / "COMMIT"
    globals()["ORCH_COMMIT"] = (marker.read_text().strip() if marker.is_file() else commit())
    root = a.root if a.root.is_absolute() else REPO / a.root
    if a.action == "run":
        run(root, a.only, a.dry_run, a.jobs, a.retry_failed)
    else:
        restore_record(root)
        write(root, a.output)


if __name__ == "__main__":
    main()
