# fes plant as a device, N times faster than real time (--speed 4): sensor
# delay, sample loss and noise (seeded, reproducible), fatigue and a
# recruitment curve from the model; the three transports (TCP on loopback,
# a Unix socket only the user can open, stdin/stdout through FIFOs); a loud
# warning for a non-loopback address; --wait. Each session is checked
# exactly against itself (the run's forces are the samples sent, the plant's
# force is fes simulate's on the pulses it applied) and, where the model
# allows, against fes control up to the first timing anomaly.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok
fast=(--speed 4)
run_args=(--gains $G --period 20 --token-file tok "${fast[@]}")
RUN_EXTRA=()

# session NAME MODEL REF [plant options]: plant + run over TCP, both exit 0.
session() {
  local name=$1 model=$2 ref=$3; shift 3
  start_plant plant --model "$model" --token-file tok "${fast[@]}" -o "$name.trace.csv" \
    --pulses "$name.pp.csv" --json "$name.plant.json" "$@"
  "$FES" run --model "$model" "${run_args[@]}" --ref "$ref" --connect "$ADDR" "${wd[@]}" \
    -o "$name.run.csv" --json "$name.run.json" "${RUN_EXTRA[@]}" 2>"$name.run.err"
  local r=$?
  wait_pid "$plant_pid" 10
  [[ $r -eq 0 && $rc -eq 0 ]] || fail "$name: run exit $r, plant exit $rc: $(cat "$name.run.err" plant.err)"
  check_samples "$name.run.csv" "$name.trace.csv"
  check_physics "$name.trace.csv" "$name.pp.csv" "$model"
}

# offline_until_anomaly NAME MODEL REF: the run equals fes control up to the
# first pulse on an older sample or with a late command (exact).
offline_until_anomaly() {
  "$FES" control --model "$2" --gains $G --period 20 --ref "$3" -o /dev/null --pulses "$1.off.csv" 2>/dev/null ||
    { fail "$1: fes control"; return; }
  local fa
  fa=$(awk -F, 'NR == FNR { if (FNR > 1 && $9 != "on_time") late[$1] = 1; next }
                FNR > 1 && $16 == "pulse" && ($10 != 0 || ($1 in late)) { print $1; f = 1; exit }
                END { if (!f) print 1e9 }' "$1.pp.csv" "$1.run.csv")
  paste -d, <(tail -n +2 "$1.off.csv" | cut -d, -f1,3,5,6) <(tail -n +2 "$1.run.csv" | cut -d, -f1,3,5,6) |
    awk -F, -v n="$fa" '$1 < n && ($1 != $5 || $2 != $6 || $3 != $7 || $4 != $8) {print; bad = 1} END {exit bad}' ||
    fail "$1: differs from fes control before pulse $fa"
  echo "$1: the same as fes control for pulses 0..$((fa < 1000 ? fa - 1 : $(tail -n +2 "$1.run.csv" | wc -l) - 1))"
}

# --- a plain session at 4x: the offline loop again ---
session plain paper 80@1000,130@1000 --rate 250
offline_until_anomaly plain paper 80@1000,130@1000

# --- the controller's limits: a rate limit, an analogue output the plant checks ---
RUN_EXTRA=(--rate-max 0.1 --volts-per-ma 0.01 --i-max 100 --alpha-max 2)
session limits paper 80@1000,130@1000 --rate 250
RUN_EXTRA=()
awk -F, 'NR > 1 && $16 == "pulse" { d = $5 - a; if (d < 0) d = -d
           if (d > 0.1 || $5 > 2 || $6 > 100 || $7 + 0 != $6 * 0.01) { print; exit 1 }; a = $5 }' limits.run.csv ||
  fail "limits: a pulse beyond the rate limit, alpha 2, 100 mA, or with a voltage other than 0.01 V/mA"
awk -F, 'NR > 1 && $16 == "pulse" { d = $5 - a; a = $5; if (d > 0.1 - 1e-12) f = 1 } END {exit !f}' limits.run.csv ||
  fail "limits: the rate limit never bound (the test would not test it)"
# the plant took every command within its limits: each fired (on time or
# late) or, later than --late-max on a stalled machine, was dropped
# (timing, not the limits: a command beyond them ends the session)
applied=$(json_top limits.plant.json pulses_applied) dropped=$(json_top limits.plant.json pulses_dropped)
(( applied + dropped == 100 )) || fail "limits: the plant applied $applied and dropped $dropped of 100"
awk -F, 'NR > 1 && $9 != "on_time" && $9 != "late" && $9 != "dropped" {print; exit 1}' limits.pp.csv ||
  fail "limits: a command neither applied nor dropped for lateness"

