# The watchdog: stimulation goes to zero at once, and fes run exits 3, when
# no fresh force sample came for --watchdog ms (a plant that hangs: SIGSTOP;
# a plant that never sends one), or when the newest sample a pulse would use
# is older than that (a plant whose clock runs slow). Until then, and only
# until then, pulses go on from the last sample.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok
TOKEN=$(cat tok)
now_ms() { local us=${EPOCHREALTIME/./}; echo $((us / 1000)); }

# --- the plant hangs ---
start_plant plant --model paper --token-file tok
start_bg run "$FES" run --model paper --gains $G --period 20 --ref $STAIR --connect "$ADDR" \
  --token-file tok --watchdog 100 -o run.csv --json run.json
wait_grep "$SCRATCH/plant.err" "controller connected"
sleep 0.8
stop_ms=$(now_ms)
kill -STOP "$plant_pid"
wait_pid "$run_pid" 10
kill -CONT "$plant_pid"
[[ $rc -eq 3 ]] || fail "run with a hung plant: exit $rc: $(cat run.err)"
grep -Eq "watchdog: no fresh force sample for 1[0-9][0-9]\.[0-9] ms \(limit 100 ms\)" run.err || fail "message: $(cat run.err)"
grep -q '"kind": "watchdog"' run.json || fail "run.json: fault kind"
zero=$(tail -1 run.csv)
[[ $zero == *,zero, ]] || fail "the log does not end with a zero command: $zero"
zero_ms=$(cut -d, -f15 <<<"$zero")
# not before the watchdog's time (the last sample came at most a sample
# period before the stop), and soon after it (generous: a loaded machine)
awk -v z="$zero_ms" -v s="$stop_ms" 'BEGIN {exit !(z >= s + 100 - 2 && z <= s + 100 + 500)}' ||
  fail "zero command $(awk -v z="$zero_ms" -v s="$stop_ms" 'BEGIN {print z - s}') ms after the stop; the watchdog is 100 ms"
# every pulse used a sample at most 100 ms old; a few went on from the last
awk -F, 'NR > 1 && $16 == "pulse" && $10 > 100 {exit 1}' run.csv || fail "a pulse used a sample older than the watchdog"
after=$(awk -F, -v s="$stop_ms" 'NR > 1 && $16 == "pulse" && $15 > s + 2' run.csv | wc -l)
(( after <= 6 )) || fail "$after pulses after the plant hung (100 ms of 20 ms pulses is at most 6)"
# the plant, woken, finds the zero command and the stop
wait_pid "$plant_pid" 10
[[ $rc -eq 0 ]] || fail "plant after SIGCONT: exit $rc: $(cat plant.err)"
grep -q "stopped by the controller (watchdog)" plant.err || fail "plant: $(cat plant.err)"

# --- a plant that never sends a sample: the watchdog counts from start ---
start_run_listening run --model paper --gains $G --period 20 --ref 80@1000 --token-file tok \
  --watchdog 150 -o run.csv --json run.json
fp_open
t0=$(now_ms)
fp_rest
wait_pid "$run_pid" 10
[[ $rc -eq 3 ]] || fail "no sample: exit $rc: $(cat run.err)"
grep -q "watchdog: no fresh force sample" run.err || fail "no sample: $(cat run.err)"
[[ $(wc -l <run.csv) -eq 2 && $(tail -1 run.csv) == *,zero, ]] || fail "no sample: the log is not one zero command: $(cat run.csv)"
grep -Eq '^pulse 0 [0-9.e+-]+ 0 - 0$' fp_in.txt && grep -q '^stop watchdog$' fp_in.txt || fail "no sample: the plant got $(cat fp_in.txt)"
[[ $(grep -c ' 1$' fp_in.txt) -eq 0 ]] || fail "no sample, yet a pulse fired"

# --- a plant whose clock runs at half speed: its samples age, then stale ---
start_run_listening run --model paper --gains $G --period 20 --ref 80@3000 --token-file tok \
  --watchdog 200 -o run.csv --json run.json
fp_open
CLOCK_SLOW=1 fp_samples 200
fp_rest
wait_pid "$run_pid" 10
[[ $rc -eq 3 ]] || fail "slow clock: exit $rc: $(cat run.err)"
grep -Eq "the newest force sample \([0-9.]+ ms\) is 2[0-9][0-9](\.[0-9]+)? ms older than pulse [0-9]+ \(limit 200 ms\)" run.err || fail "slow clock: $(cat run.err)"
grep -q '"kind": "stale"' run.json || fail "slow clock: fault kind"
awk -F, 'NR > 1 && $16 == "pulse" && $10 > 200 {exit 1}' run.csv || fail "slow clock: a pulse used a sample older than 200 ms"
grep -q '^stop stale$' fp_in.txt || fail "slow clock: no stop"

check_no_strays
finish
