# fes identify --joint: identification from motion. A stimulated swing
# simulated with known muscle parameters (the joint held) and a leg-drop
# (a rest-only train) with a joint whose damping and passive scale differ
# from the preset's, each fitted back from its theta_deg column. The data
# are noise-free (10 significant digits), so the fits must be near exact:
# every parameter within 1e-6 relative (measured: about 2e-10), the angle's
# MSE below 1e-12 deg^2. Small swarms: these fits converge in a few
# iterations.
source "$(dirname "$0")/lib.bash"

fit=(--runs 3 --swarm 10 --iters 30 --threads 1 -q)
# rel FILE OBJ KEY WANT: |value / WANT - 1| < 1e-6
rel() {
  local v; v=$(json_in "$1" "$2" "$3")
  awk -v v="$v" -v w="$4" 'BEGIN{d = v / w - 1; if (d < 0) d = -d; exit !(v != "" && d < 1e-6)}' ||
    fail "$1: $2.$3 = '$v', want $4"
}
small() {
  local v; v=$(json_top "$1" "$2")
  awk -v v="$v" -v m="$3" 'BEGIN{exit !(v != "" && v != "null" && v < m)}' || fail "$1: $2 = '$v', want < $3"
}

# ---- the muscle from a stimulated swing, the joint held ----
swing=cft25:500,rest:700
expect_ok "$FES" simulate --model ding2003 --joint knee --train $swing -o swing.csv
expect_ok "$FES" identify --model paper --joint knee --data swing.csv --train $swing \
  --fix tau_c=20 "${fit[@]}" --json m.json
rel m.json params A 3.009
rel m.json params tau1 50.957
rel m.json params tau2 124.4
rel m.json params Km 0.103
small m.json mse_deg2 1e-12
[[ $(json_top m.json observable) == '"theta_deg"' ]] || fail "observable: $(json_top m.json observable)"
[[ -z $(json_top m.json G) ]] || fail "an angle fit's JSON has the force's G"
grep -q '"rmse_deg":' m.json || fail "no rmse_deg"
grep -q '"predicted_se":' m.json || fail "no identifiability"
grep -q '"condition_number":' m.json || fail "no condition number"
# the fitted model with its joint block simulates the recording again
expect_ok "$FES" simulate --model m.json --train $swing -o again.csv
e=$(max_abs_diff swing.csv again.csv 4 4)
awk -v e="$e" 'BEGIN{exit !(e < 1e-6)}' || fail "the fitted model replays the swing within $e deg"

# the angle in another column, the summary in degrees
sed '1s/theta_deg/knee/' swing.csv >renamed.csv
expect_ok "$FES" identify --model ding2003 --joint knee --data renamed.csv --train $swing \
  --angle-col knee --runs 2 --swarm 10 --iters 20 --threads 1
grep -q 'angle MSE = .* deg^2' "$SCRATCH/out.txt" || fail "summary: $(cat "$SCRATCH/out.txt")"
grep -q 'released at rest at 77.1879 deg' "$SCRATCH/out.txt" || fail "no release angle"

# ---- the joint from a pendulum (leg-drop) test ----
cat >drop.json <<'JSON'
{"joint": {"type": "knee", "damping_nms_per_rad": 0.6, "passive_scale": 0.7,
           "theta0_deg": 20, "omega0_deg_s": 0}}
JSON
expect_ok "$FES" simulate --model ding2003 --joint drop.json --train rest:3000 -o drop.csv
expect_ok "$FES" identify --model ding2003 --joint knee --data drop.csv --train rest:3000 \
  --free damping,passive_scale "${fit[@]}" --json j.json
rel j.json joint damping_nms_per_rad 0.6
rel j.json joint passive_scale 0.7
small j.json mse_deg2 1e-12
grep -q '"damping":' j.json || fail "no se of damping"
# the fitted model starts at the drop's release angle: it replays the drop
rel j.json joint theta0_deg 20
expect_ok "$FES" simulate --model j.json --train rest:3000 -o again.csv
e=$(max_abs_diff drop.csv again.csv 4 4)
awk -v e="$e" 'BEGIN{exit !(e < 1e-6)}' || fail "the fitted model replays the drop within $e deg"
# released at the first sample whatever the clock: the same drop 500 ms later
awk -F, 'NR == 1 {print; next} {$1 = $1 + 500; print}' OFS=, drop.csv >late.csv
expect_ok "$FES" identify --model ding2003 --joint knee --data late.csv --train rest:3600 \
  --free damping,passive_scale "${fit[@]}" --json k.json
rel k.json joint damping_nms_per_rad 0.6
rel k.json joint passive_scale 0.7

# a first sample 0.5 deg off moves the whole drop (the damping by about
# 1 %); with theta0 free the release angle is fitted and the rest with it
# (measured: damping 5e-5, passive_scale 3e-6 relative, theta0 +0.0025 deg)
awk -F, 'NR == 2 {$4 = 20.5} {print}' OFS=, drop.csv >bad.csv
expect_ok "$FES" identify --model ding2003 --joint knee --data bad.csv --train rest:3000 \
  --free damping,passive_scale "${fit[@]}" --json b.json
d=$(json_in b.json joint damping_nms_per_rad)
awk -v v="$d" 'BEGIN{exit !(v < 0.597)}' || fail "a bad first sample left the damping at $d"
expect_ok "$FES" identify --model ding2003 --joint knee --data bad.csv --train rest:3000 \
  --free damping,passive_scale,theta0 "${fit[@]}" --json b.json
close() {
  local v; v=$(json_in "$1" "$2" "$3")
  awk -v v="$v" -v w="$4" -v t="$5" 'BEGIN{d = v - w; if (d < 0) d = -d; exit !(v != "" && d < t)}' ||
    fail "$1: $2.$3 = '$v', want $4 +- $5"
}
close b.json joint damping_nms_per_rad 0.6 3e-4
close b.json joint passive_scale 0.7 2e-5
close b.json joint theta0_deg 20 0.01
grep -q '"theta0":' b.json || fail "no se of theta0"

finish
