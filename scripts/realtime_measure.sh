#!/usr/bin/env bash
# Measure the real-time loop's latency and jitter: N runs of the paper's 3 s
# staircase, fes plant and fes run on loopback at real speed, with the
# machine's load before and after each run. The figures of docs/realtime.md
# and the README come from this script's output.
#   scripts/realtime_measure.sh [BUILD_DIR] [RUNS] [extra options for both]
# e.g. scripts/realtime_measure.sh build 5 --realtime
set -euo pipefail
build=${1:-build}
runs=${2:-5}
shift $(( $# > 2 ? 2 : $# )) || true
extra=("$@")
fes=$build/fes
dir=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null; rm -rf "$dir"' EXIT
printf 'realtime-measure-%s\n' "$$" >"$dir/tok" && chmod 600 "$dir/tok"
echo "fes plant + fes run, paper staircase 80/130/180 N for 3 s, loopback, real speed ${extra[*]}"
echo "$(nproc) cores; $(uname -sr)"
for ((i = 1; i <= runs; i++)); do
  rm -f "$dir/ready"
  "$fes" plant --model paper --listen 127.0.0.1:0 --ready-file "$dir/ready" --token-file "$dir/tok" \
    --pulses "$dir/pp.csv" "${extra[@]}" 2>"$dir/plant.err" &
  for _ in $(seq 200); do [[ -s $dir/ready ]] && break; sleep 0.05; done
  before=$(cut -d' ' -f1-3 /proc/loadavg)
  "$fes" run --model paper --gains 0.0935,0.0012,0.1511 --period 20 --ref 80@1000,130@1000,180@1000 \
    --connect "$(cat "$dir/ready")" --token-file "$dir/tok" -o "$dir/run.csv" --json "$dir/run.json" \
    "${extra[@]}" 2>"$dir/run.err"
  wait
  after=$(cut -d' ' -f1-3 /proc/loadavg)
  late=$(grep -c ',late$' "$dir/pp.csv" || true)
  aged=$(awk -F, 'NR > 1 && $16 == "pulse" && $10 != 0' "$dir/run.csv" | wc -l)
  echo "run $i (load $before -> $after): $(grep -E '^fes run: [0-9]+ pulses; latency' "$dir/run.err" | sed 's/^fes run: //'); $late late commands, $aged pulses on an older sample"
done
