# The knee over the line protocol (docs/protocol.md section 3b): fes plant
# --joint knee streams the angle to a controller that asks for it, fes run
# --joint knee --ref-angle closes the loop on it.
#
# A knee staircase (ding2003, period 25, the current limit binding) over
# stdin/stdout at --speed 4 (4 s of plant time in about a second): the
# session completes, no pulse above --i-max, the run used the angles the
# plant sent, the plant's angle is fes simulate's on the pulses it applied,
# the run equals fes control --ref-angle up to its first timing anomaly, and
# the angle tracks as the offline loop's does (the last 500 ms of each
# step). Then --angle-min's stop (exit 3, the zero command last), the old
# peers (a plant without a joint refuses the angle; a controller that does
# not ask sees the force lines of before, byte for byte), and bash plants
# that break the extension (a ready without the angle, bad angle lines, an
# angle line nobody asked for, no angle at all: the watchdog).
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok
TOKEN=$(cat tok)
M=ding2003
REF=60@2000,45@2000
GK=0.0023,0.00067,0.045
LIM=(--i-max 10 --alpha-max 0.2)
KNEE=(--model $M --joint knee --period 25 --gains $GK "${LIM[@]}")

# step_err CSV TCOL ACOL: the largest |angle - ref| over the last 500 ms of
# each step of REF, as "E1 E2" (the columns of time and angle by number).
step_err() {
  awk -F, -v tc="$2" -v ac="$3" 'NR > 1 { t = $tc + 0
      if (t >= 1500 && t < 2000) { e = $ac - 60; s = 1 } else if (t >= 3500 && t <= 4000) { e = $ac - 45; s = 2 } else next
      if (e < 0) e = -e; if (e > m[s]) m[s] = e }
    END { printf "%.4f %.4f\n", m[1], m[2] }' "$1"
}

# --- offline: what the same loop gives (the plant is the same simulator) ---
expect_ok "$FES" control "${KNEE[@]}" --ref-angle $REF -o off.csv --pulses offp.csv --json off.json
read -r o1 o2 < <(step_err off.csv 1 3)
awk -v a="$o1" -v b="$o2" 'BEGIN { exit !(a < 5 && b < 5) }' || fail "offline: the steps are not held within 5 deg ($o1, $o2)"
awk -F, 'NR > 1 && $6 + 0 >= 10 {f = 1} END {exit !f}' offp.csv || fail "offline: the current limit never binds (the test would not test it)"

# --- the session over stdin/stdout, 4x ---
rm -f c2p p2c && mkfifo c2p p2c
"$FES" plant --model $M --joint knee --stdio --speed 4 --rate 200 -o tr.csv --pulses pp.csv --json plant.json <c2p >p2c 2>plant.err &
pp=$!; pids+=("$pp")
"$FES" run "${KNEE[@]}" --ref-angle $REF --stdio --speed 4 "${wd[@]}" -o run.csv --json run.json --plot run.svg >c2p <p2c 2>run.err
r=$?
wait_pid "$pp" 10
[[ $r -eq 0 && $rc -eq 0 ]] || fail "knee: run exit $r, plant exit $rc: $(cat run.err plant.err)"
[[ $(head -1 run.csv | cut -d, -f1-4) == k,t_ms,theta_deg,error_deg ]] || fail "run log header: $(head -1 run.csv)"
[[ $(head -1 tr.csv) == t_ms,force_n,measured_n,seq,sent,theta_deg ]] || fail "plant trace header: $(head -1 tr.csv)"
[[ $(tail -n +2 run.csv | wc -l) -eq 160 ]] || fail "knee: $(tail -n +2 run.csv | wc -l) pulses logged, 160 planned"
# never above the limit
awk -F, 'NR > 1 && ($6 + 0 > 10 || $6 + 0 < 0) { print "pulse " $1 ": " $6 " mA"; bad = 1 } END { exit bad }' run.csv ||
  fail "knee: a current outside [0, 10] mA"
