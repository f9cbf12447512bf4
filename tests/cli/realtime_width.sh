# Control by width over the line protocol (docs/protocol.md section 3a):
# fes run --actuate width sends each pulse's width, fes plant plays it into
# a width model (ding2007). Over TCP and over stdin/stdout (FIFOs), the run
# equals fes control --actuate width bit for bit (force, alpha, current,
# width) up to the first timing anomaly, as for current
# (docs/realtime.md section 4), and each session is exact against itself:
# the widths the plant played are the run's, whole us within the limits,
# and its force is fes simulate's on the pulses (and widths) it applied.
# Then the strict parts: what a plant refuses (a pulse without its width,
# a width out of the limits or not whole, a width in a session without
# widths, widths for a model without a width curve or beyond the device's
# limits) and what the controller refuses (a ready without widths, limits
# that do not cover its own, widths that cannot go out in whole us).
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok
TOKEN=$(cat tok)
GW=0.01,0.001,0.005
REF=80@1000,130@1000
M=ding2007

# width_physics TRACE.csv PULSES.csv: the plant's force is fes simulate's on
# the pulses it applied, at the times, scales and widths it logged.
width_physics() {
  local wc; wc=$(col "$2" width_us)
  { echo "t_ms,alpha,width_us"; awk -F, -v w="$wc" 'NR > 1 && ($9 == "on_time" || $9 == "late") {print $3 "," $7 "," $w}' "$2"; } >applied_w.csv
  "$FES" simulate --model $M --train file:applied_w.csv --until "$(tail -1 "$1" | cut -d, -f1)" -o sim_w.csv 2>/dev/null ||
    { fail "fes simulate on the applied pulses and widths"; return; }
  awk -F, 'NR == FNR { if (FNR > 1) f[$1] = $3; next }
           FNR > 1 { if (!($1 in f)) { print "no simulated row at " $1; bad = 1; exit }
                     d = $2 - f[$1]; if (d < 0) d = -d; s = $2 < 0 ? -$2 : $2
                     if (d > 1e-9 * s + 1e-12) { printf "t %s: plant %s, simulate %s\n", $1, $2, f[$1]; bad = 1; exit } }
           END { exit bad }' sim_w.csv "$1" || fail "the plant's force is not fes simulate's on the pulses and widths it applied"
}

# width_checks NAME WMIN WMAX: the run's widths are whole us in [WMIN, WMAX],
# the plant played exactly those, once each.
width_checks() {
  local n=$1 rw pw
  rw=$(col "$n.run.csv" width_us) pw=$(col "$n.pp.csv" width_us)
  awk -F, -v c="$rw" -v lo="$2" -v hi="$3" 'NR > 1 && $16 == "pulse" { n++
        if ($c != int($c) || $c < lo || $c > hi) { print "pulse " $1 ": width " $c; bad = 1 } }
      END { exit bad || n == 0 }' "$n.run.csv" || fail "$n: a width not whole or outside [$2, $3] us"
  paste -d, <(tail -n +2 "$n.run.csv" | cut -d, -f1,"$rw") <(tail -n +2 "$n.pp.csv" | cut -d, -f1,9,"$pw") |
    awk -F, '$1 != $3 || ($4 != "dropped" && $2 != $5) { print; bad = 1 } END { exit bad || NR == 0 }' ||
    fail "$n: the widths the plant played are not the run's"
  [[ $(json_in "$n.run.json" settings widths_sent) == true ]] || fail "$n: run.json settings.widths_sent is not true"
  [[ $(json_in "$n.plant.json" settings widths) == true ]] || fail "$n: plant.json settings.widths is not true"
}

