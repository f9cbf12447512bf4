# Losing a peer, and signals, in real time: stimulation stops within one
# pulse period and the stopped side exits non-zero.
#  - SIGKILL the plant mid-run: the run's last nonzero command is within one
#    period (20 ms) of the kill, a zero-current command follows, exit 3;
#  - SIGTERM / SIGINT the run: a zero command and `stop signal` reach the
#    plant (which then exits 0), the run exits 143 / 130 and still logs;
#  - SIGTERM the plant: it says `stop signal`, the run stops safely (3);
#  - SIGINT a plant that waits for a controller: exits 130, writes nothing.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok
now_ms() { local us=${EPOCHREALTIME/./}; echo $((us / 1000)); }
run_cmd=("$FES" run --model paper --gains $G --period 20 --ref $STAIR --token-file tok "${wd[@]}")

# --- SIGKILL the plant ---
start_plant plant --model paper --token-file tok --pulses pp.csv
start_bg run "${run_cmd[@]}" --connect "$ADDR" -o run.csv --json run.json
wait_grep "$SCRATCH/plant.err" "controller connected"
sleep 1.2
kill_ms=$(now_ms)
kill -KILL "$plant_pid"
wait_pid "$run_pid" 10
[[ $rc -eq 3 ]] || fail "run after SIGKILL of the plant: exit $rc: $(cat run.err)"
grep -q "plant lost: " run.err || fail "no 'plant lost' message: $(cat run.err)"
grep -q '^fes run: stopped after [0-9]* pulses' run.err || fail "no stop message: $(cat run.err)"
n=$(awk -F, 'NR > 1 && $16 == "pulse"' run.csv | wc -l)
(( n >= 30 && n < 150 )) || fail "$n pulses before the kill at 1.2 s"
last_nz=$(awk -F, 'NR > 1 && $16 == "pulse" && $6 > 0 {t = $15} END {print t}' run.csv)
awk -v a="$last_nz" -v k="$kill_ms" 'BEGIN {exit !(a <= k + 20)}' ||
  fail "last nonzero command at $last_nz ms, the kill at $kill_ms ms: more than one period later"
awk -v a="$last_nz" -v k="$kill_ms" 'BEGIN {exit !(a >= k - 1000)}' ||
  fail "last nonzero command at $last_nz ms is long before the kill at $kill_ms: not mid-run"
tail -1 run.csv | awk -F, -v a="$last_nz" '{exit !($16 == "zero" && $6 == 0 && $5 == 0 && $15 >= a)}' ||
  fail "the log does not end with a zero command after the last pulse: $(tail -2 run.csv)"
[[ $(awk -F, 'NR > 1 && $16 == "zero"' run.csv | wc -l) -eq 1 ]] || fail "not one zero command"
grep -q '"kind": "plant_lost"' run.json || fail "run.json: fault kind"
echo "kill at $kill_ms ms; last nonzero command at $last_nz ms; zero command at $(tail -1 run.csv | cut -d, -f15) ms"
# A process killed by SIGKILL cannot remove its unfinished outputs.
rm -f pp.csv.tmp.*

# --- SIGTERM and SIGINT the controller ---
for sig in TERM INT; do
  want=$([[ $sig == TERM ]] && echo 143 || echo 130)
  start_plant plant --model paper --token-file tok --pulses pp.csv -o trace.csv --json plant.json
  start_bg run "${run_cmd[@]}" --connect "$ADDR" -o run.csv --json run.json
  wait_grep "$SCRATCH/plant.err" "controller connected"
  sleep 0.6
  kill -"$sig" "$run_pid"
  wait_pid "$run_pid" 10
  [[ $rc -eq $want ]] || fail "run after SIG$sig: exit $rc, expected $want: $(cat run.err)"
  grep -q "signal $((want - 128))" run.err || fail "SIG$sig: message: $(cat run.err)"
  tail -1 run.csv | awk -F, '{exit !($16 == "zero" && $6 == 0)}' || fail "SIG$sig: no zero command last in the log"
  wait_pid "$plant_pid" 10
  [[ $rc -eq 0 ]] || fail "plant after the run's SIG$sig: exit $rc: $(cat plant.err)"
  grep -q "stopped by the controller (signal)" plant.err || fail "plant: $(cat plant.err)"
  # the plant got the zero command last and applied every pulse before it,
  # but for the timing's share, both safe and documented: the one pulse in
  # flight at the signal, cancelled when the zero command reaches the plant
  # before that pulse's time, and any pulse a stalled machine delivered
  # later than --late-max, dropped (seen once: 51 ms late at 220 ms)
  tail -1 pp.csv | awk -F, '{exit !($9 == "zero" && $4 == 0 && $6 == 0)}' || fail "SIG$sig: plant's last command: $(tail -1 pp.csv)"
  cancelled=$(awk -F, 'NR > 1 && $9 == "cancelled"' pp.csv | wc -l)
  dropped=$(awk -F, 'NR > 1 && $9 == "dropped"' pp.csv | wc -l)
  [[ $(awk -F, 'NR > 1 && $9 != "on_time" && $9 != "late" && $9 != "zero" && $9 != "cancelled" && $9 != "dropped"' pp.csv | wc -l) -eq 0 && $cancelled -le 1 ]] ||
    fail "SIG$sig: commands not applied: $(grep -v -e on_time -e late pp.csv)"
  sent=$(awk -F, 'NR > 1 && $16 == "pulse"' run.csv | wc -l)
  [[ $((sent - cancelled - dropped)) -eq $(json_top plant.json pulses_applied) ]] ||
    fail "SIG$sig: the plant applied $(json_top plant.json pulses_applied) pulses, the run sent $sent ($cancelled cancelled, $dropped dropped)"
  check_physics trace.csv pp.csv paper
done

# --- SIGTERM the plant ---
start_plant plant --model paper --token-file tok
start_bg run "${run_cmd[@]}" --connect "$ADDR" -o run.csv
wait_grep "$SCRATCH/plant.err" "controller connected"
sleep 0.5
kill -TERM "$plant_pid"
wait_pid "$run_pid" 10
[[ $rc -eq 3 ]] || fail "run after SIGTERM of the plant: exit $rc: $(cat run.err)"
grep -q "the plant stopped the session (signal)" run.err || fail "run: $(cat run.err)"
tail -1 run.csv | awk -F, '{exit !($16 == "zero")}' || fail "no zero command after the plant's stop"
wait_pid "$plant_pid" 10
[[ $rc -eq 143 ]] || fail "plant after SIGTERM: exit $rc"

# --- SIGINT a plant waiting for a controller: nothing written ---
start_plant idle --model paper --token-file tok -o idle.csv --pulses idle_p.csv --json idle.json
kill -INT "$idle_pid"
wait_pid "$idle_pid" 5
[[ $rc -eq 130 ]] || fail "idle plant after SIGINT: exit $rc: $(cat idle.err)"
no_file idle.csv
no_file idle_p.csv
no_file idle.json

check_no_strays
finish
