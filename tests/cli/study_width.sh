# fes study width: control by width against control by current under
# fatigue (a scaled-down run): the table, the JSON's fields and what they
# must satisfy, the charge against the pulses 'fes control' writes for the
# same loop, the same seed giving the same numbers, and bad input (a model
# without width block among them) refused with exit 2 and no file.
source "$(dirname "$0")/lib.bash"
command -v python3 >/dev/null || { echo "python3 not found: skipped"; exit 0; }
sc=$(awk -v s="$FES_TEST_SCALE" 'BEGIN{print 0.1 * s}')

expect_ok "$FES" study width --scale "$sc" --seed 2 --json w.json
cp "$SCRATCH/out.txt" table.txt
grep -qF "| actuation | reference | MSE (N^2) | RMSE (N) |" table.txt || fail "no table header"
[[ $(grep -c '^| \(current\|width\) |' table.txt) -eq 4 ]] || fail "not 4 rows: $(cat table.txt)"
[[ -s w.json ]] || fail "no JSON"

python3 - w.json <<'PY' || fail "JSON fields"
import json, math, sys
d = json.load(open(sys.argv[1]))
st = d["settings"]
assert st["model"] == "ding2007-fatigue" and st["seed"] == 2, st
assert st["pulse_width_us"] == 500 and st["current_ma"] == 50, st
assert st["width_min_us"] == 20 and st["width_max_us"] == 500 and st["band_pct"] == 10, st
assert "width" in d["plant"], d["plant"]
acts = d["actuations"]
assert [a["actuate"] for a in acts] == ["current", "width"], acts
keys = ("mse", "rmse", "n_samples", "n_pulses", "duration_ms", "t_enter_ms", "t_fail_ms",
        "held_ms", "held_to_end", "in_band_ms", "charge_uc", "charge_uc_per_s",
        "charge_held_uc", "current_min_ma", "current_max_ma", "width_min_us", "width_max_us",
        "width_mean_us", "n_sat", "t_sat_first_ms", "t_sat_from_ms")
for a in acts:
    for k in ("Kp", "Ki", "Kd"):
        g = a["gains"][k]
        assert 0 <= g <= a["tuning"]["box"]["ub"]["KpKiKd".index(k) // 2], (k, g)
    for name in ("tracking", "fatigue"):
        s = a["sessions"][name]
        for k in keys:
            assert k in s, (name, k)
        assert abs(s["rmse"] - math.sqrt(s["mse"])) <= 1e-9 * s["rmse"], s
        assert s["n_samples"] == s["duration_ms"] + 1, s
        assert s["n_pulses"] == math.ceil(s["duration_ms"] / st["period_ms"]), s
        assert abs(s["charge_uc_per_s"] - s["charge_uc"] / (1e-3 * s["duration_ms"])) <= 1e-9 * s["charge_uc"], s
        assert 0 < s["charge_held_uc"] <= s["charge_uc"], s
        if s["t_fail_ms"] is None:
            assert s["held_to_end"] and s["charge_held_uc"] == s["charge_uc"], s
        else:
            assert s["held_ms"] == s["t_fail_ms"] - s["t_enter_ms"], s
        assert s["n_sat"] <= s["n_pulses"], s
        if a["actuate"] == "width":
            # the fixed current, the widths within their limits
            assert s["current_min_ma"] == s["current_max_ma"] == 50, s
            assert 20 <= s["width_min_us"] <= s["width_max_us"] <= 500, s
        else:
            assert s["width_min_us"] == s["width_max_us"] == 500, s
            assert 0 <= s["current_min_ma"] <= s["current_max_ma"] <= 130 + 1e-9, s
PY

# the charge: the sum over the pulses 'fes control' delivers in the same loop
# of current x width
python3 - w.json >loops.txt <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
for a in d["actuations"]:
    g = a["gains"]; s = a["sessions"]["fatigue"]
    print(a["actuate"], "%r,%r,%r" % (g["Kp"], g["Ki"], g["Kd"]), "%.0f" % s["duration_ms"], repr(s["charge_uc"]))
PY
while read -r act gains dur q; do
  expect_ok "$FES" control --model ding2007-fatigue --actuate "$act" --gains "$gains" --period 25 \
    --ref "100@$dur" -o /dev/null --pulses "p_$act.csv"
  python3 - "p_$act.csv" "$q" <<'PY' || fail "$act: the charge is not the pulses' sum"
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
q = sum(float(r["current_ma"]) * float(r["width_us"]) * 1e-3 for r in rows)
assert abs(q - float(sys.argv[2])) <= 1e-6 * q, (q, sys.argv[2])
PY
done <loops.txt
[[ $(wc -l <loops.txt) -eq 2 ]] || fail "loops: $(cat loops.txt)"

# the same seed, the same numbers (two threads too)
expect_ok "$FES" study width --scale "$sc" --seed 2 --threads 2 --json w2.json
python3 - w.json w2.json <<'PY' || fail "not repeatable"
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:3])
assert a["actuations"] == b["actuations"]
PY
# --json -: the JSON on standard output, the table on standard error
"$FES" study width --scale "$sc" --seed 2 --json - >w3.json 2>err3.txt || fail "--json - failed"
python3 -c 'import json,sys; json.load(open(sys.argv[1]))' w3.json || fail "--json - is not JSON"
grep -qF "| actuation |" err3.txt || fail "--json -: no table on stderr"

# help, and bad input: exit 2, one line, no file
expect_ok "$FES" study width --help
grep -q "^usage: fes study width" "$SCRATCH/out.txt" || fail "help"
expect_ok "$FES" study --help
grep -q "fes study width" "$SCRATCH/out.txt" || fail "fes study --help does not name the part"
expect_fail 2 "no width block" -- "$FES" study width --model paper --json bad.json
no_file bad.json
expect_fail 2 "no width block" -- "$FES" study width --model ding2003-fatigue --json bad.json
no_file bad.json
expect_fail 2 "above --i-max" -- "$FES" study width --current 131 --json bad.json
expect_fail 2 "--width-min" -- "$FES" study width --width-min 500 --width-max 400 --json bad.json
expect_fail 2 "--band" -- "$FES" study width --band 100 --json bad.json
expect_fail 2 "--scale" -- "$FES" study width --scale 2 --json bad.json
expect_fail 2 "--duration" -- "$FES" study width --duration 0 --json bad.json
expect_fail 2 "--fail-after" -- "$FES" study width --duration 1 --fail-after 800 --json bad.json
expect_fail 2 "--ref" -- "$FES" study width --ref 'x@1' --json bad.json
expect_fail 2 "--pulse-width" -- "$FES" study width --pulse-width -5 --json bad.json
expect_fail 2 "unknown option" -- "$FES" study width --bogus
no_file bad.json
finish
