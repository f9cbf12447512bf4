# fes study knee (part 6 of fes study, alone): the tuned PID and the NMPC
# holding knee extension steps under fatigue. Its files, its JSON, the steps
# between the rest posture and the reach, the current within 130 mA, the
# NMPC with the plant's fatigue model at least as good as the PID; the same
# seed the same numbers; bad options exit 2 with one line and write nothing.
source "$(dirname "$0")/lib.bash"

py() { python3 -c "$1" "${@:2}"; }
run=(--model ding2003-fatigue --scale 0.2 --step 2000 --seed 2)
expect_ok "$FES" study knee --out d "${run[@]}"
for f in study.md study.json knee.csv knee_trace.csv knee.gp; do
  [[ -s d/$f ]] || fail "missing $f"
done
ls d | grep -q '\.tmp\.' && fail "temporary file left in d"
grep -qF "## 6. The knee" d/study.md || fail "study.md lacks part 6"
[[ $(head -1 d/knee.csv) == "controller,step,t_end_ms,ref_deg,tail_max_err_deg,held" ]] || fail "knee.csv header"
[[ $(head -1 d/knee_trace.csv) == "t_ms,ref_deg,theta_pid_deg,theta_nmpc_fresh_model_deg,theta_nmpc_fatigue_model_deg,current_pid_ma,current_nmpc_fresh_model_ma,current_nmpc_fatigue_model_ma" ]] ||
  fail "knee_trace.csv header: $(head -1 d/knee_trace.csv)"
py '
import json, sys
k = json.load(open("d/study.json"))["knee"]
bad = []
rest, reach, lv = k["theta_rest_deg"], k["theta_reach_deg"], k["levels_deg"]
if not (abs(rest - 77.1879) < 1e-3): bad.append("rest %r" % rest)
if not all(reach < v < rest for v in lv): bad.append("levels %r outside (%r, %r)" % (lv, reach, rest))
if k["cycles"] != 1: bad.append("cycles %r at scale 0.2" % k["cycles"])
s = {x["controller"]: x for x in k["sessions"]}
if sorted(s) != ["nmpc_fatigue_model", "nmpc_fresh_model", "pid"]: bad.append("controllers %r" % sorted(s))
for n, x in s.items():
    if not x["current_max_ma"] <= 130 + 1e-9: bad.append("%s above 130 mA: %r" % (n, x["current_max_ma"]))
    if x["steps"] != 3 or len(x["tail_max_err_deg"]) != 3: bad.append("%s steps %r" % (n, x["steps"]))
    held = sum(e <= k["tol_deg"] for e in x["tail_max_err_deg"])
    if held != x["steps_held"]: bad.append("%s steps_held %r against %r" % (n, x["steps_held"], held))
    if x["fault"] != "none": bad.append("%s fault %r" % (n, x["fault"]))
m = s["nmpc_fatigue_model"]
if not m["mse_deg2"] <= s["pid"]["mse_deg2"]: bad.append("NMPC %r above the PID %r" % (m["mse_deg2"], s["pid"]["mse_deg2"]))
if m["steps_held"] != m["steps"]: bad.append("NMPC held %r of %r steps: %r" % (m["steps_held"], m["steps"], m["tail_max_err_deg"]))
print("\n".join(bad)); sys.exit(1 if bad else 0)
' || fail "study.json's knee part"
# the trace: every 10 ms, the reference the steps of the JSON
[[ $(($(wc -l <d/knee_trace.csv) - 1)) -eq 601 ]] || fail "knee_trace.csv rows: $(wc -l <d/knee_trace.csv)"

# the same seed, the same numbers (the timings aside)
expect_ok "$FES" study knee --out d2 "${run[@]}"
cmp -s d/knee.csv d2/knee.csv || fail "knee.csv differs between two runs of one seed"
cmp -s d/knee_trace.csv d2/knee_trace.csv || fail "knee_trace.csv differs between two runs"

# bad input: one line, exit 2, nothing written
expect_fail 2 "reach" -- "$FES" study knee --out e1 --reach 0
expect_fail 2 "reach" -- "$FES" study knee --out e1 --reach 1.5
expect_fail 2 "cycles" -- "$FES" study knee --out e1 --cycles 0
expect_fail 2 "step" -- "$FES" study knee --out e1 --step 10
expect_fail 2 "unrecognized|unknown" -- "$FES" study knee --out e1 --bogus 1
expect_fail 2 "joint" -- "$FES" study knee --out e1 --joint elbow
# a muscle too weak to move the knee
cat >weak.json <<'EOF'
{"params": {"A": 0.01, "tau1_ms": 44.1, "tau2_ms": 124.4, "Km": 0.18, "R0": 1.22, "tau_c_ms": 20}}
EOF
expect_fail 2 "too little movement" -- "$FES" study knee --out e1 --model weak.json
[[ -e e1/study.json ]] && fail "a refused study wrote study.json"
expect_ok "$FES" study knee --help
grep -q "usage: fes study knee" "$SCRATCH/out.txt" || fail "help"
finish
