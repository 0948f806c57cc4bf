#!/usr/bin/env bash
# The speed figures of the README for case A1 (rigid dam): bench_a1 at 2 cm (5 s simulated)
# and 1 cm (2 s simulated) with 1 and 2 rayon threads, median of REPEAT runs; the peak
# memory (VmHWM, printed by bench_a1; and the maximum resident set of GNU time when
# /usr/bin/time exists); with STEADY=1 also the wall time for A1 to reach a steady state
# at 2 cm (the case_a1 example, from still water at 0.6 m), once per thread count.
#
#   fluid-node/bench/a1_speed.sh                  # REPEAT=3
#   STEADY=1 REPEAT=5 fluid-node/bench/a1_speed.sh
set -euo pipefail

REPEAT=${REPEAT:-3}
STEADY=${STEADY:-0}
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/a1_speed.XXXXXX")

median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }

echo "building the examples (release) ..."
(cd "$root" && cargo build --quiet --release -p fluid-node --no-default-features --example bench_a1 --example case_a1)
bin="${CARGO_TARGET_DIR:-$root/target}/release/examples"
gnu_time=()
if [ -x /usr/bin/time ]; then gnu_time=(/usr/bin/time -f "maxrss_kb %M"); fi

printf '%-5s %7s %7s %9s %12s %10s %9s %9s %s\n' dx cells threads substeps cell-upd/s "ms/substep" VmHWM_MB maxRSS_MB "load average (after)"
for case in "0.02 5" "0.01 2"; do
  set -- $case
  dx=$1
  sim=$2
  for threads in 1 2; do
    rates=()
    for k in $(seq "$REPEAT"); do
      log="$work/a1_${dx}_t${threads}.$k.log"
      RAYON_NUM_THREADS=$threads "${gnu_time[@]}" "$bin/bench_a1" "$dx" "$sim" >"$log" 2>&1
    done
    first="$work/a1_${dx}_t${threads}.1.log"
    cells=$(sed -n 's/.* = \([0-9]*\) cells.*/\1/p' "$first")
    substeps=$(sed -n 's/.*, \([0-9]*\) sub-steps in.*/\1/p' "$first")
    rate=$(cat "$work"/a1_"${dx}"_t"${threads}".*.log | sed -n 's/.*: \([0-9.e+]*\) cell-updates\/s.*/\1/p' | median)
    ms=$(cat "$work"/a1_"${dx}"_t"${threads}".*.log | sed -n 's/.*, \([0-9.]*\) ms per sub-step.*/\1/p' | median)
    hwm=$(cat "$work"/a1_"${dx}"_t"${threads}".*.log | sed -n 's/.*peak memory \([0-9.]*\) MB.*/\1/p' | median)
    rss=$(cat "$work"/a1_"${dx}"_t"${threads}".*.log | awk '/^maxrss_kb/ {print $2 / 1024}' | median)
    printf '%-5s %7s %7s %9s %12s %10s %9s %9s %s\n' "$dx" "$cells" "$threads" "$substeps" "$rate" "$ms" "$hwm" "${rss:-n/a}" "$(uptime | sed 's/.*load average: //')"
  done
done
echo "(median of $REPEAT runs; logs in $work)"

if [ "$STEADY" = 1 ]; then
  for threads in 1 2; do
    log="$work/steady_t$threads.log"
    RAYON_NUM_THREADS=$threads "$bin/case_a1" 0.02 400 0.6 >"$log" 2>&1
    echo "A1 at 2 cm to steady, $threads thread(s): $(grep -E '^(steady|NOT steady)' "$log" | cut -d';' -f1); $(grep '^wall time' "$log"); load average $(uptime | sed 's/.*load average: //')"
  done
fi