# --- sensor delay: the samples the controller uses are 30 ms old ---
# No sample can be used before it is sent, 30 ms after it was taken: when a
# pulse went (sent_ms, plant time / speed on the controller's clock, which
# lags the plant's by the first sample's transport), its sample was at least
# about 30 ms old. The age at the pulse's own time is about 30 unless the
# pulse went late (a loaded machine), hence a median.
session delay paper 80@1000 --delay 30
! timing_checked || awk -F, 'NR > 1 && $16 == "pulse" && $2 >= 40 && $12 * 4 - $9 < 25 {print; exit 1}' delay.run.csv ||
  fail "delay: a pulse used a sample before the sensor delay could have let it out"
med=$(awk -F, 'NR > 1 && $16 == "pulse" && $2 >= 40 {print $10}' delay.run.csv | sort -g | awk '{v[NR] = $1} END {print v[int((NR + 1) / 2)]}')
# The controller's clock lags the plant's by the first sample's transport,
# a few ms on a loaded machine under a sanitizer (27 ms seen there): the
# bounds tell a 30 ms delay from none (about 1 ms) without timing the load.
! timing_checked || awk -v m="$med" 'BEGIN {exit !(m >= 24 && m <= 36)}' || fail "delay: median sample age $med ms, expected about 30"
# the sample stamped 0 went at once: it sets the controller's clock
[[ $(sed -n 2p delay.run.csv | cut -d, -f8,9) == 0,0 ]] || fail "delay: the first pulse did not use the sample at 0"

# --- sample loss, seeded: lost samples never reach the controller ---
session loss paper 80@1000 --loss 0.3 --seed 7
lost=$(awk -F, 'NR > 1 && $5 == 0' loss.trace.csv | wc -l)
total=$(($(wc -l <loss.trace.csv) - 1))
[[ $(json_top loss.plant.json samples_lost) == "$lost" ]] || fail "loss: JSON says $(json_top loss.plant.json samples_lost) lost, the trace $lost"
awk -v l="$lost" -v n="$total" 'BEGIN {exit !(l > 0.2 * n && l < 0.4 * n)}' || fail "loss: $lost of $total lost with --loss 0.3"
awk -F, 'NR == FNR { if (FNR > 1 && $5 == 0) gone[$4] = 1; next } FNR > 1 && ($8 in gone) {exit 1}' loss.trace.csv loss.run.csv ||
  fail "loss: a pulse used a lost sample"
[[ $(sed -n 2p loss.trace.csv | cut -d, -f5) == 1 ]] || fail "loss: the sample at 0 was lost"
received=$(json_in loss.run.json samples received)
(( received <= $(json_top loss.plant.json samples_sent) )) || fail "loss: received $received > sent"
# the same seed loses the same samples
session loss2 paper 80@1000 --loss 0.3 --seed 7
n=$(( $(wc -l <loss.trace.csv) < $(wc -l <loss2.trace.csv) ? $(wc -l <loss.trace.csv) : $(wc -l <loss2.trace.csv) ))
cmp -s <(head -"$n" loss.trace.csv | cut -d, -f4,5) <(head -"$n" loss2.trace.csv | cut -d, -f4,5) ||
  fail "loss: the same seed lost other samples"

# --- noise, seeded ---
session noise paper 80@1000 --noise 2 --seed 5
sd=$(awk -F, 'NR > 1 {d = $3 - $2; s += d; s2 += d * d; n++} END {m = s / n; printf "%.4f", sqrt(s2 / n - m * m)}' noise.trace.csv)
awk -v s="$sd" 'BEGIN {exit !(s > 1.8 && s < 2.2)}' || fail "noise: sd $sd N, expected 2"
session noise2 paper 80@600 --noise 2 --seed 5
n=$(( $(wc -l <noise2.trace.csv) ))
# the noise of sample j is the seed's j-th draw whatever the forces; to 1e-6
# N, since both forces are printed to 10 digits and, when a loaded machine
# (valgrind) makes a pulse late, differ between the sessions in the last one
cmp -s <(head -"$n" noise.trace.csv | awk -F, 'NR > 1 {printf "%.6f\n", $3 - $2}') \
       <(head -"$n" noise2.trace.csv | awk -F, 'NR > 1 {printf "%.6f\n", $3 - $2}') || fail "noise: the same seed drew other noise"

