# fes control --joint knee --ref-angle --controller nmpc: the NMPC on the
# knee's angle holds each step of a staircase over its last 500 ms within
# 3 deg (steps[i].max_abs_err_last500_deg, checked against the trace),
# never above the current limit, at most the tuned PID's MSE; the angle's
# defaults and an explicit option winning; a mismatched plant; fes tune
# --controller nmpc on the angle; refusals.
source "$(dirname "$0")/lib.bash"

ref=60@2000,40@2000,50@2000
knee=(--model ding2003 --joint knee --period 25)

# the PID, tuned on the same staircase with a small budget
expect_ok "$FES" tune "${knee[@]}" --ref-angle $ref --iters 12 --swarm 6 \
  --bounds Kp=0:0.01,Ki=0:0.005,Kd=0:0.01 --json t.json
expect_ok "$FES" control "${knee[@]}" --ref-angle $ref --gains t.json --json pid.json -o pid.csv
pid=$(json_top pid.json mse_deg2)

expect_ok "$FES" control "${knee[@]}" --ref-angle $ref --controller nmpc -o tr.csv \
  --pulses p.csv --json m.json
nmpc=$(json_top m.json mse_deg2)
awk -v a="$nmpc" -v b="$pid" 'BEGIN{exit !(a <= b)}' || fail "NMPC mse $nmpc deg^2 above the tuned PID's $pid"
# every step's last 500 ms within 3 deg, from the JSON and from the trace
n=$(grep -c '"max_abs_err_last500_deg"' m.json)
[[ $n -eq 3 ]] || fail "$n steps with max_abs_err_last500_deg"
grep -o '"max_abs_err_last500_deg": [-0-9.e+]*' m.json | awk '{if ($2 >= 3) bad = 1} END {exit bad}' ||
  fail "a step off by 3 deg or more in its last 500 ms: $(grep max_abs_err_last500 m.json)"
awk -F, 'NR > 1 && (($1 % 2000) >= 1500 || $1 == 6000) {e = $2 - $3; if (e < 0) e = -e; if (e > m) m = e}
  END {exit !(m < 3)}' tr.csv || fail "the trace leaves 3 deg in a step's last 500 ms"
# the PID's own figure is there too, and tells a step not held (the
# tuned PID's first step still swings by more than 3 deg at its end)
grep -o '"max_abs_err_last500_deg": [-0-9.e+]*' pid.json | awk '{if ($2 >= 3) n++} END {exit !(n > 0)}' ||
  fail "the PID's steps: $(grep max_abs_err_last500 pid.json)"
# the current never above the limit (130 mA), the pulses in degrees
[[ $(head -1 p.csv) == k,t_ms,theta_deg,error_deg,alpha,current_ma,voltage_v ]] || fail "pulses header"
awk -F, 'NR > 1 && $6 > 130 + 1e-9 {bad = 1} END {exit bad}' p.csv || fail "current above 130 mA"
awk -v c="$(json_top m.json current_max_ma)" 'BEGIN{exit !(c <= 130 + 1e-9)}' || fail "current_max_ma above the limit"
# the angle's defaults: 450 ms of horizon (18 pulses at 25 ms), w_rate 100 deg^2
grep -q '"horizon": 18' m.json && grep -q '"w_rate": 100' m.json || fail "the angle's defaults: $(grep -E 'horizon|w_rate' m.json)"
expect_ok "$FES" control "${knee[@]}" --ref-angle 60@1000 --controller nmpc --horizon 12 \
  --w-rate 5 --json h.json -o /dev/null
grep -q '"horizon": 12' h.json && grep -q '"w_rate": 5' h.json || fail "--horizon/--w-rate do not win"
# the force loop keeps its defaults
expect_ok "$FES" control --model ding2003 --period 25 --ref 100@500 --controller nmpc --json f.json -o /dev/null
grep -q '"horizon": 10' f.json && grep -q '"w_rate": 1' f.json || fail "the force's defaults changed"

# a plant the model does not know (a muscle 25 % weaker and 30 % slower):
# the observer takes the difference, the steps are still held
sed -e 's/"A": [0-9.]*/"A": 2.25/' -e 's/"tau1": [0-9.]*/"tau1": 66.2/' \
  <(awk '/"model": \{/,/^  \}/' m.json | sed '1s/.*/{/; $s/.*/}/') >plant.json
grep -q '"A": 2.25' plant.json || fail "plant file: $(head -3 plant.json)"
expect_ok "$FES" control "${knee[@]}" --plant plant.json --ref-angle 60@2000,45@2000 \
  --controller nmpc --json mm.json -o mm.csv
grep -o '"max_abs_err_last500_deg": [-0-9.e+]*' mm.json | awk '{if ($2 >= 3) bad = 1} END {exit bad}' ||
  fail "mismatched plant: $(grep max_abs_err_last500 mm.json)"

# fes tune tunes the NMPC's weights on the angle loop (deg^2)
expect_ok "$FES" tune --controller nmpc "${knee[@]}" --ref-angle 60@1000 --iters 2 --swarm 2 --json tn.json
[[ -n $(json_top tn.json mse_deg2) ]] || fail "no mse_deg2 in fes tune --controller nmpc's JSON"

# refusals: exit 2, one line, no output file
for row in "--model ding2003 --controller nmpc --period 25 --ref-angle 60@1000|needs a joint" \
           "--model ding2003 --joint knee --controller nmpc --period 25 --ref-angle 60@1000 --w-rate -1|--w-rate" \
           "--model ding2003 --joint knee --controller nmpc --period 25 --ref-angle 60@1000 --horizon 0|--horizon"; do
  a=${row%|*}
  re=${row#*|}
  rm -f out.csv
  "$FES" control $a -o out.csv >o.txt 2>e.txt
  st=$?
  [[ $st -eq 2 ]] || fail "$a: exit $st"
  [[ $(wc -l <e.txt) -eq 1 ]] && grep -q -- "$re" e.txt || fail "$a: stderr $(cat e.txt)"
  no_file out.csv
done
finish
