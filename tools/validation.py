#!/usr/bin/env python3
"""docs/VALIDATION.md from runs of the laboratory cases, never by hand.

    python3 tools/validation.py run   [--root runs/validation] [--only GROUP ...] [--dry-run]
    python3 tools/validation.py write [--root runs/validation] [--output docs/VALIDATION.md]

`run` runs every job of the groups below whose outputs are not there yet (so an interrupted
validation continues where it stopped: delete a job's folder to run it again), with the
release orchestrator (`cargo build --release --workspace --bins` first). `write` makes the
document from what is under ROOT; a job not run is listed as such, never filled in.

Groups:
  defaults     every case file with its defaults (`orchestrator table`)
  pfem         the uncoupled cases (A1, B1a-c) with the PFEM rockfill
  convergence  B of A2.1 and B2a.1 (and A1 with the PFEM rockfill) against m, the solid mesh,
               the coupling step and the failure threshold (`orchestrator study`)
  formulation  (drag exchange) x (yield slope) for A2.1-A2.3 and B2a.1-B2a.3
  laws         A2.1 and B2a.1 with the optional rockfill laws (Barton-Kjaernsli, mu(I), both),
               illustrative parameters (solid-node README, "The optional laws")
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
# The orchestrator the runs use (`--orchestrator`): by default the release build; a copy of
# it keeps a long validation on one program while the tree is rebuilt.
ORCH = REPO / "target" / "release" / "orchestrator"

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


def table_job(group, name, sub, cases, sets, what, order=None):
    """A table: one unit per case (each into ROOT/<sub>/<case>/, in `order`), then the table
    of all."""
    extra = [a for x in sets for a in ("--set", x)]
    files = [f"cases/{c}.toml" for c in cases]
    units = [(c, f"{sub}/{c}", ["table", f"cases/{c}.toml", "--out", "{dir}", "--quiet",
                                "--keep-completed"] + extra, c, None) for c in order or cases]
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
                                 sets, f"{case} with {what}"))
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


def run_ended(folder):
    """A run has ended when it wrote a summary, completed or failed (a failed run is a result
    to report, not to run again unless asked: `run --retry-failed`)."""
    try:
        return json.loads((Path(folder) / "summary.json").read_text()).get("status") is not None
    except (OSError, json.JSONDecodeError):
        return False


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


def run(root, only, dry_run, n_jobs, retry_failed):
    """Every unit not ended yet, up to n_jobs side by side; each job's table once all its
    units have ended. A unit equal to a defaults run is a copy of it."""
    if not ORCH.is_file():
        sys.exit(f"{ORCH} is missing: cargo build --release --workspace --bins")
    selected = [j for j in jobs() if not only or j[0] in only]
    pending = []
    for group, name, sub, final, what, units in selected:
        for uname, usub, uargs, case, same in units:
            folder = root / usub
            if run_done(folder) or (run_ended(folder) and not retry_failed):
                continue
            pending.append((group, name, uname, folder, uargs, case, same, root / sub))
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
            "exit_code": p.returncode, "wall_s": time.time() - t0,
            "load_at_start": load0, "load_at_end": loadavg()}) + "\n")
        print(f"validation: {group} {name} {uname}: ended (exit {p.returncode}) after "
              f"{hours(time.time() - t0)}; about {hours(eta())} left", file=sys.stderr)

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
                continue
            print(f"validation: {group} {name} {uname}: {command_line(uargs, out_root)} "
                  f"(about {hours(eta())} left)", file=sys.stderr)
            if dry_run:
                continue
            out_root.mkdir(parents=True, exist_ok=True)
            p = subprocess.Popen(argv_of(uargs, out_root), cwd=REPO)
            running.append((p, u, time.time(), loadavg()))
        if not running:
            break
        time.sleep(5)
        for r in list(running):
            if r[0].poll() is not None:
                running.remove(r)
                finish(*r)
    # Each job's table once every unit of it has ended (failed units give failed rows).
    for group, name, sub, final, what, units in selected:
        if dry_run or not all(run_ended(root / u[1]) for u in units):
            continue
        if sub.startswith("three_d/"):
            continue
        subprocess.run(argv_of(final, root / sub), cwd=REPO,
                       stdout=subprocess.DEVNULL)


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


def failure_lines(summary_by_run):
    """The failure's measurements of each run that reports them."""
    keys = [
        ("advance_of_failure_m", "B [m]"),
        ("failure_onset_s", "onset [s]"),
        ("failure_stopped_s", "stopped [s]"),
        ("failure_depth_m", "depth [m]"),
        ("failed_area_m2", "failed area [m2/m]"),
        ("toe_advance_m", "toe advance [m]"),
        ("coupling.solid_fallbacks", "solid fallbacks"),
        ("coupling.solid_halved_steps", "halved solid steps"),
        ("wall_time_s", "wall [s]"),
    ]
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
        rows.append(f"| {run_name} | " + " | ".join(cells) + " |")
    if not rows:
        return []
    head = "| run | " + " | ".join(h for _, h in keys) + " |"
    return [head, "|---" * (len(keys) + 1) + "|"] + rows


def write(root, output):
    lines = [
        "# Validation: what the laboratory cases give",
        "",
        "Made by `python3 tools/validation.py run` (the runs, hours on 2 cores) and",
        "`python3 tools/validation.py write` (this file, from the runs' outputs); never edited by",
        f"hand. Commit {commit()}, on {machine()}. Each section names the command that made",
        "it; a job not yet run is listed as such. Wall times depend on what else ran beside.",
        "The results of earlier versions are in `CHANGELOG.md`.",
        "",
    ]
    titles = {
        "defaults": "Every case with its defaults",
        "pfem": "The uncoupled discharges with the PFEM rockfill",
        "convergence": "Convergence of B",
        "formulation": "Drag exchange x yield slope",
        "laws": "The optional rockfill laws",
        "three_d": "The water in 3D",
    }
    current = None
    for group, name, sub, args, what in jobs():
        if group != current:
            lines += [f"## {titles[group]}", ""]
            current = group
        folder = root / sub
        shown = folder.relative_to(REPO) if folder.is_relative_to(REPO) else folder
        lines += [f"### {what}", "", "    " + command_line(args, shown), ""]
        if not done(folder):
            lines += ["Not run yet.", ""]
            continue
        for table in sorted(list(folder.rglob("table.md")) + list(folder.rglob("study.md"))):
            lines += [table.read_text().rstrip(), ""]
        if group == "three_d":
            lines += [run_facts(folder) + ".", ""]
            continue
        fl = failure_lines(summaries(folder))
        if fl:
            lines += ["The failure of each run:", ""] + fl + [""]
    lines += three_d_lines(root)
    Path(output).write_text("\n".join(lines))
    print(f"validation: wrote {output}", file=sys.stderr)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["run", "write"])
    ap.add_argument("--root", default="runs/validation", type=Path)
    ap.add_argument("--only", nargs="*", default=[],
                    choices=["defaults", "pfem", "convergence", "formulation", "laws",
                             "three_d"])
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
    root = a.root if a.root.is_absolute() else REPO / a.root
    if a.action == "run":
        run(root, a.only, a.dry_run, a.jobs, a.retry_failed)
    else:
        write(root, a.output)


if __name__ == "__main__":
    main()
