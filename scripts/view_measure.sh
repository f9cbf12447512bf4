#!/usr/bin/env bash
# The live view's cost to the loop: RUNS rounds of the paper's 3 s staircase
# (fes plant and fes run on loopback at real speed, as realtime_measure.sh),
# each round three sessions in turn: no view; --view with nobody watching
# but one /events reader (curl); --view with three /events clients that
# never read (tests/tools/view_stuck.py). Prints each session's timing line
# and, per setting, the medians over the rounds. docs/view.md's table comes
# from this script's output.
#   scripts/view_measure.sh [BUILD_DIR] [RUNS]
set -euo pipefail
build=${1:-build}
runs=${2:-5}
fes=$build/fes
src=$(cd "$(dirname "$0")/.." && pwd)
py=/usr/bin/python3
[[ -x $py ]] || py=python3
dir=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null; rm -rf "$dir"' EXIT
printf 'view-measure-%s\n' "$$" >"$dir/tok" && chmod 600 "$dir/tok"
echo "fes plant + fes run, paper staircase 80/130/180 N for 3 s, loopback, real speed"
echo "$(nproc) cores; $(uname -sr); load $(cut -d' ' -f1-3 /proc/loadavg)"
declare -A lat jit late
for ((i = 1; i <= runs; i++)); do
  for mode in none view stuck; do
    rm -f "$dir/ready" "$dir/vf" "$dir/quit"
    "$fes" plant --model paper --listen 127.0.0.1:0 --ready-file "$dir/ready" --token-file "$dir/tok" \
      2>"$dir/plant.err" &
    for _ in $(seq 200); do [[ -s $dir/ready ]] && break; sleep 0.05; done
    extra=()
    if [[ $mode != none ]]; then
      extra=(--view 127.0.0.1:0 --view-file "$dir/vf")
      if [[ $mode == stuck ]]; then
        $py "$src/tests/tools/view_stuck.py" "$dir/vf" 3 "$dir/quit" >/dev/null 2>&1 &
      else
        (for _ in $(seq 200); do [[ -s $dir/vf ]] && break; sleep 0.02; done
         curl -sN --max-time 10 "$(sed 's|/?|/events?|' "$dir/vf")" >/dev/null) &
      fi
    fi
    "$fes" run --model paper --gains 0.0935,0.0012,0.1511 --period 20 --ref 80@1000,130@1000,180@1000 \
      --connect "$(cat "$dir/ready")" --token-file "$dir/tok" -o "$dir/run.csv" --json "$dir/run.json" \
      "${extra[@]}" 2>"$dir/run.err" || true
    touch "$dir/quit"
    wait
    line=$(grep -E '^fes run: [0-9]+ pulses; latency' "$dir/run.err" | sed 's/^fes run: //')
    l=$(sed -n 's/^  "late_pulses": \([0-9]*\).*/\1/p' "$dir/run.json")
    echo "round $i, $mode: $line; late_pulses $l"
    lat[$mode]+="$(sed -n 's/.*latency p50 \([0-9]*\) us.*/\1/p' <<<"$line") "
    jit[$mode]+="$(sed -n 's/.*jitter p50 [0-9]* us, p90 [0-9]* us, p99 \([0-9]*\) us.*/\1/p' <<<"$line") "
    late[$mode]+="$l "
  done
done
median() { tr ' ' '\n' | grep . | sort -n | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
echo "medians over $runs rounds (latency p50 us, jitter p99 us, late pulses):"
for mode in none view stuck; do
  echo "  $mode: $(median <<<"${lat[$mode]}") / $(median <<<"${jit[$mode]}") / $(median <<<"${late[$mode]}")   (per round: latency ${lat[$mode]}| jitter ${jit[$mode]}| late ${late[$mode]})"
done
