# fes control --joint knee --ref-angle: the angle loop (the PID on
# y = -theta), its trace, pulses and metrics in degrees, never above the
# current limit, the hard stop below --angle-min, and its refusals.
source "$(dirname "$0")/lib.bash"

args=(--model ding2003 --joint knee --gains 0.0005,0.0002,0 --period 25)
expect_ok "$FES" control "${args[@]}" --ref-angle 60@3000,40@3000 -o tr.csv --pulses p.csv --json m.json
[[ $(head -1 tr.csv) == t_ms,ref_deg,theta_deg,omega_deg_s,force_n,alpha,current_ma,stim ]] || fail "trace header: $(head -1 tr.csv)"
[[ $(head -1 p.csv) == k,t_ms,theta_deg,error_deg,alpha,current_ma,voltage_v ]] || fail "pulses header: $(head -1 p.csv)"
[[ $(wc -l <tr.csv) -eq 6002 ]] || fail "trace rows: $(wc -l <tr.csv)"
for key in mse_deg2 rmse_deg iae_deg_ms; do
  [[ -n $(json_top m.json $key) ]] || fail "no $key in the JSON"
done
[[ -z $(json_top m.json mse) ]] || fail "the JSON still has mse in N^2"
grep -q '"ref_deg": 40' m.json || fail "no step with ref_deg 40"
# the loop holds the last 500 ms of each step within 10 deg with these gains
awk -F, 'NR > 1 && ($1 % 3000) >= 2500 {e = $2 - $3; if (e < 0) e = -e; if (e > m) m = e}
  END {exit !(m < 10)}' tr.csv || fail "the angle loop does not hold its steps"
# error_deg = ref - theta at each pulse; the current within alpha_max x I_ident
awk -F, 'NR > 1 && $6 > 130 + 1e-9 {bad = 1} END {exit bad}' p.csv || fail "current above the limit"
# the trace's theta is the simulated knee: the same as fes simulate's for the same pulses
cut -d, -f2,5 p.csv | awk -F, 'NR == 1 {print "t_ms,alpha"; next} {print}' >pp.csv
expect_ok "$FES" simulate --model ding2003 --joint knee --train file:pp.csv --until 6000 -o s.csv
d=$(max_abs_diff tr.csv s.csv 3 4)
awk -v d="$d" 'BEGIN{exit !(d < 1e-6)}' || fail "the loop's knee differs from simulate's by $d deg"

# the hard stop: below --angle-min no current
expect_ok "$FES" control "${args[@]}" --ref-angle 20@3000 --angle-min 50 --pulses p.csv -o tr.csv
awk -F, 'NR > 1 && $3 < 50 && $6 != 0 {bad = 1} END {exit bad}' p.csv || fail "current below --angle-min"
awk -F, 'NR > 1 && $3 < 50 {n++} END {exit !(n > 0)}' p.csv || fail "the knee never passed --angle-min"

# fes tune on the angle loop: its JSON's mse_deg2, the tuned gains hold the
# steps as fes control plays them
expect_ok "$FES" tune --model ding2003 --joint knee --period 25 --ref-angle 60@2000,40@2000 \
  --iters 15 --swarm 6 --bounds Kp=0:0.01,Ki=0:0.005,Kd=0:0.01 --json t.json
mse=$(json_top t.json mse_deg2)
[[ -n $mse ]] || fail "no mse_deg2 in fes tune's JSON"
expect_ok "$FES" control --model ding2003 --joint knee --period 25 --gains t.json \
  --ref-angle 60@2000,40@2000 --json m.json -o tr.csv
awk -v a="$mse" -v b="$(json_top m.json mse_deg2)" 'BEGIN{d = a - b; exit !(d * d < 1e-12 * a * a)}' ||
  fail "tune's mse_deg2 $mse is not control's $(json_top m.json mse_deg2)"
awk -v a="$mse" 'BEGIN{exit !(a < 200)}' || fail "tuned angle loop: mse $mse deg^2"

# refusals: exit 2, one line, no output
for row in "--ref-angle 60@1000 --model ding2003 --gains 0.001,0,0 --period 25|needs a joint" \
           "--ref-angle 60@1000 --ref 10@1000 --model ding2003 --joint knee --gains 0.001,0,0 --period 25|give one of them" \
           "--ref-angle 60@1000 --model ding2003 --joint elbow --gains 0.001,0,0 --period 25|neither a joint preset" \
           "--ref-angle 60@1000 --model ding2003 --joint knee --gains 0.001,0,0 --period 25 --angle-min x|--angle-min"; do
  a=${row%|*}
  re=${row#*|}
  rm -f out.csv
  "$FES" control $a -o out.csv >o.txt 2>e.txt
  st=$?
  [[ $st -eq 2 ]] || fail "$a: exit $st"
  [[ $(wc -l <e.txt) -eq 1 ]] && grep -q -- "$re" e.txt || fail "$a: stderr $(cat e.txt)"
  no_file out.csv
done
# fes tune on the angle searches the angle loop's own box (per degree), and
# --bounds names part of it
expect_ok "$FES" tune --model ding2003 --joint knee --period 25 --ref-angle 60@300 --iters 2 \
  --refine none --bounds Kd=0:0.1 --json tb.json
python3 -c 'import json, sys; b = json.load(open("tb.json"))["bounds"]
sys.exit(b != {"Kp": [0.0, 0.02], "Ki": [0.0, 0.01], "Kd": [0.0, 0.1]})' ||
  fail "the angle loop's box: $(python3 -c 'import json; print(json.load(open("tb.json"))["bounds"])')"
expect_ok "$FES" tune --model ding2003 --period 25 --ref 60@300 --iters 2 --refine none --json tf.json
python3 -c 'import json, sys; b = json.load(open("tf.json"))["bounds"]
sys.exit(b != {"Kp": [0.0, 0.5], "Ki": [0.0, 0.05], "Kd": [0.0, 0.5]})' || fail "the force loop's box changed"
# several angle references, as --ref: each one's MSE in deg^2
expect_ok "$FES" tune --model ding2003 --joint knee --period 25 --ref-angle 60@300 --ref-angle 45@300 \
  --iters 2 --refine none --json tr2.json
python3 -c 'import json, sys; d = json.load(open("tr2.json"))
sys.exit(not (d["refs"] == ["60@300", "45@300"] and len(d["mse_deg2_per_ref"]) == 2
              and "mse_per_ref" not in d and "mse" not in d))' || fail "two --ref-angle: $(cat tr2.json | head -30)"
expect_fail 2 "option '--joint' given twice" -- "$FES" tune --model ding2003 --joint knee --joint knee --period 25 --ref-angle 60@300
finish