# offline_width NAME: the pulses before the first timing anomaly equal
# fes control's in off.csv (k, force, alpha, current, width: the same text).
# The first anomaly goes to FA.
offline_width() {
  local fa rw
  rw=$(col "$1.run.csv" width_us)
  fa=$(awk -F, 'NR == FNR { if (FNR > 1 && $9 != "on_time") late[$1] = 1; next }
                FNR > 1 && $16 == "pulse" && ($10 != 0 || ($1 in late)) { print $1; f = 1; exit }
                END { if (!f) print 100 }' "$1.pp.csv" "$1.run.csv")
  paste -d, <(tail -n +2 off.csv | cut -d, -f1,3,5,6,8) <(tail -n +2 "$1.run.csv" | cut -d, -f1,3,5,6,"$rw") |
    awk -F, -v n="$fa" '$1 < n && ($1 != $6 || $2 != $7 || $3 != $8 || $4 != $9 || $5 != $10) {print; bad = 1} END {exit bad}' ||
    fail "$1: differs from fes control --actuate width before pulse $fa"
  FA=$fa
}

expect_ok "$FES" control --model $M --actuate width --gains $GW --period 20 --ref $REF -o /dev/null --pulses off.csv
[[ $(wc -l <off.csv) -eq 101 ]] || fail "offline: $(wc -l <off.csv) lines"
[[ $(awk -F, 'NR > 1 {print $8}' off.csv | sort -u | wc -l) -gt 10 ]] || fail "offline: the widths hardly vary (the test would not test them)"

# --- over TCP, in real time (a sample at every pulse time, 10 ms of slack) ---
best=-1
for attempt in 1 2 3; do
  start_plant plant --model $M --token-file tok --rate 100 -o tcp.trace.csv --pulses tcp.pp.csv --json tcp.plant.json
  "$FES" run --model $M --actuate width --gains $GW --period 20 --ref $REF --connect "$ADDR" --token-file tok \
    "${wd[@]}" -o tcp.run.csv --json tcp.run.json 2>tcp.run.err
  r=$?
  wait_pid "$plant_pid" 10
  [[ $r -eq 0 && $rc -eq 0 ]] || { fail "tcp: run exit $r, plant exit $rc: $(cat tcp.run.err plant.err)"; break; }
  width_checks tcp 20 500
  check_samples tcp.run.csv tcp.trace.csv
  width_physics tcp.trace.csv tcp.pp.csv
  offline_width tcp; fa=$FA
  echo "tcp attempt $attempt: equal to fes control --actuate width for pulses 0..$((fa - 1)) of 100"
  (( fa > best )) && best=$fa
  (( fa >= 50 )) || ! timing_checked && break
done
(( best >= 50 )) || ! timing_checked || fail "tcp: no attempt ran half the session without a timing anomaly (best $best; load $(cut -d' ' -f1-3 /proc/loadavg))"

# --- over stdin/stdout (FIFOs), 4x, narrower limits that bind ---
expect_ok "$FES" control --model $M --actuate width --width-min 60 --width-max 300 --gains $GW --period 20 --ref $REF \
  -o /dev/null --pulses off.csv
awk -F, 'NR > 1 && ($8 == 60 || $8 == 300) {f = 1} END {exit !f}' off.csv || fail "stdio: the limits 60-300 us never bind"
rm -f c2p p2c && mkfifo c2p p2c
"$FES" plant --model $M --stdio --speed 4 --rate 250 -o stdio.trace.csv --pulses stdio.pp.csv --json stdio.plant.json <c2p >p2c 2>stdio.plant.err &
pp=$!; pids+=("$pp")
"$FES" run --model $M --actuate width --width-min 60 --width-max 300 --gains $GW --period 20 --ref $REF --stdio --speed 4 \
  "${wd[@]}" -o stdio.run.csv --json stdio.run.json >c2p <p2c 2>stdio.run.err
r=$?
wait_pid "$pp" 10
[[ $r -eq 0 && $rc -eq 0 ]] || fail "stdio: run $r, plant $rc: $(cat stdio.run.err stdio.plant.err)"
width_checks stdio 60 300
check_samples stdio.run.csv stdio.trace.csv
width_physics stdio.trace.csv stdio.pp.csv
offline_width stdio; fa=$FA
echo "stdio: equal to fes control --actuate width for pulses 0..$((fa - 1)) of 100"

# --- a session by current stays the original protocol: no widths named ---
start_plant plant --model $M --token-file tok --rate 250 --speed 4 --pulse-width 300 --pulses cur.pp.csv --json cur.plant.json
"$FES" run --model $M --gains 0.0935,0.0012,0.1511 --period 20 --ref 80@400 --connect "$ADDR" --token-file tok --speed 4 \
  --pulse-width 300 "${wd[@]}" -o cur.run.csv --json cur.run.json 2>cur.run.err
r=$?
wait_pid "$plant_pid" 10
[[ $r -eq 0 && $rc -eq 0 ]] || fail "current: run $r, plant $rc: $(cat cur.run.err plant.err)"
[[ $(json_in cur.plant.json settings widths) == false ]] || fail "current: the plant saw widths"
awk -F, -v c="$(col cur.pp.csv width_us)" 'NR > 1 && $c != 300 {exit 1}' cur.pp.csv || fail "current: the plant did not play its --pulse-width"

# ---- a controller in bash against fes plant ----
# bad_width NAME REGEX CONFIG LINE: after one good pulse, LINE; the plant ends
# the session (exit 3), says why to the controller, applies nothing more.
bad_width() {
  local name=$1 re=$2 config=$3 line=$4 first
  start_plant plant --model $M --token-file tok --pulses pp.csv --json plant.json
  if [[ $config == *" 20 500" ]]; then
    fc_open "$config" "ready 1000 130 20 500" || return; first="pulse 0 0 50 - 1 250"
  else
    fc_open "$config" "ready 1000 130" || return; first="pulse 0 0 50 - 1"
  fi
  printf '%s\n%s\n' "$first" "$line" >&3
  fc_rest
  wait_pid "$plant_pid" 10
  [[ $rc -eq 3 ]] || fail "$name: plant exit $rc, expected 3: $(cat plant.err)"
  grep -Eq -- "$re" plant.err || fail "$name: stderr lacks /$re/: $(cat plant.err)"
  [[ $LASTIN == "error proto "* ]] || fail "$name: the controller was not told: '$LASTIN'"
  [[ $(json_top plant.json pulses_applied) == 1 ]] || fail "$name: applied $(json_top plant.json pulses_applied)"
}
W="config 1000 130 - 1 20 500"
bad_width nowidth "pulse 1 has no width but the configuration named widths" "$W" 'pulse 1 20 50 - 1'
bad_width below "pulse 1: width 19 us is outside 20 to 500 us" "$W" 'pulse 1 20 50 - 1 19'
bad_width above "pulse 1: width 501 us is outside 20 to 500 us" "$W" 'pulse 1 20 50 - 1 501'
bad_width half "width '250.5' is not a whole number of us" "$W" 'pulse 1 20 50 - 1 250.5'
bad_width exp "width '2.5e2' is not a whole number of us" "$W" 'pulse 1 20 50 - 1 2.5e2'
bad_width zero "width 0 us: a pulse that fires has a width of at least 1 us" "$W" 'pulse 1 20 50 - 1 0'
bad_width zerocmd "a command with trigger 0 must have width 0" "$W" 'pulse 1 20 0 - 0 250'
bad_width huge "width 10001 is above 10000" "$W" 'pulse 1 20 50 - 1 10001'
bad_width unasked "pulse 1 has a width \(250 us\) but the configuration named none" "config 1000 130 - 1" 'pulse 1 20 50 - 1 250'
# the controller's narrower limits bind too
start_plant plant --model $M --token-file tok --pulses pp.csv
fc_open "config 1000 130 - 1 100 200" "ready 1000 130 20 500"
printf 'pulse 0 0 50 - 1 150\npulse 1 20 50 - 1 250\n' >&3
fc_rest
wait_pid "$plant_pid" 10
[[ $rc -eq 3 ]] && grep -q "pulse 1: width 250 us is outside 100 to 200 us" plant.err || fail "the config's own limits: exit $rc: $(cat plant.err)"
# the zero command needs no width in a width session; it cancels what waits
start_plant plant --model $M --token-file tok --pulses pp.csv
fc_open "$W" "ready 1000 130 20 500"
printf 'pulse 0 0 50 - 1 250\npulse 1 5000 50 - 1 300\npulse 2 5000 0 - 0\nstop end\n' >&3
fc_rest
wait_pid "$plant_pid" 10
[[ $rc -eq 0 ]] || fail "zero command without width: plant exit $rc: $(cat plant.err)"
[[ $(awk -F, 'NR > 1 {print $9 ":" $10}' pp.csv | tr '\n' ' ') =~ ^(on_time|late):250\ cancelled:300\ zero:\ $ ]] ||
  fail "zero command in a width session: $(cat pp.csv)"

# refused configurations: no width curve, the device's own limits
config_refused() {
  local name=$1 want=$2 config=$3; shift 3
  start_plant plant --token-file tok "$@"
  peer_open "$ADDR"
  printf 'hello 1 controller %s\n%s\n' "$TOKEN" "$config" >&3
  local l; peer_read l; peer_read l
  [[ $l == "$want" ]] || fail "$name: '$l'"
  peer_close
  wait_pid "$plant_pid" 10
  [[ $rc -eq 2 ]] || fail "$name: plant exit $rc"
}
config_refused nocurve "error config widths for a model whose force does not depend on the width (no width block)" "$W" --model paper
config_refused device "error config widths 20 to 500 us are outside this device's 50 to 400 us" "$W" --model $M --width-min 50 --width-max 400
config_refused zerolim "error config width limit 0 us: a pulse that fires has a width of at least 1 us" "config 1000 130 - 1 0 500" --model $M

# ---- fes run against plants that do not play widths ----
# fes plant with a model without a width curve: refused before the start
start_plant plant --model paper --token-file tok
expect_fail 2 "the plant refused the configuration: config widths for a model whose force does not depend" -- \
  "$FES" run --model $M --actuate width --gains $GW --period 20 --ref 80@200 --connect "$ADDR" --token-file tok
wait_pid "$plant_pid" 10
# the device's limits are narrower than the controller's
start_plant plant --model $M --token-file tok --width-max 400
expect_fail 2 "the plant refused the configuration: config widths 20 to 500 us are outside this device's 20 to 400 us" -- \
  "$FES" run --model $M --actuate width --gains $GW --period 20 --ref 80@200 --connect "$ADDR" --token-file tok
wait_pid "$plant_pid" 10
# a bash plant that answers a v1 ready (it skipped the widths): refused,
# nothing started, and it is told why
fake_plant() {
  peer_open "$ADDR" || { fail "cannot connect to $ADDR"; return 1; }
  printf 'hello 1 plant %s\n' "$TOKEN" >&3
  local l
  peer_read l && [[ $l == "hello 1 controller $TOKEN" ]] || { fail "controller's hello: '$l'"; return 1; }
  peer_read l && [[ $l == "config 20 130 - 1 20 500" ]] || { fail "config: '$l'"; return 1; }
  printf '%s\n' "$1" >&3
  fc_rest
}
for ready in "ready 100 130" "ready 100 130 30 500"; do
  start_run_listening run --model $M --actuate width --gains $GW --period 20 --ref 80@200 --token-file tok
  fake_plant "$ready"
  wait_pid "$run_pid" 10
  [[ $rc -eq 2 ]] || fail "$ready: run exit $rc: $(cat run.err)"
  if [[ $ready == "ready 100 130" ]]; then
    grep -q "the plant's ready: its ready names no widths" run.err || fail "$ready: $(cat run.err)"
  else
    grep -q "its widths 30 to 500 us do not cover --width-min 20 to --width-max 500 us" run.err || fail "$ready: $(cat run.err)"
  fi
  [[ $LASTIN == "error config "* ]] || fail "$ready: the plant was not told: '$LASTIN'"
done
# widths that cannot go out in whole us
expect_fail 2 "--width-min 20.5 us: widths go over the link in whole us, 1 to 10000" -- \
  "$FES" run --model $M --actuate width --width-min 20.5 --gains $GW --period 20 --ref 80@200 --connect 127.0.0.1:9 --token-file tok
expect_fail 2 "--width-min 0 us: widths go over the link in whole us, 1 to 10000" -- \
  "$FES" run --model $M --actuate width --width-min 0 --gains $GW --period 20 --ref 80@200 --connect 127.0.0.1:9 --token-file tok
expect_fail 2 "fes plant: --width-max: 400.5 is not a whole number of us in 1-10000" -- "$FES" plant --model $M --stdio --width-max 400.5
expect_fail 2 "fes plant: --width-min 300 us is above --width-max 200 us" -- "$FES" plant --model $M --stdio --width-min 300 --width-max 200

check_no_strays
finish
