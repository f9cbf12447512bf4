# The device's rules before any session: `fes run --stim` refuses a line that
# is not there before it connects to the plant (which then still waits for
# its controller); a second `fes plant --stim-link L` refuses a live link and
# leaves it to its owner, who still serves a session through it and removes
# it at the end; and one width rule: 600 us goes over the line protocol (its
# range is 1-10000 us) when the charge allows it.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok

# --- a missing stimulator line: refused before the plant sees a connection ---
start_plant waiting --model paper --token-file tok
expect_fail 2 "--stim: /nonexistent: cannot use the serial line: No such file" -- \
  "$FES" run --model paper --gains $G --period 20 --ref 80@400 --connect "$ADDR" --token-file tok --stim sm2:/nonexistent
sleep 0.2
kill -0 "$waiting_pid" 2>/dev/null || fail "the plant ended: the refused run connected to it ($(cat "$SCRATCH/waiting.err"))"
grep -Eq "controller|session|refused" "$SCRATCH/waiting.err" && fail "the plant saw a controller: $(cat "$SCRATCH/waiting.err")"
kill -TERM "$waiting_pid"; wait_pid "$waiting_pid" 5

# --- a second plant on a live link: refused, the first keeps it ---
L=$SCRATCH/live.tty
rm -f "$L"
start_plant first --model paper --token-file tok --rate 100 --stim-device sm2 --stim-link "$L" --pulses first.pp.csv
[[ -L $L ]] || fail "the first plant made no link at $L"
to=$(readlink "$L")
expect_fail 2 "live.tty: exists \(another simulated device's link" -- \
  "$FES" plant --model paper --listen 127.0.0.1:0 --token-file tok --stim-device sm2 --stim-link "$L"
[[ $(readlink "$L") == "$to" ]] || fail "the second plant changed the first one's link: $(readlink "$L"), was $to"
kill -0 "$first_pid" 2>/dev/null || fail "the first plant ended"
if timing_checked; then
  # the link still works: a session through it
  "$FES" run --model paper --gains $G --period 20 --ref 80@300 --connect "$ADDR" --token-file tok "${wd[@]}" \
    --stim "sm2:$L" -o first.run.csv 2>first.run.err
  r=$?
  wait_pid "$first_pid" 10
  [[ $r -eq 0 && $rc -eq 0 ]] || fail "the session through the first plant's link: run $r, plant $rc: $(cat first.run.err)"
  [[ ! -e $L && ! -L $L ]] || fail "the first plant left its link at $L"
else
  kill -TERM "$first_pid"; wait_pid "$first_pid" 10
fi

# --- 600 us over the line protocol, within 65 uC per phase (100 mA) ---
start_plant wide --model paper --token-file tok --rate 250 --speed 4 --pulse-width 600 --i-max 100
"$FES" run --model paper --gains $G --period 20 --ref 80@400 --connect "$ADDR" --token-file tok --speed 4 \
  --pulse-width 600 --i-max 100 --alpha-max 2 "${wd[@]}" -o wide.run.csv 2>wide.run.err
r=$?
wait_pid "$wide_pid" 10
[[ $r -eq 0 && $rc -eq 0 ]] || fail "--pulse-width 600 over the line: run $r, plant $rc: $(cat wide.run.err)"
awk -F, -v c="$(col wide.run.csv width_us)" 'NR > 1 && $c != 600 {bad = 1} END {exit bad}' wide.run.csv ||
  fail "the run's pulses are not 600 us wide"
# and the plant refuses a configuration whose largest pulse is over 65 uC
start_plant over --model paper --token-file tok --pulse-width 600
expect_fail 2 "current limit 130 mA for 600 us is 78 uC per phase, above this device's 65 uC" -- \
  "$FES" run --model paper --gains $G --period 20 --ref 80@400 --connect "$ADDR" --token-file tok --pulse-width 500
wait_pid "$over_pid" 10
check_no_strays
finish
