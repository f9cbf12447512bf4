# fes run --controller nmpc: the predictive controller of fes control in
# real time against fes plant, on the paper's staircase.
#
# As realtime_staircase.sh does for the PID: while every pulse uses the
# sample taken at its own time and every command reaches the plant in time,
# the real-time loop is fes control --controller nmpc to the digit, so the
# offline match is checked exactly up to the first timing anomaly (at least
# half the run, else the run is tried again, three times at most), and the
# whole run against itself (the samples, the plant's physics). Then the
# fallback (docs/nmpc.md): with --decision-budget far below any decision's
# time (1 ns), every pulse carries the fallback, the PID of --gains (its law
# checked on the run's own log) or, without --gains, zero current.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok

expect_ok "$FES" control --controller nmpc --model paper --period 20 --ref $STAIR -o /dev/null --pulses off.csv
[[ $(wc -l <off.csv) -eq 151 ]] || fail "offline: $(wc -l <off.csv) lines"

hdr="k,t_ms,force_n,error_n,alpha,current_ma,voltage_v,sample_seq,sample_t_ms,age_ms,deadline_ms,sent_ms,jitter_us,latency_us,unix_ms,event,width_us,decision_us,fallback"
best=-1
for attempt in 1 2 3; do
  start_plant plant --model paper --token-file tok --rate 100 --realtime -o trace.csv --pulses pp.csv --json plant.json
  "$FES" run --controller nmpc --model paper --period 20 --ref $STAIR --connect "$ADDR" --token-file tok \
    "${wd[@]}" --realtime -o run.csv --json run.json 2>run.err
  rrc=$?
  wait_pid "$plant_pid" 10
  [[ $rrc -eq 0 ]] || { fail "attempt $attempt: fes run exit $rrc: $(cat run.err)"; break; }
  [[ $rc -eq 0 ]] || { fail "attempt $attempt: fes plant exit $rc: $(cat plant.err)"; break; }
  [[ $(head -1 run.csv) == "$hdr" ]] || fail "run.csv header: $(head -1 run.csv)"
  awk -F, 'NR > 1 { if ($1 != NR - 2 || $2 != 20 * (NR - 2) || $16 != "pulse") exit 1 } END { exit NR != 151 }' run.csv ||
    fail "run.csv: not pulses 0..149 at 20 k ms"
  check_samples run.csv trace.csv
  check_physics trace.csv pp.csv paper
  # every decision is logged with its time; a fallback only with a budget overrun
  nfb=$(awk -F, 'NR > 1 && $19 != "none"' run.csv | wc -l)
  [[ $(json_top run.json fallbacks) == "$nfb" ]] || fail "run.json fallbacks $(json_top run.json fallbacks), the log has $nfb"
  awk -F, 'NR > 1 && !($18 >= 0 && ($19 == "none" || $19 == "zero")) {exit 1}' run.csv ||
    fail "decision_us or fallback column"
  for p in median p99 max; do
    grep -q "\"$p\": [0-9]" <(sed -n '/"decision_us"/,/}/p' run.json) || fail "run.json decision_us.$p"
  done
  grep -q '"controller": "nmpc"' run.json || fail "settings.controller"
  grep -q '"horizon": 10' run.json || fail "settings.horizon"

  fa=$(first_anomaly run.csv pp.csv)
  # a fallback is a departure from the offline loop too
  ffb=$(awk -F, 'NR > 1 && $19 != "none" {print $1; exit}' run.csv)
  [[ -n $ffb ]] && (( ffb < fa )) && fa=$ffb
  offline_match off.csv run.csv "$fa" || fail "attempt $attempt: the real-time NMPC differs from fes control before any timing anomaly"
  echo "attempt $attempt: exact offline match for pulses 0..$((fa - 1)) of 150; $nfb fallbacks"
  (( fa > best )) && best=$fa
  (( fa >= 75 )) || ! timing_checked && break
  echo "attempt $attempt: timing anomaly at pulse $fa; trying again (load: $(cut -d' ' -f1-3 /proc/loadavg))"
done
(( best >= 75 )) || ! timing_checked || fail "no attempt ran half the staircase without a timing anomaly (best: $best pulses)"

# --- the fallback: every decision over a 1 ns budget ---
fast=(--speed 4)
start_plant plant2 --model paper --token-file tok --rate 100 "${fast[@]}" -o trace2.csv --pulses pp2.csv
"$FES" run --controller nmpc --gains $G --decision-budget 0.001 --model paper --period 20 --ref 80@400,130@400 \
  --connect "$ADDR" --token-file tok "${wd[@]}" "${fast[@]}" -o fb.csv --json fb.json 2>fb.err
rrc=$?
wait_pid "$plant2_pid" 10
[[ $rrc -eq 0 ]] || fail "fallback run: exit $rrc: $(cat fb.err)"
awk -F, 'NR > 1 && $19 != "pid" {exit 1} END {exit NR != 41}' fb.csv || fail "fallback run: not 40 pulses of the fallback PID"
check_law fb.csv '(t < 400 ? 80 : 130)' || fail "the fallback pulses are not the PID law's"
[[ $(json_top fb.json fallbacks) == 40 ]] || fail "fb.json fallbacks: $(json_top fb.json fallbacks)"
grep -q '"decision_budget_us": 0.001' fb.json || fail "fb.json decision_budget_us"

start_plant plant3 --model paper --token-file tok --rate 100 "${fast[@]}" -o trace3.csv --pulses pp3.csv
"$FES" run --controller nmpc --decision-budget 0.001 --model paper --period 20 --ref 80@200 \
  --connect "$ADDR" --token-file tok "${wd[@]}" "${fast[@]}" -o zero.csv --json zero.json 2>zero.err
rrc=$?
wait_pid "$plant3_pid" 10
[[ $rrc -eq 0 ]] || fail "zero fallback run: exit $rrc: $(cat zero.err)"
awk -F, 'NR > 1 && ($19 != "zero" || $6 != 0 || $5 != 0) {exit 1} END {exit NR != 11}' zero.csv ||
  fail "without --gains, an overrun decision is not zero current"
[[ $(json_top zero.json Kp) == null ]] || fail "zero.json Kp: $(json_top zero.json Kp)"

# usage: a budget is the NMPC's
expect_fail 2 "--decision-budget is for --controller nmpc" -- "$FES" run --model paper --gains $G --period 20 --ref 80@200 --stdio --token t --decision-budget 100 -o x.csv --json x.json
expect_fail 2 "--w-rate is a weight of --controller nmpc" -- "$FES" run --model paper --gains $G --period 20 --ref 80@200 --stdio --token t --w-rate 2 -o x.csv --json x.json

check_no_strays
finish