awk -F, 'NR > 1 && ($9 == "on_time" || $9 == "late") && $4 + 0 > 10 { bad = 1 } END { exit bad }' pp.csv || fail "knee: the plant applied more than 10 mA"
# the angle each pulse used is the one the plant sent for that sample
awk -F, 'NR == FNR { if (FNR > 1) a[$4] = $6; next }
         FNR > 1 && $16 == "pulse" { if (!($8 in a)) { print "pulse " $1 ": sample " $8 " was never taken"; bad = 1; exit }
                                     if (a[$8] != $3) { print "pulse " $1 ": angle " $3 ", the plant sent " a[$8]; bad = 1; exit }
                                     if ($4 + 0 != (($2 < 2000) ? 60 : 45) - $3) { print "pulse " $1 ": error " $4; bad = 1; exit } }
         END { exit bad }' tr.csv run.csv || fail "knee: the run's angles are not the samples the plant sent"
# the plant's angle is fes simulate's on the pulses it applied
{ echo "t_ms,alpha"; awk -F, 'NR > 1 && ($9 == "on_time" || $9 == "late") {print $3 "," $7}' pp.csv; } >applied.csv
"$FES" simulate --model $M --joint knee --train file:applied.csv --until 4000 -o sim.csv 2>/dev/null || fail "fes simulate on the applied pulses"
awk -F, 'NR == FNR { if (FNR > 1) a[$1] = $4; next }
         FNR > 1 { if (!($1 in a)) { print "no simulated row at " $1; bad = 1; exit }
                   d = $6 - a[$1]; if (d < 0) d = -d
                   if (d > 1e-9 * ($6 < 0 ? -$6 : $6) + 1e-12) { printf "t %s: plant %s, simulate %s\n", $1, $6, a[$1]; bad = 1; exit } }
         END { exit bad }' sim.csv tr.csv || fail "knee: the plant's angle is not fes simulate's on the pulses it applied"
