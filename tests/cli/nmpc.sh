# fes control --controller nmpc: the staircase within 5 % of the open-loop
# optimum (74.6 N^2, docs/nmpc.md), alpha within its limits, decision_us in
# the JSON, --horizon, --plant for both controllers (the NMPC under a plant
# unlike its model beats the PID there), and bad input exiting 2 with one
# line and no file.
source "$(dirname "$0")/lib.bash"

G=0.0935,0.0012,0.1511
S=80@1000,130@1000,180@1000
below() { awk -v a="$1" -v b="$2" 'BEGIN{exit !(a < b)}'; }

expect_ok "$FES" control --controller nmpc --model paper --period 20 --ref $S -o t.csv --pulses p.csv --json m.json
mse=$(json_top m.json mse)
below "$mse" 78 || fail "staircase: NMPC mse $mse N^2, the optimum is 74.6"
below 74.5 "$mse" || fail "staircase: NMPC mse $mse N^2 below the optimum 74.6?"
awk -F, 'NR > 1 && ($5 < 0 || $5 > 2.6) {print "pulse " $1 ": alpha " $5; bad = 1} END {exit bad}' p.csv ||
  fail "alpha out of [0, 2.6]"
[[ $(json_in m.json settings controller) == '"nmpc"' ]] || fail "settings.controller: $(json_in m.json settings controller)"
[[ $(json_in m.json settings horizon) == 10 ]] || fail "settings.horizon: $(json_in m.json settings horizon)"
[[ $(json_top m.json Kp) == null ]] || fail "the NMPC's JSON has gains: Kp $(json_top m.json Kp)"
for k in median p99 max; do
  v=$(json_in m.json decision_us $k)
  below 0 "$v" || fail "decision_us.$k = '$v'"
done

# --- the horizon, and a PID's decision_us ---
expect_ok "$FES" control --controller nmpc --horizon 3 --model paper --period 20 --ref $S -o t3.csv --json m3.json
[[ $(json_in m3.json settings horizon) == 3 ]] || fail "--horizon 3 not in the settings"
cmp -s t.csv t3.csv && fail "--horizon 3 gave the same trace as 10"
expect_ok "$FES" control --model paper --gains $G --period 20 --ref $S -o tp.csv --json mp.json
[[ $(json_in mp.json settings controller) == '"pid"' ]] || fail "the PID's settings.controller"
below 0 "$(json_in mp.json decision_us max)" || fail "the PID has no decision_us"
pid=$(json_top mp.json mse)
below "$mse" "$pid" || fail "NMPC $mse not below the PID's $pid"

# --- --plant: a muscle other than the model, for both controllers ---
cat >plant.json <<'JSON'
{"params": {"A": 2.2815, "tau1": 47.824, "tau2": 102.2, "Km": 0.73203, "R0": 1.6031, "tau_c": 20}}
JSON
expect_ok "$FES" control --controller nmpc --model paper --plant plant.json --period 20 --ref $S -o tq.csv --json mq.json
expect_ok "$FES" control --model paper --plant plant.json --gains $G --period 20 --ref $S -o tpq.csv --json mpq.json
expect_ok "$FES" control --model plant.json --gains $G --period 20 --ref $S -o tpq2.csv
cmp -s tpq.csv tpq2.csv || fail "the PID with --plant X is not the PID on X"
nq=$(json_top mq.json mse); pq=$(json_top mpq.json mse)
below "$nq" "$pq" || fail "--plant: NMPC $nq not below the PID's $pq"
[[ $(json_in mq.json settings plant) == '"plant.json"' ]] || fail "settings.plant: $(json_in mq.json settings plant)"

# --- bad input ---
expect_fail 2 "controller.*mpc" -- "$FES" control --controller mpc --model paper --period 20 --ref $S -o bad.csv
no_file bad.csv
expect_fail 2 "horizon.*0" -- "$FES" control --controller nmpc --horizon 0 --model paper --period 20 --ref $S -o bad.csv
expect_fail 2 "horizon.*201" -- "$FES" control --controller nmpc --horizon 201 --model paper --period 20 --ref $S -o bad.csv
expect_fail 2 "plant.*nosuch" -- "$FES" control --controller nmpc --plant nosuch --model paper --period 20 --ref $S -o bad.csv
expect_fail 2 "gains.*required" -- "$FES" control --model paper --period 20 --ref $S -o bad.csv
no_file bad.csv
finish
