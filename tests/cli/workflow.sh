# The README's workflow, step by step, on synthesized recordings: every
# command of "Using it" runs and feeds the next.
source "$(dirname "$0")/lib.bash"
proto=cft80:1000,rest:500,cft30:1000,rest:500
expect_ok "$FES" simulate --model paper --train $proto --noise 2 --seed 11 -o rec.csv
expect_ok "$FES" simulate --model paper --train cft30:1000,rest:500 --noise 2 --seed 12 -o rec30.csv
expect_ok "$FES" simulate --model paper --train $proto -o f.csv
expect_ok "$FES" identify --data rec.csv --train $proto --json subject.json --threads 1
expect_ok "$FES" validate --model subject.json --data rec30.csv --train cft30:1000,rest:500
awk '/rec30.csv/ {exit !($5 > 0.99)}' out.txt || fail "validate R^2: $(cat out.txt)"
expect_ok "$FES" tune --model subject.json --period 20 --ref 80@1000 --ref 120@1000 --ref 150@1000 \
  --json gains.json --swarm 6 --iters 20
expect_ok "$FES" control --model subject.json --gains gains.json --period 20 \
  --ref 80@1000,130@1000,180@1000 -o trace.csv --pulses program.csv --json metrics.json --volts-per-ma 0.1
[[ $(wc -l <program.csv) -eq 151 ]] || fail "program.csv has $(wc -l <program.csv) lines"
# the program a stimulator would play: current within 0..130 mA, voltage = 0.1 V/mA
awk -F, 'NR > 1 && ($6 < 0 || $6 > 130 || ($7 - 0.1 * $6 > 1e-9 || 0.1 * $6 - $7 > 1e-9)) {exit 1}' program.csv ||
  fail "program.csv current/voltage out of bounds"
grep -q '"mse"' metrics.json || fail "metrics.json lacks mse"
# the knee of the tour: the angle held on the staircase by the NMPC, each
# step's last 500 ms within 3 deg, never above 130 mA
expect_ok "$FES" simulate --model ding2003 --joint knee --train cft25:2000,rest:1000 -o knee.csv
[[ $(head -1 knee.csv) == t_ms,cn,force_n,theta_deg,omega_deg_s,torque_nm ]] || fail "knee.csv header"
expect_ok "$FES" control --model ding2003 --joint knee --period 25 --controller nmpc \
  --ref-angle 60@3000,40@3000,50@3000 -o knee_trace.csv --json knee.json
python3 -c 'import json, sys; d = json.load(open("knee.json"))
sys.exit(not (all(s["max_abs_err_last500_deg"] < 3 for s in d["steps"]) and d["current_max_ma"] <= 130))' ||
  fail "the knee's staircase: $(head -c 600 knee.json)"
finish
