# The acceptance test of fes run / fes plant: the paper's 3 s staircase (80,
# 130, 180 N; fes control --period 20's settings) tracked in REAL TIME by two
# processes on loopback, against the offline fes control result.
#
# What is exact and what is timing (docs/realtime.md, "Matching the offline
# loop"): while every pulse uses the sample taken at its own time and every
# command reaches the plant before its next sample, the real-time loop IS
# the offline loop: the same doubles (tolerance 1e-9, rounding of the text
# only; in practice 0). A timing anomaly on a loaded machine (a sample in
# after its pulse's hold, a command after the plant's next sample) makes a
# different closed loop from there on, and this loop is too sensitive for a
# force tolerance to mean anything (one sample 1 ms old moves later forces by
# up to 9 N). So: the offline match is checked exactly up to the first
# anomaly (at least half the run, else the run is tried again, three times
# at most), and the whole run, anomalies included, is checked exactly
# against itself: the PID law on the forces it logged, the forces against
# the samples the plant sent, the plant against fes simulate on the pulses
# it applied. Timing itself is checked generously.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok

# The offline loop, the same settings.
expect_ok "$FES" control --model paper --gains $G --period 20 --ref $STAIR -o /dev/null --pulses off.csv
[[ $(wc -l <off.csv) -eq 151 ]] || fail "offline: $(wc -l <off.csv) lines"

# 100 samples per second: a sample at every pulse time, and 10 ms for the
# loop's latency before a command is late (docs/realtime.md); --realtime
# (SCHED_FIFO where allowed; a warning where not) keeps other work off the
# loop's path.
best=-1
for attempt in 1 2 3; do
  start_plant plant --model paper --token-file tok --rate 100 --realtime -o trace.csv --pulses pp.csv --json plant.json
  start=$EPOCHREALTIME
  "$FES" run --model paper --gains $G --period 20 --ref $STAIR --connect "$ADDR" --token-file tok \
    "${wd[@]}" --realtime -o run.csv --json run.json 2>run.err
  rrc=$?
  took=$(awk -v a="$start" -v b="$EPOCHREALTIME" 'BEGIN{printf "%.3f", b - a}')
  wait_pid "$plant_pid" 10
  [[ $rrc -eq 0 ]] || { fail "attempt $attempt: fes run exit $rrc: $(cat run.err)"; break; }
  [[ $rc -eq 0 ]] || { fail "attempt $attempt: fes plant exit $rc: $(cat plant.err)"; break; }

  # --- the log: 150 pulses at k T, the columns of fes control --pulses first ---
  [[ $(head -1 run.csv) == "k,t_ms,force_n,error_n,alpha,current_ma,voltage_v,sample_seq,sample_t_ms,age_ms,deadline_ms,sent_ms,jitter_us,latency_us,unix_ms,event,width_us" ]] ||
    fail "run.csv header: $(head -1 run.csv)"
  awk -F, 'NR > 1 { if ($1 != NR - 2 || $2 != 20 * (NR - 2) || $16 != "pulse") exit 1 } END { exit NR != 151 }' run.csv ||
    fail "run.csv: not pulses 0..149 at 20 k ms"

  # --- exact, whatever the timing ---
  check_law run.csv '(t < 1000 ? 80 : t < 2000 ? 130 : 180)' || fail "the PID law does not hold on the run's own log"
  check_samples run.csv trace.csv
  check_physics trace.csv pp.csv paper
  # the plant took exactly the commands the run sent, once each: fired on
  # time or late, or, when it came later than --late-max on a loaded
  # machine, dropped as documented (a timing anomaly, handled below)
  paste -d, <(tail -n +2 run.csv | cut -d, -f1,2,6) <(tail -n +2 pp.csv | cut -d, -f1,2,4,9) |
    awk -F, '$1 != $4 || $2 != $5 || ($7 != "dropped" && $3 != $6) ||
             ($7 != "on_time" && $7 != "late" && $7 != "dropped") {print; bad = 1} END {exit bad || NR != 150}' ||
    fail "the plant's pulses are not the run's commands"
  applied=$(json_top plant.json pulses_applied) dropped=$(json_top plant.json pulses_dropped)
  (( applied + dropped == 150 )) || fail "plant applied $applied and dropped $dropped of 150"
  (( applied == $(awk -F, 'NR > 1 && ($9 == "on_time" || $9 == "late")' pp.csv | wc -l) )) ||
    fail "plant.json says $applied applied, pp.csv disagrees"

  # --- the offline match up to the first timing anomaly ---
  fa=$(first_anomaly run.csv pp.csv)
  offline_match off.csv run.csv "$fa" || fail "attempt $attempt: the real-time loop differs from fes control before any timing anomaly"
  echo "attempt $attempt: ${took} s; exact offline match for pulses 0..$((fa - 1)) of 150; $(grep -c ',late$' pp.csv) late commands, $(awk -F, 'NR > 1 && $10 != 0' run.csv | wc -l) pulses on an older sample"
  (( fa > best )) && best=$fa

  # --- the timing report: stderr, JSON, and the same percentiles as the log ---
  grep -Eq '^fes run: 150 pulses; latency p50 [0-9]+ us, p90 [0-9]+ us, p99 [0-9]+ us, max [0-9]+ us; jitter p50 -?[0-9]+ us, p90 -?[0-9]+ us, p99 -?[0-9]+ us, max -?[0-9]+ us$' run.err ||
    fail "no timing line: $(cat run.err)"
  for what in latency_us:14 jitter_us:13; do
    key=${what%:*} c=${what#*:}
    for p in 50 90 99; do
      want=$(tail -n +2 run.csv | cut -d, -f"$c" | sort -g | awk -v p=$p '{v[NR] = $1} END {r = int((p * NR + 99) / 100); printf "%.6f", v[r]}')
      got=$(awk -v k="\"$key\":" -v q="\"p$p\":" '$1 == k {in_ = 1} in_ && $1 == q {v = $2; sub(/,$/, "", v); printf "%.6f", v; exit}' run.json)
      awk -v a="$want" -v b="$got" 'BEGIN {d = a - b; exit !(d < 1e-3 && -d < 1e-3)}' || fail "$key p$p: JSON $got, log $want"
    done
  done
  [[ $(json_top run.json end) == '"complete"' ]] || fail "run.json end: $(json_top run.json end)"
  [[ $(json_top run.json fault) == null ]] || fail "run.json fault: $(json_top run.json fault)"
  # generous: three seconds of plant time took about three seconds
  awk -v t="$took" 'BEGIN {exit !(t >= 2.9)}' || fail "the 3 s session took $took s"
  timing_checked && { awk -v t="$took" 'BEGIN {exit !(t < 8)}' || fail "the 3 s session took $took s"; }
  awk -F, 'NR > 1 && ($12 < $2 - 1e-6) {exit 1}' run.csv || fail "a command left before its pulse time"
  (( fa >= 75 )) || ! timing_checked && break
  echo "attempt $attempt: timing anomaly at pulse $fa; trying again (load: $(cut -d' ' -f1-3 /proc/loadavg))"
done
(( best >= 75 )) || ! timing_checked || fail "no attempt ran half the staircase without a timing anomaly (best: $best pulses; load $(cut -d' ' -f1-3 /proc/loadavg))"

check_no_strays
finish
