# fes design: the JSON and the plan file, the limits (--ipi-min, --doublets,
# --force-max, --fatigue-max, the budget), the predicted se against an
# independent information (central differences of the rk8pd reference
# simulator in the log parameters, inverted by Python), --given, and fes
# identify --json's identifiability and warnings.
source "$(dirname "$0")/lib.bash"
: "${REFSIM:?}"

cat >biceps.json <<'JSON'
{"params": {"A": 3.0, "tau1": 40.0, "tau2": 450.0, "Km": 2.5, "R0": 3.54, "tau_c": 20}}
JSON

# The information of trains by differences of the reference simulator; the
# se of the JSON (plan and compare) within 10 %, the train time within the
# budget, the plan's D above the compare's.
check_se() { # MODEL.json DESIGN.json BUDGET
  python3 - "$REFSIM" "$@" <<'PY' || fail "se of $2 against the reference"
import json, math, subprocess, sys
refsim, model, out, budget = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
m = json.load(open(model))["params"]
d = json.load(open(out))
free = d["free"]
assert set(d) >= {"trains", "free", "d_criterion", "predicted_se", "correlation", "compare"}, d.keys()
def force(params, spec):
    json.dump({"params": params}, open("fd.json", "w"))
    rows = subprocess.run([refsim, "fd.json", spec], capture_output=True, text=True, check=True).stdout.split()[1:]
    return [float(r.split(",")[1]) for r in rows]
def info(specs):
    M = [[0.0] * len(free) for _ in free]
    for spec in specs:
        cols = []
        for name in free:
            e = 1e-4
            up = dict(m); up[name] = m[name] * math.exp(e)
            dn = dict(m); dn[name] = m[name] * math.exp(-e)
            fu, fd = force(up, spec), force(dn, spec)
            cols.append([(a - b) / (2 * e) for a, b in zip(fu, fd)])
        for i in range(len(free)):
            for j in range(len(free)):
                M[i][j] += sum(a * b for a, b in zip(cols[i], cols[j])) / 4.0  # sd 2 N
    return M
def inverse(M):
    n = len(M); A = [row[:] + [float(i == j) for j in range(n)] for i, row in enumerate(M)]
    for c in range(n):
        p = max(range(c, n), key=lambda r: abs(A[r][c])); A[c], A[p] = A[p], A[c]
        piv = A[c][c]; A[c] = [v / piv for v in A[c]]
        for r in range(n):
            if r != c:
                f = A[r][c]; A[r] = [a - f * b for a, b in zip(A[r], A[c])]
    return [row[n:] for row in A]
def train_ms(spec):
    t, lo, hi = 0.0, None, None
    for seg in spec.split(","):
        kind, dur = seg[:3] if not seg.startswith("rest") else "rest", float(seg.split(":")[1])
        if kind != "rest":
            lo = t if lo is None else lo; hi = t + dur
        t += dur
    return hi - lo
for label, block in (("plan", d), ("compare", d["compare"])):
    inv = inverse(info(block["trains"]))
    for k, name in enumerate(free):
        ref = m[name] * math.sqrt(inv[k][k])
        got = block["predicted_se"][name]
        assert abs(got / ref - 1) < 0.10, (label, name, got, ref)
total = sum(train_ms(s) for s in d["trains"])
assert total <= budget + 1e-6, (total, budget)
assert d["d_criterion"] > d["compare"]["d_criterion"], (d["d_criterion"], d["compare"]["d_criterion"])
for name in free:
    assert abs(d["correlation"][name][name] - 1) < 1e-12
PY
}

# the paper's subject and a biceps-like one, no faster than the paper's protocol
"$REFSIM" paper cft30:10 >/dev/null || fail "refsim"
printf '{"params": {"A": 1.755, "tau1": 68.32, "tau2": 102.2, "Km": 0.5631, "R0": 1.6031, "tau_c": 20}}' >paper.json
for model in paper.json biceps.json; do
  expect_ok "$FES" design --model $model --budget 2500 --ipi-min 30 --json d.json --out plan
  check_se $model d.json 2500
  python3 - d.json <<'PY' || fail "$model: --ipi-min 30 broken"
