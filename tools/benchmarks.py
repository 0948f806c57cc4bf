#!/usr/bin/env python3
"""docs/BENCHMARKS.md from the project's benchmarks, never by hand.

    python3 tools/benchmarks.py run   [--root runs/benchmarks] [--only NAME ...] [--dry-run]
    python3 tools/benchmarks.py write [--root runs/benchmarks] [--output docs/BENCHMARKS.md]

`run` runs each benchmark whose output is not under ROOT yet (delete ROOT/NAME.txt to run it
again) and keeps what it printed; `write` makes the document from those outputs, each under
the command that printed it. Benchmarks share the machine with whatever else runs: run them
on a quiet machine, and read the load figure each output carries.
"""

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))
from validation import commit, machine  # noqa: E402

# Built once before the benchmarks, with the workspace's features (a `cargo run -p X` of one
# package would resolve features differently and build zenoh again).
BUILD = "cargo build --release --workspace --bins --examples"

# (name, what it measures, command)
BENCHES = [
    ("solid_step", "the solid's step at rest and failing (Case A, Case B bodies)",
     "target/release/examples/bench_step 30"),
    ("fluid_a1", "the fluid's speed on A1: cell-updates per second, the split of its time",
     "target/release/examples/bench_a1"),
    ("fluid_dambreak", "interFoam's damBreak tutorial run by the fluid (speed per cell-step)",
     "target/release/examples/bench_dambreak"),
    ("pressure", "the pressure solvers, Cholesky and multigrid, in 2D and 3D",
     "target/release/examples/bench_pressure"),
    ("mapper_transfer", "the mapper's transfers at the A2 sizes and at 100,000 cells",
     "cargo bench --workspace --bench transfer"),
    ("mapper_transfer3d", "the mapper's 3D porosity and load transfers at A1 size (4 cm cells)",
     "target/release/examples/transfer3d"),
    ("cbor", "the crate's CBOR reader against ciborium alone, on a coupled run's messages",
     "target/release/examples/bench_cbor"),
    ("bus", "the bus: small-call round trip, 8 MB set/get, loopback TCP, MCAP writing",
     "target/release/examples/bench_bus"),
    ("a2_1_end_to_end", "the default run end to end, and where its time went",
     "target/release/orchestrator run cases/a2_1.toml --out runs/benchmarks/a2_1 --quiet; "
     "target/release/orchestrator inspect runs/benchmarks/a2_1/run.mcap"),
]


def run(root, only, dry_run):
    root.mkdir(parents=True, exist_ok=True)
    print(f"benchmarks: {BUILD}", file=sys.stderr)
    if not dry_run and subprocess.run(BUILD, shell=True, cwd=REPO).returncode != 0:
        sys.exit("benchmarks: the build failed")
    for name, _, cmd in BENCHES:
        if only and name not in only:
            continue
        out = root / f"{name}.txt"
        if out.exists():
            print(f"benchmarks: {name}: done already ({out})", file=sys.stderr)
            continue
        print(f"benchmarks: {name}: {cmd}", file=sys.stderr)
        if dry_run:
            continue
        load = os.getloadavg()[0]
        t0 = time.time()
        p = subprocess.run(cmd, shell=True, cwd=REPO, capture_output=True, text=True)
        wall = time.time() - t0
        body = p.stdout
        if p.returncode != 0:
            body += f"\n(exit code {p.returncode})\n" + p.stderr[-4000:]
        header = (f"# load average at start {load:.2f}, wall {wall:.0f} s, "
                  f"commit {commit()}\n")
        out.write_text(header + body)


def write(root, output):
    lines = [
        "# Benchmarks: how fast",
        "",
        "Made by `python3 tools/benchmarks.py run` (the benchmarks) and",
        "`python3 tools/benchmarks.py write` (this file, from what they printed); never edited by",
        f"hand. Commit {commit()}, on {machine()}. Each section gives the command and what it",
        "printed, headed by the machine's load when it started.",
        "",
    ]
    for name, what, cmd in BENCHES:
        lines += [f"## {what}", "", "    " + cmd, ""]
        out = root / f"{name}.txt"
        if not out.exists():
            lines += ["Not run yet.", ""]
            continue
        lines += ["```text", out.read_text().rstrip(), "```", ""]
    Path(output).write_text("\n".join(lines))
    print(f"benchmarks: wrote {output}", file=sys.stderr)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["run", "write"])
    ap.add_argument("--root", default="runs/benchmarks", type=Path)
    ap.add_argument("--only", nargs="*", default=[], choices=[b[0] for b in BENCHES])
    ap.add_argument("--dry-run", action="store_true", help="print the commands only")
    ap.add_argument("--output", default=str(REPO / "docs" / "BENCHMARKS.md"))
    a = ap.parse_args()
    root = a.root if a.root.is_absolute() else REPO / a.root
    if a.action == "run":
        run(root, a.only, a.dry_run)
    else:
        write(root, a.output)


if __name__ == "__main__":
    main()
