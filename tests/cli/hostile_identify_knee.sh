# fes identify --joint (identification from motion): the catalogue of bad
# inputs (tests/cli/hostile.bash: exit 2, one line naming the file, line and
# value, nothing written). No row may start a fit: every one is refused
# while the options, the files and the problem are checked.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

swing=cft25:300,rest:200
"$FES" simulate --model ding2003 --joint knee --train $swing -o swing.csv || fail "cannot make swing.csv"
"$FES" simulate --model ding2003 --joint knee --train rest:500 -o drop.csv || fail "cannot make drop.csv"
hostile_setup identify --json=fit.json
quick=(--runs 1 --swarm 3 --iters 2 --refine none --threads 1 -q)
sw=(--model ding2003 --joint knee --data swing.csv --train $swing "${quick[@]}")
dr=(--model ding2003 --joint knee --data drop.csv --train rest:500 "${quick[@]}")
accept "${sw[@]}"
accept "${dr[@]}" --free damping,passive_scale

# --- the angle recordings: the shared bad CSV files, in the angle's column ---
hostile_csv_files a_ t_ms theta_deg
reject_files csv H_CSV --model ding2003 --joint knee --data @F --train $swing "${quick[@]}"
printf 't_ms,force_n\n0,1\n1,2\n' >force.csv
reject csv "force.csv:1: no column 'theta_deg' \(columns: 't_ms', 'force_n'\); choose one with --angle-col" \
  --model ding2003 --joint knee --data force.csv --train $swing "${quick[@]}"
reject csv "swing.csv:1: no column 'knee' .*--angle-col" "${sw[@]}" --angle-col knee
printf 't_ms,theta_deg\n# a comment\n0,77\n1,77.5\n2,400\n3,77\n' >range.csv
reject csv "range.csv:5: column 'theta_deg': angle 400 deg is beyond \+-180 deg" \
  --model ding2003 --joint knee --data range.csv --train $swing "${quick[@]}"
printf 't_ms,theta_deg\n0,77\n1,-180.5\n' >neg.csv
reject csv "neg.csv:3: column 'theta_deg': angle -180.5 deg" \
  --model ding2003 --joint knee --data neg.csv --train rest:500 --free damping "${quick[@]}"
printf 't_ms,theta_deg\n0,77\n1,inf\n' >inf.csv
reject csv "inf.csv:3: column 'theta_deg': 'inf'" --model ding2003 --joint knee --data inf.csv --train $swing "${quick[@]}"
# stimulation before the knee is at rest at the first sample
awk -F, 'NR == 1 || $1 >= 100' swing.csv >late.csv
reject records "late.csv: its train's first pulse \(0 ms\) comes before its first sample \(100 ms\)" \
  --model ding2003 --joint knee --data late.csv --train $swing "${quick[@]}"
printf 't_ms\n90000\n90025\n' >far.csv
reject records "swing.csv: the recording \(0..500 ms\) and its train \(pulses 90000..90025 ms\) do not overlap" \
  --model ding2003 --joint knee --data swing.csv --train file:far.csv "${quick[@]}"

# --- the joint ---
sw0=(--model ding2003 --data swing.csv --train $swing "${quick[@]}")
reject option "'elbow' is neither a joint preset \(knee\) nor a file" "${sw0[@]}" --joint elbow
printf '{"joint": {"damping_nms_per_rad": -1}}\n' >negdamp.json
reject json "negdamp.json: joint: damping_nms_per_rad = -1" "${sw0[@]}" --joint negdamp.json
protect negdamp.json
reject_out output "--json 'negdamp.json' is also an input \(--joint 'negdamp.json'\)" \
  "${sw0[@]}" --joint negdamp.json --json negdamp.json

# --- rest:D and the joint's parameters ---
printf 't_ms,force_n\n0,0\n1,0\n2,0\n' >rest.csv
reject spec "--train 'rest:500' \(for rest.csv\) has no pulse: .*pendulum test of a joint, fitted with --joint" \
  --data rest.csv --train rest:500 "${quick[@]}"
reject free "'damping' is free but the model has no joint block" \
  --data rest.csv --train cft25:3 --free damping "${quick[@]}"
reject free "--fix damping: the model has no joint block" --data rest.csv --train cft25:3 --fix damping=1 "${quick[@]}"
reject free "swing.csv: 'damping' is free but the recording's train has 12 pulses: .*pendulum \(leg-drop\) test, a train without pulses \(rest:D\)" \
  "${sw[@]}" --free damping
reject free "drop.csv: 'A' is free but the recording's train has no pulse: the muscle's parameters are fitted from a stimulated swing" \
  "${dr[@]}"
reject free "'A' \(the muscle's\) and 'damping' \(the joint's\) cannot be fitted together" "${dr[@]}" --free A,damping
reject free "--free: unknown parameter 'damp'" "${dr[@]}" --free damp
reject free "--free: 'damping' is also held by --fix" "${dr[@]}" --free damping --fix damping=0.3
reject bounds "--bounds: bounds damping = -1:2: damping must stay >= 0" "${dr[@]}" --free damping --bounds damping=-1:2
reject bounds "--bounds: bounds passive_scale = 2:1" "${dr[@]}" --free passive_scale --bounds passive_scale=2:1
reject bounds "--bounds: bounds theta0 = -200:20 deg: theta0 must stay within \+-180 deg" "${dr[@]}" --free damping,theta0 --bounds theta0=-200:20
reject free "'theta0' is free but the model has no joint block" --data rest.csv --train cft25:3 --free A,theta0 "${quick[@]}"
reject free "'offset' is a force offset: a fit of the knee's angle has none" "${sw[@]}" --free A,offset

# --- force-only options ---
for o in "--baseline pre" "--plot f.png" "--trace t.csv" "--force-col x"; do
  # shellcheck disable=SC2086
  reject option "${o%% *} is for force recordings; with a joint the recordings hold the knee's angle" "${sw[@]}" $o
done
reject option "--angle-col: the recordings hold force unless the model has a joint" \
  --data rest.csv --train cft25:3 --angle-col theta_deg "${quick[@]}"

hostile_finish