import json, sys
for s in json.load(open(sys.argv[1]))["trains"]:
    assert float(s.split(":")[0][3:]) >= 30, s
PY
done
grep -q "se (plan)" "$SCRATCH/out.txt" || fail "no table: $(cat "$SCRATCH/out.txt")"
# the plan file fes record --plan reads
python3 - plan/plan.json d.json <<'PY' || fail "plan.json"
import json, sys
p, d = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
assert p["trains"] == d["trains"] and len(p["labels"]) == len(p["trains"]), p
assert p["fit"] == len(p["trains"]) and p["rest_ms"] == 2000, p
PY

# the limits: no doublet, a force limit, a least interval
expect_ok "$FES" design --model paper --budget 1500 --doublets off --force-max 90 --ipi-min 45 --json l.json -q
python3 - l.json <<'PY' || fail "limits"
import json, sys
d = json.load(open(sys.argv[1]))
assert all(s.startswith("cft") for s in d["trains"]), d["trains"]
assert all(float(s.split(":")[0][3:]) >= 45 for s in d["trains"]), d["trains"]
assert max(d["peak_force_n"]) <= 90, d["peak_force_n"]
PY
[[ ! -s $SCRATCH/out.txt ]] || fail "-q printed: $(cat "$SCRATCH/out.txt")"

# the fatigue limit on a fatigue model
expect_ok "$FES" design --model ding2003-fatigue --free A,tau1,Km --budget 2000 --fatigue-max 0.04 --json f.json -q
python3 - f.json <<'PY' || fail "fatigue limit"
import json, sys
d = json.load(open(sys.argv[1]))
assert 0 < d["fatigue_loss"] <= 0.04, d["fatigue_loss"]
PY

# a singular information: null D and a warning, exit 0
expect_ok "$FES" design --model paper --free A,R0 --budget 400 --compare cft1000:10,rest:300 --json s.json
grep -q "singular" "$SCRATCH/err.txt" || fail "no singular warning: $(cat "$SCRATCH/err.txt")"
python3 -c "import json; d = json.load(open('s.json')); assert d['compare']['d_criterion'] is None and d['d_criterion'] is not None" || fail "singular compare"

# --given: recordings already made, fitted; the design adds to them
mkdir -p given
"$FES" simulate --model biceps.json --train cft80:1000,rest:500 --noise 2 --seed 5 -o given/r1.csv || fail "simulate"
printf '{"identification": [{"data": "r1.csv", "train": "cft80:1000,rest:500"}]}' >given/manifest.json
expect_ok "$FES" design --model paper --given given --budget 2500 --ipi-min 30 --json g.json
grep -q "^given: 1 recordings" "$SCRATCH/out.txt" || fail "given: $(head -3 "$SCRATCH/out.txt")"
python3 - g.json <<'PY' || fail "given JSON"
import json, sys
d = json.load(open(sys.argv[1]))
assert d["trains"] and d["d_criterion"] > d["compare"]["d_criterion"], d
PY

# fes identify --json: identifiability, and the warning that names Km
"$FES" simulate --model biceps.json --train cft80:1000,rest:500 --noise 2 --seed 4 -o b.csv || fail "simulate"
expect_ok "$FES" identify --data b.csv --train cft80:1000,rest:500 --json i.json -q
python3 - i.json <<'PY' || fail "identifiability"
import json, sys
d = json.load(open(sys.argv[1]))
idf = d["identifiability"]
assert idf["condition_number"] > 1 and set(idf["predicted_se"]) == {"A", "tau1", "tau2", "Km"}, idf
assert all(0 < v < 1 for v in idf["design"]["shrink"].values()), idf["design"]
assert any(w.startswith("Km:") and "fes design" in w for w in d["warnings"]), d["warnings"]
PY
finish