# --- fatigue and recruitment come with the model ---
session fatigue ding2003-fatigue 150@2000 --rate 250
offline_until_anomaly fatigue ding2003-fatigue 150@2000
session recruit hmed2018 100@1000 --rate 250
offline_until_anomaly recruit hmed2018 100@1000
awk -F, 'NR > 1 && $16 == "pulse" && ($6 < 0 || $6 > 130) {exit 1}' recruit.run.csv || fail "recruit: a current outside [0, 130] mA"
awk -F, 'NR > 1 && $16 == "pulse" && $6 != int($6) {f = 1} END {exit !f}' recruit.run.csv ||
  fail "recruit: the currents look like 50 alpha, not the recruitment curve's inverse"

# --- a Unix socket only the user can open; removed at the end ---
rm -f plant.ready
start_bg plant "$FES" plant --model paper --listen "unix:$SCRATCH/p.sock" --ready-file "$SCRATCH/plant.ready" \
  --token-file tok "${fast[@]}" --rate 250
wait_file "$SCRATCH/plant.ready"
[[ $(cat plant.ready) == "unix:$SCRATCH/p.sock" ]] || fail "unix: ready file says $(cat plant.ready)"
[[ -S p.sock && $(stat -c %a p.sock) == 700 ]] || fail "unix: socket mode $(stat -c %a p.sock 2>&1)"
"$FES" run --model paper "${run_args[@]}" "${wd[@]}" --ref 80@500 --connect "unix:$SCRATCH/p.sock" -o unix.run.csv 2>unix.err ||
  fail "unix: run failed: $(cat unix.err)"
wait_pid "$plant_pid" 10
[[ $rc -eq 0 ]] || fail "unix: plant exit $rc"
[[ -e p.sock ]] && fail "unix: the socket file is left behind"
# a leftover socket (its plant killed) is reused; a regular file is not touched
start_bg plant "$FES" plant --model paper --listen "unix:$SCRATCH/p.sock" --token-file tok
wait_grep "$SCRATCH/plant.err" "listening on"
kill -KILL "$plant_pid"; wait_pid "$plant_pid" 5
[[ -S p.sock ]] || fail "unix: no leftover socket after SIGKILL"
start_bg plant "$FES" plant --model paper --listen "unix:$SCRATCH/p.sock" --token-file tok
wait_grep "$SCRATCH/plant.err" "listening on unix:"
kill -TERM "$plant_pid"; wait_pid "$plant_pid" 5
: >regular
"$FES" plant --model paper --listen "unix:$SCRATCH/regular" --token-file tok 2>reg.err
[[ $? -eq 2 ]] && grep -q "exists" reg.err || fail "unix: a regular file in the way: $(cat reg.err)"
[[ -f regular ]] || fail "unix: the regular file was removed"

# --- stdin/stdout through two FIFOs (no token needed: the pipes are private) ---
rm -f c2p p2c && mkfifo c2p p2c
"$FES" plant --model paper --stdio "${fast[@]}" --rate 250 -o stdio.trace.csv --pulses stdio.pp.csv <c2p >p2c 2>stdio.plant.err &
pids+=($!); spid=$!
"$FES" run --model paper --gains $G --period 20 --ref 80@1000 --stdio "${fast[@]}" "${wd[@]}" --realtime -o stdio.run.csv \
  >c2p <p2c 2>stdio.run.err
r=$?
wait_pid "$spid" 10
[[ $r -eq 0 && $rc -eq 0 ]] || fail "stdio: run $r, plant $rc: $(cat stdio.run.err stdio.plant.err)"
check_samples stdio.run.csv stdio.trace.csv
check_physics stdio.trace.csv stdio.pp.csv paper

# --- a non-loopback address works, with a loud warning ---
start_bg wide "$FES" plant --model paper --listen 0.0.0.0:0 --token-file tok --wait 0.5
wait_pid "$wide_pid" 5
grep -q "warning: listening on 0.0.0.0:[0-9]* is NOT loopback: any machine that can reach it may try to connect, and the token crosses the network in clear text" wide.err ||
  fail "no warning for 0.0.0.0: $(cat wide.err)"
grep -q "no controller opened a session within 0.5 s (--wait)" wide.err && [[ $rc -eq 2 ]] || fail "--wait: exit $rc: $(cat wide.err)"
# loopback, v4 or v6, is quiet
start_bg lo6 "$FES" plant --model paper --listen '[::1]:0' --token-file tok --wait 0.2
wait_pid "$lo6_pid" 5
if grep -q "listening on \[::1\]" lo6.err; then
  grep -q warning lo6.err && fail "a warning for ::1: $(cat lo6.err)"
fi
start_bg lo "$FES" plant --model paper --listen 5999 --token-file tok --wait 0.2
wait_pid "$lo_pid" 5
grep -q "listening on 127.0.0.1:5999" lo.err && ! grep -q warning lo.err || fail "PORT alone: $(cat lo.err)"

check_no_strays
finish
