# Every injected device fault stops stimulation: SM2's StimulationError
# (electrode -2, emergency switch -1, module -3) and SM4's electrode error
# (the next Ll_Channel_Config answered 10). fes run exits 3 with the
# device's code and name in its message and in the log's device_status; no
# pulse after the fault; the stop goes out; the run ends within 2 s of the
# fault (plant time of its last row). And SIGINT: the stop, exit 130.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
source "$(dirname "$0")/device.bash"

cases=("sm2 electrode -2 electrode error" "sm2 emergency -1 emergency switch activated or not connected"
       "sm2 module -3 stimulation module error" "sm4 electrode 10 electrode error")
for c in "${cases[@]}"; do
  read -r proto kind status <<<"$c"
  name=f_${proto}_$kind
  step=1; [[ $proto == sm4 ]] && step=0.5
  session $proto $name 80@3000 --stim-fault "$kind@1000"
  [[ $run_rc -eq 3 ]] || fail "$name: fes run exit $run_rc, expected 3: $(cat $name.run.err)"
  grep -qF -- "${status%% *} (${status#* })" $name.run.err || fail "$name: message lacks '$status': $(cat $name.run.err)"
  last=$(tail -1 $name.run.csv)
  [[ $last == *",zero,,$status" ]] || fail "$name: last row '$last'"
  check_log $name.run.csv $step 500 || fail "$name: the run's log"
  [[ $(json_top $name.run.json end) == '"device"' ]] || fail "$name: end $(json_top $name.run.json end)"
  # no pulse fired after the fault (the one due at 1000 ms may go just before)
  awk -F, 'NR > 1 && $3 > 1021 { print "fired at " $3; bad = 1 } END { exit bad }' $name.pp.csv ||
    fail "$name: the device fired after the fault"
  pulses=$(awk -F, 'NR > 1 && $16 == "pulse"' $name.run.csv | wc -l)
  ((pulses >= 49 && pulses <= 52)) || fail "$name: $pulses pulses before the fault"
  stop_ms=$(tail -1 $name.run.csv | cut -d, -f12)
  awk -v s="$stop_ms" 'BEGIN { exit !(s < 3000) }' || fail "$name: stopped at $stop_ms ms, more than 2 s after the fault"
done
# SIGINT in the middle: the stop goes to the stimulator (acknowledged),
# fes run exits 130, the log's last row is the zero command, status signal.
for proto in sm2 sm4; do
  name=sig_$proto
  start_plant "${name}_plant" --model paper --token-file tok --rate 100 --stim-device $proto \
    --stim-link "$SCRATCH/$name.tty" --pulses $name.pp.csv
  start_bg ${name}_run "$FES" run --model paper --gains $G --period 20 --ref 80@5000 --connect "$ADDR" \
    --token-file tok "${wd[@]}" --stim "$proto:$SCRATCH/$name.tty" -o $name.run.csv --json $name.run.json
  pv=${name}_run_pid
  wait_grep "$SCRATCH/${name}_plant.err" "controller connected" 10
  sleep 1
  kill -INT "${!pv}"
  wait_pid "${!pv}" 10
  [[ $rc -eq 130 ]] || fail "$name: fes run exit $rc, expected 130: $(cat "$SCRATCH/${name}_run.err")"
  [[ $(tail -1 $name.run.csv) == *",zero,,signal" ]] || fail "$name: last row $(tail -1 $name.run.csv)"
  grep -q '"stop_acknowledged": true' $name.run.json || fail "$name: the stop was not acknowledged"
  pp=${name}_plant_pid
  wait_pid "${!pp}" 10
done
check_no_strays
finish
