# fes identify --cv: folds in recording order (round robin), every fold in
# the table and the JSON (held_out, params, mse, r2), the spread, and the
# bad fold counts (exit 2 before any work).
source "$(dirname "$0")/lib.bash"
iters=$(scaled 60 20)
# three recordings of one muscle, one of a muscle twice as strong
for s in 30 50 20; do
  expect_ok "$FES" simulate --model paper --train cft$s:1000,rest:300 --noise 0.5 --seed $s -o r$s.csv
done
cat >strong.json <<'JSON'
{"params": {"A": 3.51, "tau1": 68.32, "tau2": 102.2, "Km": 0.5631}}
JSON
expect_ok "$FES" simulate --model strong.json --train cft40:1000,rest:300 --noise 0.5 --seed 9 -o r40.csv
args=(--data r30.csv --train cft30:1000,rest:300 --data r50.csv --train cft50:1000,rest:300
      --data r20.csv --train cft20:1000,rest:300 --data "$SCRATCH/r40.csv" --train cft40:1000,rest:300
      --runs 2 --iters "$iters" --threads 1)

expect_ok "$FES" identify "${args[@]}" --cv loo --json cv.json
grep -q '^cross-validation: 4 folds (leave one out)' out.txt || fail "no cross-validation table: $(cat out.txt)"
# every fold has a row, labelled by base names, then mean and sd
for f in 1 2 3 4; do grep -Eq "^$f +r[0-9]+\.csv " out.txt || fail "no row for fold $f"; done
grep -q '^mean ' out.txt && grep -q '^sd ' out.txt || fail "no mean and sd rows"
grep -q "$SCRATCH" out.txt && fail "the table prints full paths"
python3 - cv.json <<'PY' || fail "cv JSON"
import json, sys
d = json.load(open(sys.argv[1]))["cv"]
assert d["k"] == 4 and len(d["folds"]) == 4, d.keys()
for i, f in enumerate(d["folds"]):
    assert len(f["held_out"]) == 1, f
    for k in ("params", "mse", "r2"):
        assert k in f, (k, f)
    assert set(f["params"]) >= {"A", "tau1", "tau2", "Km"}, f["params"]
# fold 4 held out the stronger muscle: fitted on the others, it misses it
mse = [f["mse"] for f in d["folds"]]
assert d["folds"][3]["held_out"][0].endswith("r40.csv"), d["folds"][3]
assert mse[3] == max(mse), mse
assert d["folds"][3]["r2"] < 0.9, d["folds"][3]
assert abs(d["folds"][3]["params"]["A"] - 1.755) < 0.1, d["folds"][3]["params"]
assert d["sd"]["A"] > 0 and "mean" in d
PY

# K = 2: recordings 1 and 3 in fold 1, 2 and 4 in fold 2
expect_ok "$FES" identify "${args[@]}" --cv 2 --json cv2.json -q
python3 - cv2.json <<'PY' || fail "cv 2 JSON"
import json, sys
d = json.load(open(sys.argv[1]))["cv"]
held = [[h.split("/")[-1] for h in f["held_out"]] for f in d["folds"]]
assert held == [["r30.csv", "r20.csv"], ["r50.csv", "r40.csv"]], held
PY

# bad fold counts: exit 2, nothing written
expect_fail 2 "--cv: .*5" -- "$FES" identify "${args[@]}" --cv 5 --json bad.json
no_file bad.json
expect_fail 2 "--cv: .*1" -- "$FES" identify "${args[@]}" --cv 1 --json bad.json
expect_fail 2 "--cv: .*banana" -- "$FES" identify "${args[@]}" --cv banana --json bad.json
expect_fail 2 "--cv needs at least 2 recordings" -- "$FES" identify --data r30.csv --train cft30:1000,rest:300 --cv loo --json bad.json
no_file bad.json
finish
