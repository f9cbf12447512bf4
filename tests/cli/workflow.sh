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
finish