# fes control --ref-angle's pulses (angle, alpha, current) up to the first
# timing anomaly, to the rounding of I / i_ident (the plant's scale of the
# current it is sent, where fes control plays alpha itself): 1e-9 relative
fa=$(awk -F, 'NR == FNR { if (FNR > 1 && $9 != "on_time") late[$1] = 1; next }
              FNR > 1 && $16 == "pulse" && ($10 != 0 || ($1 in late)) { print $1; f = 1; exit }
              END { if (!f) print 160 }' pp.csv run.csv)
paste -d, <(tail -n +2 offp.csv | cut -d, -f1,3,5,6) <(tail -n +2 run.csv | cut -d, -f1,3,5,6) |
  awk -F, -v n="$fa" 'function off(a, b) { d = a - b; if (d < 0) d = -d; m = a < 0 ? -a : a; return d > 1e-9 * m + 1e-12 }
    $1 < n && ($1 != $5 || off($2, $6) || off($3, $7) || off($4, $8)) {print; bad = 1} END {exit bad}' ||
  fail "knee: differs from fes control --ref-angle before pulse $fa"
echo "knee: equal to fes control --ref-angle for pulses 0..$((fa - 1)) of 160"
# the angle tracks as offline (a late pulse moves it a little)
read -r r1 r2 < <(step_err tr.csv 1 6)
echo "knee: last 500 ms of the steps within $r1 and $r2 deg (offline $o1 and $o2)"
# (under valgrind the pulses leave late, or not in time at all: the tracking
# is then the timing's, not the loop's)
if timing_checked; then
  awk -v a="$r1" -v b="$r2" -v oa="$o1" -v ob="$o2" 'BEGIN { exit !(a < oa + 3 && b < ob + 3) }' ||
    fail "knee: the run holds the steps within $r1, $r2 deg, offline $o1, $o2"
fi
# the summary: the angle's counts and the metrics in degrees
[[ $(json_top run.json end) == '"complete"' ]] || fail "run.json end: $(json_top run.json end)"
[[ $(json_in run.json settings ref_angle) == true ]] || fail "run.json settings.ref_angle"
# (an angle line for each force line, up to the stop: the last one or two
# may cross it)
na=$(json_in run.json samples angles) nsent=$(json_top plant.json angles_sent)
(( na >= 790 && na <= nsent && nsent <= 801 )) || fail "angles: the run took $na, the plant sent $nsent"
[[ $nsent == $(json_top plant.json samples_sent) ]] || fail "plant.json: $nsent angle lines, $(json_top plant.json samples_sent) samples"
[[ $(json_in run.json metrics samples) == "$na" ]] || fail "run.json metrics.samples: $(json_in run.json metrics samples), $na angles"
mse=$(json_in run.json metrics mse_deg2); omse=$(json_top off.json mse_deg2)
if timing_checked; then
  awk -v a="$mse" -v b="$omse" 'BEGIN { exit !(a > 0.7 * b && a < 1.3 * b) }' || fail "run.json metrics.mse_deg2 $mse, offline $omse"
fi
[[ -n $(json_in run.json metrics rmse_deg) && -n $(json_in run.json metrics iae_deg_ms) ]] || fail "run.json: rmse_deg, iae_deg_ms"
[[ $(json_in plant.json settings angle) == true ]] || fail "plant.json: settings.angle $(json_in plant.json settings angle)"
[[ -s run.svg || ! -x $(command -v gnuplot) ]] || fail "--plot: no run.svg"

# --- the NMPC on the angle lines (its angle defaults: 450 ms, 130 mA), in real time ---
rm -f c2p p2c && mkfifo c2p p2c
"$FES" plant --model $M --joint knee --stdio --rate 200 -o ntr.csv --pulses npp.csv <c2p >p2c 2>nplant.err &
pp=$!; pids+=("$pp")
"$FES" run --controller nmpc --model $M --joint knee --period 25 --gains $GK --ref-angle $REF --stdio \
  "${wd[@]}" -o nrun.csv --json nrun.json >c2p <p2c 2>nrun.err
r=$?
wait_pid "$pp" 10
[[ $r -eq 0 && $rc -eq 0 ]] || fail "nmpc: run exit $r, plant exit $rc: $(cat nrun.err nplant.err)"
[[ $(json_in nrun.json settings controller) == '"nmpc"' && $(json_in nrun.json settings horizon) == 18 ]] ||
  fail "nmpc: settings $(json_in nrun.json settings controller) horizon $(json_in nrun.json settings horizon)"
awk -F, 'NR > 1 && ($6 + 0 > 130 || $6 + 0 < 0) { print "pulse " $1 ": " $6 " mA"; bad = 1 } END { exit bad }' nrun.csv ||
  fail "nmpc: a current outside [0, 130] mA"
read -r n1 n2 < <(step_err ntr.csv 1 6)
fb=$(json_top nrun.json fallbacks)
echo "nmpc: last 500 ms of the steps within $n1 and $n2 deg, $fb fallbacks"
# a decision over its budget falls back to the PID: the hold is the NMPC's
# only when every decision was in time (a loaded machine may miss some)
if [[ $fb == 0 ]]; then
  awk -v a="$n1" -v b="$n2" 'BEGIN { exit !(a < 3 && b < 3) }' || fail "nmpc: the steps are held within $n1, $n2 deg"
fi

# --- --angle-min: the zero command, the stop, exit 3 ---
start_plant plant --model $M --joint knee --token-file tok --speed 4 --rate 200 --pulses amin.pp.csv
"$FES" run "${KNEE[@]}" --ref-angle $REF --angle-min 50 --connect "$ADDR" --token-file tok --speed 4 "${wd[@]}" \
  -o amin.csv --json amin.json 2>amin.err
r=$?
wait_pid "$plant_pid" 10
[[ $r -eq 3 ]] || fail "--angle-min: run exit $r, expected 3: $(cat amin.err)"
[[ $rc -eq 0 ]] || fail "--angle-min: plant exit $rc: $(cat plant.err)"
grep -q "the knee's angle .* deg at .* ms is below the minimum 50 deg" amin.err || fail "--angle-min: $(cat amin.err)"
[[ $(tail -1 amin.csv | cut -d, -f16) == zero && $(tail -1 amin.csv | cut -d, -f6) == 0 ]] || fail "--angle-min: last row $(tail -1 amin.csv)"
[[ $(json_top amin.json end) == '"angle_min"' ]] || fail "--angle-min: end $(json_top amin.json end)"
grep -q "stopped by the controller (angle_min)" plant.err || fail "--angle-min: the plant heard no stop: $(cat plant.err)"
[[ $(tail -1 amin.pp.csv | cut -d, -f9) == zero ]] || fail "--angle-min: the plant's last command: $(tail -1 amin.pp.csv)"

# --- old peers ---
# a plant without a joint refuses the angle at the configuration
start_plant plant --model $M --token-file tok
expect_fail 2 "the plant refused the configuration: config the angle of a model without a joint" -- \
  "$FES" run "${KNEE[@]}" --ref-angle 60@200 --connect "$ADDR" --token-file tok
wait_pid "$plant_pid" 10
# a controller that does not ask: the opening and the lines of before
start_plant plant --model $M --joint knee --token-file tok --json old.json
fc_open "config 1000 130 - 1" "ready 1000 130"
lines=()
for i in 1 2 3 4 5; do peer_read l 2 && lines+=("$l"); done
printf 'stop end\n' >&3
fc_rest
wait_pid "$plant_pid" 10
[[ $rc -eq 0 ]] || fail "old controller: plant exit $rc: $(cat plant.err)"
[[ "${lines[*]}" =~ ^force\ 1\ [^\ ]+\ 1\ force\ 2\ [^\ ]+\ 2\ force\ 3\ [^\ ]+\ 3\ force\ 4\ [^\ ]+\ 4\ force\ 5\ [^\ ]+\ 5$ ]] ||
  fail "old controller: the lines after the first: ${lines[*]}"
[[ $(json_in old.json settings angle) == false && $(json_top old.json angles_sent) == 0 ]] || fail "old controller: plant.json $(cat old.json)"
# fes run's force loop against a knee plant: no angle asked, the session of before
start_plant plant --model $M --joint knee --token-file tok --speed 4 --rate 200
expect_ok "$FES" run --model $M --gains 0.0935,0.0012,0.1511 --period 25 --ref 80@300 --connect "$ADDR" --token-file tok --speed 4 "${wd[@]}" -o force.csv
wait_pid "$plant_pid" 10
[[ $(head -1 force.csv | cut -d, -f3) == force_n ]] || fail "force loop: $(head -1 force.csv)"

# --- bash plants that break the extension ---
# kp_open READY CONFIG: the opening of a run, its CONFIG checked and
# answered READY; then (unless the run must refuse READY) the samples of
# time 0: force, and angle when READY offers it.
kp_open() {
  peer_open "$ADDR" || { fail "cannot connect to $ADDR"; return 1; }
  printf 'hello 1 plant %s\n' "$TOKEN" >&3
  local l
  peer_read l && [[ $l == "hello 1 controller $TOKEN" ]] || { fail "controller's hello: '$l'"; return 1; }
  peer_read l && [[ $l == "$2" ]] || { fail "config: '$l'"; return 1; }
  printf '%s\n' "$1" >&3
  [[ $1 == *angle || $2 != *angle ]] || return 0
  peer_read l && [[ $l == start ]] || { fail "start: '$l'"; return 1; }
  printf 'force 0 0 0\n' >&3
  [[ $1 != *angle ]] || printf 'angle 0 77.5 0\n' >&3
}
# hostile NAME EXIT REGEX RUNOPTS... -- LINES: the run (listening) against a
# bash plant sending LINES after time 0: the run's exit and message, and
# the zero command and the stop it sent last
hostile() {
  local name=$1 want=$2 re=$3; shift 3
  local opts=() cfg="config 25 10 - 1 angle" ready="ready 1000 130 angle"
  while [[ $1 != -- ]]; do opts+=("$1"); shift; done; shift
  [[ ${opts[*]} == *--ref\ * ]] && cfg="config 25 10 - 1" ready="ready 1000 130"
  [[ $name == noangle ]] && ready="ready 1000 130"
  start_run_listening run "${opts[@]}" --token-file tok -o h.csv
  kp_open "$ready" "$cfg" || return
  local l
  for l in "$@"; do
    if [[ $l == sleep\ * ]]; then sleep "${l#sleep }"; else printf '%s\n' "$l" >&3 2>/dev/null; fi
  done
  fc_rest
  wait_pid "$run_pid" 10
  [[ $rc -eq $want ]] || fail "$name: run exit $rc, expected $want: $(cat run.err)"
  grep -Eq -- "$re" run.err || fail "$name: stderr lacks /$re/: $(cat run.err)"
  if [[ $want == 3 ]]; then
    [[ $LASTIN == stop\ * ]] || fail "$name: the last line was '$LASTIN'"
    [[ $(tail -1 h.csv | cut -d, -f16) == zero ]] || fail "$name: the last command $(tail -1 h.csv)"
  fi
}
A=("${KNEE[@]}" --ref-angle 60@1000 --watchdog 2000)
hostile noangle 2 "the plant's ready: its ready does not offer the angle: it would not stream the angle \(fes plant needs --joint\)" "${A[@]}" --
hostile range 3 "malformed line from the plant: angle 361 is outside \[-360, 360\]" "${A[@]}" -- 'sleep 0.02' 'force 5 0 1' 'angle 5 361 1'
hostile nan 3 "angle 'nan' is not finite" "${A[@]}" -- 'angle 5 nan 1'
hostile text 3 "angle '12,5' is not a number" "${A[@]}" -- 'angle 5 12,5 1'
hostile short 3 "angle needs 3 fields, got 2" "${A[@]}" -- 'angle 5 12'
hostile order 3 "angle sample number 2 at 0 ms is newer than 0 but its time is not after 0 ms" "${A[@]}" -- 'angle 0 70 2'
hostile unasked 3 "an angle sample \(5 ms\), but the configuration asked for no angle" \
  --model $M --joint knee --period 25 --gains $GK "${LIM[@]}" --ref 60@1000 --watchdog 2000 -- 'sleep 0.02' 'force 5 0 1' 'angle 5 70 1'
# repeats are ignored and the stream falls silent: the watchdog on the angle
# (the first of the two angle faults: no fresh angle, or a pulse's angle too old)
hostile silent 3 "watchdog: no fresh angle sample for|the newest angle sample \(0 ms\) is" "${KNEE[@]}" --ref-angle 60@1000 --watchdog 300 -- \
  'angle 0 77.5 0' 'sleep 0.1' 'force 100 0 1' 'angle 0 77.5 0' 'sleep 0.1' 'force 200 0 2' 'sleep 0.1' 'force 300 0 3' \
  'sleep 0.1' 'force 400 0 4' 'sleep 0.1' 'force 500 0 5'

# --- refused before any connection ---
expect_fail 2 "--sensor with --ref-angle: a load cell measures force" -- "$FES" run "${KNEE[@]}" --ref-angle 60@200 --sensor serial:/dev/null --stdio
expect_fail 2 "--ref and --ref-angle: give one of them" -- "$FES" run "${KNEE[@]}" --ref 60@200 --ref-angle 60@200 --stdio
expect_fail 2 "--angle-min needs --ref-angle" -- "$FES" run "${KNEE[@]}" --ref 60@200 --angle-min 5 --stdio
expect_fail 2 "angle control needs a joint" -- "$FES" run --model $M --period 25 --gains $GK "${LIM[@]}" --ref-angle 60@200 --stdio
expect_fail 2 "fes plant: 'nosuchjoint' is neither a joint preset" -- "$FES" plant --model $M --joint nosuchjoint --stdio

check_no_strays
finish
