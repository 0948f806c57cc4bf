#!/usr/bin/env bash
# Speed of fluid-node against OpenFOAM's interFoam on interFoam's 2D damBreak tutorial
# (multiphase/interFoam/laminar/damBreak/damBreak), side by side on this machine, one core
# each, and one table: cells, time steps, wall and CPU time, time per cell-step and per
# simulated second.
#
#   fluid-node/bench/interfoam_compare.sh            # refinements 1 2 4, 3 runs each
#   REFINES="1 2" REPEAT=5 fluid-node/bench/interfoam_compare.sh
#   OF_REPEAT=1 ...                                   # interFoam runs per case (default REPEAT)
#   END_TIME=1 ...                                    # simulated seconds (tutorial: 1; a multiple of 0.05)
#
# Refinement r multiplies the tutorial's cell counts by r in each direction (interFoam:
# 2,268 r^2 cells; fluid-node: its uniform 48 r x 48 r grid, within 1.6%). interFoam keeps
# every other tutorial setting (maxCo 1, PIMPLE with 3 pressure correctors, PCG/DIC,
# ascii output every 0.05 s); it is run from a copy in a temporary directory. Both run
# pinned to CPU 0 (taskset, when present), fluid-node with RAYON_NUM_THREADS=1 FAER_SEQ=1.
# Times are of the whole process (bash `time`: wall = real, CPU = user + sys); the figure
# reported is the median over the runs. On a shared machine the wall time depends on the
# load (printed); the CPU time much less.
#
# Without OpenFOAM the interFoam rows are skipped with a message. On Debian/Ubuntu:
#   apt-get install openfoam      # (Debian 12: v1912; the tutorials are in openfoam-examples)
set -euo pipefail

REFINES=${REFINES:-"1 2 4"}
REPEAT=${REPEAT:-3}
OF_REPEAT=${OF_REPEAT:-$REPEAT}
END_TIME=${END_TIME:-1}
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/interfoam_compare.XXXXXX")
pin=()
if command -v taskset >/dev/null; then pin=(taskset -c 0); fi

median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }

# Run "$@" with stdout to $log; append "real cpu" to $times.
timed() {
  local log=$1 times=$2
  shift 2
  local TIMEFORMAT='%R %U %S'
  { time "$@" >"$log" 2>"$log.err"; } 2>"$log.time"
  awk '{printf "%s %.3f\n", $1, $2 + $3}' "$log.time" >>"$times"
}

echo "load average before: $(uptime | sed 's/.*load average: //')"
echo "building the fluid-node example (release) ..."
(cd "$root" && cargo build --quiet --release -p fluid-node --no-default-features --example bench_dambreak)
bench="${CARGO_TARGET_DIR:-$root/target}/release/examples/bench_dambreak"

declare -A ours_row foam_row ratio_row ours_step ours_sim ours_cpu_step

for r in $REFINES; do
  times="$work/fluid_r$r.times"
  : >"$times"
  for k in $(seq "$REPEAT"); do
    RAYON_NUM_THREADS=1 FAER_SEQ=1 timed "$work/fluid_r$r.$k.log" "$times" "${pin[@]}" "$bench" "$r" "$END_TIME"
  done
  res=$(grep '^RESULT' "$work/fluid_r$r.1.log")
  cells=$(sed 's/.*cells=\([0-9]*\).*/\1/' <<<"$res")
  steps=$(sed 's/.*substeps=\([0-9]*\).*/\1/' <<<"$res")
  wall=$(cut -d' ' -f1 "$times" | median)
  cpu=$(cut -d' ' -f2 "$times" | median)
  ours_step[$r]=$(awk -v w="$wall" -v c="$cells" -v s="$steps" 'BEGIN {print 1e6 * w / (c * s)}')
  ours_cpu_step[$r]=$(awk -v u="$cpu" -v c="$cells" -v s="$steps" 'BEGIN {print 1e6 * u / (c * s)}')
  ours_sim[$r]=$(awk -v w="$wall" -v e="$END_TIME" 'BEGIN {print w / e}')
  ours_row[$r]=$(awk -v r="$r" -v c="$cells" -v s="$steps" -v w="$wall" -v u="$cpu" -v e="$END_TIME" -v n="$REPEAT" \
    'BEGIN {printf "%-11s %3d %7d %6d %9.2e %9.3f %9.3f %9.3f %9.3f %9.3f %4d", "fluid-node", r, c, s, e / s, w, u, 1e6 * w / (c * s), 1e6 * u / (c * s), w / e, n}')
done

foam_ok=1
if [ -z "${WM_PROJECT_DIR:-}" ]; then
  for rc in /usr/share/openfoam/etc/bashrc /usr/lib/openfoam/openfoam*/etc/bashrc /opt/openfoam*/etc/bashrc; do
    if [ -f "$rc" ]; then
      set +eu
      # shellcheck disable=SC1090
      source "$rc" >/dev/null 2>&1
      set -eu
      break
    fi
  done
fi
tutorial=""
for d in "${FOAM_TUTORIALS:-/nonexistent}" /usr/share/doc/openfoam-examples/examples "${WM_PROJECT_DIR:-/nonexistent}/tutorials"; do
  if [ -d "$d/multiphase/interFoam/laminar/damBreak/damBreak" ]; then
    tutorial="$d/multiphase/interFoam/laminar/damBreak/damBreak"
    break
  fi
