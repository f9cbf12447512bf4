# Clients of the view that never read cost the loop nothing: the same 3 s
# staircase against fes plant, alternately without a view and with a view
# and three /events clients that read nothing (receive buffers of 1 KiB),
# twice each; the late pulses (--json late_pulses) with the stuck clients
# stay within 2 of those without a view (the best of each pair: the
# machine's own stalls come and go), every session complete. A machine so
# busy that the two sessions without a view differ by more than 2 cannot
# tell a difference of 2: the test then says so and is skipped (77), the
# figures printed. Each run's
# latency and jitter are printed (scripts/view_measure.sh makes the table
# of docs/view.md the same way).
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
py=/usr/bin/python3
[[ -x $py ]] || py=python3
timing_checked || { echo "SKIP: late pulses under valgrind measure valgrind (the plain and sanitizer passes run this test)" >&2; exit 77; }
make_token tok
stuck=$SRCDIR/tests/tools/view_stuck.py

# session NAME [view]: one session; its late pulses in late_NAME
session() {
  local name=$1 mode=${2:-}
  start_plant plant --model paper --token-file tok
  local extra=()
  rm -f vf quit
  if [[ $mode == view ]]; then
    extra=(--view 127.0.0.1:0 --view-file vf)
    $py "$stuck" vf 3 quit >stuck.out 2>&1 &
    pids+=($!)
  fi
  start_bg run "$FES" run --model paper --gains $G --period 20 --ref $STAIR --token-file tok "${wd[@]}" \
    --connect "$ADDR" -o "$name.csv" --json "$name.json" "${extra[@]}"
  wait_pid "$run_pid" 20
  [[ $rc -eq 0 ]] || fail "$name: exit $rc: $(cat run.err)"
  touch quit
  wait_pid "$plant_pid" 5
  [[ $mode == view ]] && { grep -q "stuck: 3 clients" stuck.out || fail "$name: the stuck clients did not connect: $(cat stuck.out)"; }
  printf -v "late_$name" '%s' "$(json_top "$name.json" late_pulses)"
  echo "$name${mode:+ (view, 3 stuck clients)}: $(grep -E '^fes run: [0-9]+ pulses; latency' run.err | sed 's/^fes run: //'); late_pulses $(json_top "$name.json" late_pulses)"
}
session a1
session b1 view
session a2
session b2 view
touch quit
check_no_strays
if (( late_a1 - late_a2 > 2 || late_a2 - late_a1 > 2 )); then
  echo "SKIP: the machine is too busy to compare (late pulses without a view: $late_a1 and $late_a2; load $(cut -d' ' -f1-3 /proc/loadavg))" >&2
  ((failures)) && finish
  exit 77
fi
best_a=$(( late_a1 < late_a2 ? late_a1 : late_a2 ))
best_b=$(( late_b1 < late_b2 ? late_b1 : late_b2 ))
(( best_b <= best_a + 2 )) ||
  fail "late pulses with three stuck clients $late_b1, $late_b2; without a view $late_a1, $late_a2"
check_no_strays
finish