done
if ! command -v interFoam >/dev/null || [ -z "$tutorial" ]; then
  foam_ok=0
  echo "OpenFOAM (interFoam and its damBreak tutorial) not found: interFoam rows skipped."
  echo "  Install it with: apt-get install openfoam   (Debian/Ubuntu; tutorials in openfoam-examples)"
  echo "  or source an OpenFOAM etc/bashrc before running this script."
fi

if [ "$foam_ok" = 1 ]; then
  echo "interFoam: $(command -v interFoam), tutorial $tutorial"
  for r in $REFINES; do
    case_dir="$work/damBreak_r$r"
    cp -r "$tutorial" "$case_dir"
    perl -pi -e 's/^(\s*hex \([^)]*\)) \((\d+) (\d+) 1\)/sprintf("%s (%d %d 1)", $1, $2*'"$r"', $3*'"$r"')/e' "$case_dir/system/blockMeshDict"
    perl -pi -e 's/^endTime\s+[^;]*;/endTime         '"$END_TIME"';/' "$case_dir/system/controlDict"
    (cd "$case_dir" && blockMesh >log.blockMesh 2>&1 && cp 0/alpha.water.orig 0/alpha.water && setFields >log.setFields 2>&1) || {
      echo "blockMesh/setFields failed in $case_dir"
      exit 1
    }
    cells=$(awk '/nCells:/ {print $2}' "$case_dir/log.blockMesh")
    times="$work/foam_r$r.times"
    : >"$times"
    for k in $(seq "$OF_REPEAT"); do
      # Each run starts from the initial fields (remove the time directories written).
      find "$case_dir" -maxdepth 1 -regextype posix-extended -regex '.*/[0-9.e-]+' ! -name 0 -exec rm -rf {} +
      (cd "$case_dir" && timed "$work/foam_r$r.$k.log" "$times" "${pin[@]}" interFoam)
    done
    steps=$(grep -c '^Time = ' "$work/foam_r$r.1.log")
    wall=$(cut -d' ' -f1 "$times" | median)
    cpu=$(cut -d' ' -f2 "$times" | median)
    step=$(awk -v w="$wall" -v c="$cells" -v s="$steps" 'BEGIN {print 1e6 * w / (c * s)}')
    # interFoam's own ExecutionTime (CPU) from the end of the first step to the end: the
    # time loop without start-up, median over the runs.
    loop=$(for k in $(seq "$OF_REPEAT"); do
      awk -v c="$cells" '/^ExecutionTime/ {n++; if (n == 1) a = $3; b = $3} END {print 1e6 * (b - a) / (c * (n - 1))}' "$work/foam_r$r.$k.log"
    done | median)
    foam_row[$r]=$(awk -v r="$r" -v c="$cells" -v s="$steps" -v w="$wall" -v u="$cpu" -v e="$END_TIME" -v n="$OF_REPEAT" \
      'BEGIN {printf "%-11s %3d %7d %6d %9.2e %9.3f %9.3f %9.3f %9.3f %9.3f %4d", "interFoam", r, c, s, e / s, w, u, 1e6 * w / (c * s), 1e6 * u / (c * s), w / e, n}')
    ratio_row[$r]=$(awk -v r="$r" -v a="$step" -v b="${ours_step[$r]}" -v w="$wall" -v e="$END_TIME" -v o="${ours_sim[$r]}" -v l="$loop" -v oc="${ours_cpu_step[$r]}" \
      'BEGIN {printf "%-11s %3d   interFoam / fluid-node: wall per cell-step %.1f x, wall per simulated second %.1f x;\n%-15s interFoam time-loop CPU (its ExecutionTime) %.3f us per cell-step = %.1f x fluid-node CPU", "ratio", r, a / b, (w / e) / o, "", l, l / oc}')
  done
fi

echo "load average after: $(uptime | sed 's/.*load average: //')"
echo
echo "damBreak, ${END_TIME} s simulated, one core each; median of the runs; logs in $work"
printf '%-11s %3s %7s %6s %9s %9s %9s %9s %9s %9s %4s\n' code ref cells steps "mean dt" "wall s" "CPU s" "us/c-s" "CPU us/cs" "wall/sim" runs
for r in $REFINES; do
  echo "${ours_row[$r]}"
  if [ "$foam_ok" = 1 ]; then
    echo "${foam_row[$r]}"
    echo "${ratio_row[$r]}"
  fi
done
echo "(us/c-s: wall microseconds per cell-step; wall/sim: wall seconds per simulated second;"
echo " fluid-node steps are its sub-steps (cfl 0.4 on pore speed + sqrt(g dx)), interFoam's its time steps (maxCo 1))"

# The same flow? The front on the bottom and the column at the left wall before the water
# reaches the obstacle, both codes (needs python3 for interFoam's fields).
if [ "$foam_ok" = 1 ] && command -v python3 >/dev/null; then
  for r in $REFINES; do
    echo
    echo "refinement $r, fluid-node:"
    grep '^t = ' "$work/fluid_r$r.1.log" || true
    echo "refinement $r, interFoam:"
    (cd "$work/damBreak_r$r" && postProcess -func writeCellCentres -time 0 >log.cellCentres 2>&1) &&
      python3 "$here/interfoam_shape.py" "$work/damBreak_r$r" || echo "  (cell centres or fields not available)"
  done
fi
