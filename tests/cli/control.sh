# fes control: the paper's loop against an independent rk8pd closed loop,
# the law and the plant checked separately where alpha chatters at 0, the
# layout of both CSVs and the JSON, the default limits, noise by seed, gain
# files, help, and every bad input exiting 2 with one line and no file.
source "$(dirname "$0")/lib.bash"

G=0.0935,0.0012,0.1511
paper=(--alpha-max 1e9 --anti-windup none --derivative error)

# below A B: A < B as numbers.
below() { awk -v a="$1" -v b="$2" 'BEGIN{exit !(a < b)}'; }

# --- the acceptance check: 120 and 150 N within 1e-3 N of rk8pd ---
for v in 120 150; do
  expect_ok "$FES" control --model paper --gains $G --period 20 --ref $v@1000 "${paper[@]}" -o t.csv
  "$REFSIM" control paper $G 20 1e9 $v@1000 >r.csv || fail "refsim control $v"
  [[ $(wc -l <t.csv) -eq $(wc -l <r.csv) ]] || fail "$v N: $(wc -l <t.csv) rows vs $(wc -l <r.csv)"
  err=$(max_abs_diff t.csv r.csv 3 2)
  below "$err" 1e-3 || fail "$v N: max |F - rk8pd closed loop| = $err N"
done

# --- 80 N and the staircase: the law on our force, the plant on our alphas ---
for ref in 80@1000 80@1000,130@1000,180@1000; do
  expect_ok "$FES" control --model paper --gains $G --period 20 --ref $ref "${paper[@]}" -o t.csv --pulses p.csv
  # Eq. 8 with e(-1) = 0, alpha = max(u, 0); and e = ref(t_k) - force at the pulse.
  awk -F, -v kp=0.0935 -v ki=0.0012 -v kd=0.1511 '
    NR == FNR { if (FNR > 1) ref[$1] = $2; next }
    FNR == 1 { next }
    { e = $4; s += e; u = kp * e + ki * s + kd * (e - ep); ep = e; a = u > 0 ? u : 0
      d = $5 - a; if (d < 0) d = -d; tol = 1e-12 * (u > 1 || u < -1 ? (u < 0 ? -u : u) : 1)
      if (d > tol) { printf "pulse %s: alpha %s, Eq. 8 gives %.17g\n", $1, $5, a; bad = 1 }
      r = ref[$2] - $3 - e; if (r < 0) r = -r; if (r > 1e-9) { printf "pulse %s: e != ref - F\n", $1; bad = 1 }
      if ($5 == 0) zeros++ }
    END { if (zeros < 3) { print "no chatter at alpha = 0?"; bad = 1 }; exit bad }' t.csv p.csv ||
    fail "$ref: the control law does not hold on our own force"
  { echo "t_ms,alpha"; tail -n +2 p.csv | cut -d, -f2,5; } >pp.csv
  end=$(tail -1 t.csv | cut -d, -f1)
  "$REFSIM" paper file:pp.csv "$end" >r.csv || fail "refsim plant $ref"
  err=$(max_abs_diff t.csv r.csv 3 2)
  below "$err" 1e-4 || fail "$ref: our alphas on rk8pd give |F - ours| = $err N"
done

# --- layout ---
expect_ok "$FES" control --model paper --gains $G --period 20 --ref 80@1000,130@1000 -o t.csv --pulses p.csv --json m.json
[[ $(head -1 t.csv) == "t_ms,ref_n,force_n,alpha,current_ma,stim" ]] || fail "trace header: $(head -1 t.csv)"
[[ $(head -1 p.csv) == "k,t_ms,force_n,error_n,alpha,current_ma,voltage_v,width_us" ]] || fail "pulses header: $(head -1 p.csv)"
[[ $(wc -l <t.csv) -eq 2002 ]] || fail "trace rows: $(wc -l <t.csv)"
[[ $(wc -l <p.csv) -eq 101 ]] || fail "pulse rows: $(wc -l <p.csv)"
[[ $(tail -1 p.csv | cut -d, -f1,2) == "99,1980" ]] || fail "last pulse: $(tail -1 p.csv)"
[[ $(sed -n 2p p.csv | cut -d, -f5,6) == "2.6000000000000001,130" ]] || fail "default first pulse: $(sed -n 2p p.csv)"
[[ $(awk -F, '$1 == 1000 {print $2}' t.csv) == 130 ]] || fail "the reference at 1000 ms is not the new step"
[[ $(awk -F, '$1 == 999 {print $2}' t.csv) == 80 ]] || fail "the reference at 999 ms"
awk -F, 'NR > 1 && $7 != "" {exit 1}' p.csv || fail "voltage_v must be empty without --volts-per-ma"
# the JSON: keys, and the MSE of the trace
for k in mse rmse iae alpha_min alpha_max steps fault Kp Ki Kd provenance; do
  grep -q "^  \"$k\": " m.json || fail "JSON lacks $k"
done
for k in t_ms ref_n overshoot_pct settle_ms; do
  [[ $(grep -c "^      \"$k\": " m.json) -eq 2 ]] || fail "JSON steps lack $k"
done
mse=$(awk -F, 'NR > 1 {d = $2 - $3; s += d * d; n++} END {printf "%.17g", s / n}' t.csv)
awk -v a="$mse" -v b="$(json_top m.json mse)" 'BEGIN{d = a - b; exit !(d < 1e-9 * b && -d < 1e-9 * b)}' ||
  fail "JSON mse $(json_top m.json mse) vs trace $mse"
[[ $(json_top m.json fault) == null ]] || fail "fault: $(json_top m.json fault)"
grep -q '"model": "paper"' m.json || fail "provenance lacks the model"
# the paper's first pulse: the derivative kick, 19.664 (983.2 mA)
expect_ok "$FES" control --model paper --gains $G --period 20 --ref 80@1000 "${paper[@]}" -o t.csv --pulses p.csv
awk -F, 'NR == 2 {exit !($5 - 19.664 < 1e-12 && 19.664 - $5 < 1e-12 && $6 - 983.2 < 1e-9 && 983.2 - $6 < 1e-9)}' p.csv ||
  fail "paper first pulse: $(sed -n 2p p.csv)"
# voltage and charge when asked
expect_ok "$FES" control --model paper --gains $G --period 20 --ref 80@200 --volts-per-ma 0.01 --pulse-width 500 -o t.csv --pulses p.csv --json m.json
awk -F, 'NR > 1 {d = $7 - $6 * 0.01; if (d > 1e-12 || d < -1e-12) exit 1}' p.csv || fail "voltage_v != current x 0.01"
[[ $(json_top m.json charge_per_pulse_max_uc) == 65.0 ]] || fail "130 mA x 500 us: $(json_top m.json charge_per_pulse_max_uc) uC"
# standard output by default
expect_ok "$FES" control --model paper --gains $G --period 20 --ref 80@100
[[ $(wc -l <out.txt) -eq 102 ]] || fail "stdout rows: $(wc -l <out.txt)"
# a gain file gives the same as the triple; /dev/null stays a device
printf '{"Kp": 0.0935, "Ki": 0.0012, "Kd": 0.1511, "other": [1]}\n' >g.json
expect_ok "$FES" control --model paper --gains g.json --period 20 --ref 80@300 -o a.csv
expect_ok "$FES" control --model paper --gains $G --period 20 --ref 80@300 -o b.csv
cmp -s a.csv b.csv || fail "a gain file and the triple differ"
expect_ok "$FES" control --model paper --gains $G --period 20 --ref 80@100 -o /dev/null --json /dev/null
[[ -c /dev/null ]] || fail "/dev/null is no longer a device"

# --- no alpha outside [0, alpha_max] with the default limits, ever ---
for opts in "paper --ref 80@1000" "paper --ref 150@1000 --anti-windup backcalc" \
            "paper --ref 80@1000,130@1000,180@1000 --derivative error" "paper --ref 300@500 --noise 10 --seed 3" \
            "paper --ref 120@500 --delay 2 --rate-max 0.5" "hmed2018 --ref 100@500" "ding2003 --ref 250@500 --i-max 90"; do
  # shellcheck disable=SC2086 # word splitting of $opts is intended
  expect_ok "$FES" control --gains 0.5,0.05,0.5 --period 20 --model $opts -o t.csv --pulses p.csv --json m.json
  amax=$(json_in m.json settings alpha_max)
  awk -F, -v m="$amax" 'NR > 1 && ($4 < 0 || $4 > m) {exit 1}' t.csv || fail "$opts: trace alpha outside [0, $amax]"
  awk -F, -v m="$amax" 'NR > 1 && ($5 < 0 || $5 > m || $6 > 130) {exit 1}' p.csv || fail "$opts: pulse alpha outside [0, $amax]"
  awk -v a="$(json_top m.json alpha_max)" -v m="$amax" 'BEGIN{exit !(a <= m)}' || fail "$opts: JSON alpha_max"
done

# --- noise: reproducible by seed, on the measurement only ---
expect_ok "$FES" control --model paper --gains $G --period 20 --ref 90@500 --noise 2 --seed 5 -o a.csv --pulses pa.csv
expect_ok "$FES" control --model paper --gains $G --period 20 --ref 90@500 --noise 2 --seed 5 -o b.csv --pulses pb.csv
cmp -s a.csv b.csv && cmp -s pa.csv pb.csv || fail "same seed, different output"
expect_ok "$FES" control --model paper --gains $G --period 20 --ref 90@500 --noise 2 --seed 6 -o b.csv --pulses pb.csv
cmp -s pa.csv pb.csv && fail "another seed gave the same measurements"

# --- help ---
expect_ok "$FES" control --help
grep -q "usage: fes control" out.txt || fail "help text"
grep -q -- "--volts-per-ma" out.txt || fail "help lacks --volts-per-ma"
expect_ok "$FES" help control

# --- bad inputs: exit 2, one line, no file ---
base=(--model paper --period 20 --ref 80@100)
echo '{"Kp": 0.1, "Ki": 0.001}' >nokd.json
echo '{"Kp": -0.1, "Ki": 0.001, "Kd": 0}' >neg.json
echo '{"Kp": "a", "Ki": 0.001, "Kd": 0}' >text.json
for gains in -1,0,0 0,-0.5,0 nan,0,0 1,2 1,2,3,4 1,,3 abc nope.json nokd.json neg.json text.json; do
  expect_fail 2 "gains|Kp|Ki|Kd|nope" -- "$FES" control "${base[@]}" --gains "$gains" -o bad.csv --pulses badp.csv --json bad.json
  no_file bad.csv; no_file badp.csv; no_file bad.json
done
for ref in "" 80 80@ -5@100 80@0 80@-1 nan@100 80@inf 80@100, ,80@100 file:nope.csv 80@100,file:x; do
  expect_fail 2 "ref|nope" -- "$FES" control --model paper --gains $G --period 20 --ref "$ref" -o bad.csv
  no_file bad.csv
done
printf 't_ms,ref_n\n0,10\n50,-3\n' >negref.csv
expect_fail 2 "negref.csv:3:.*-3" -- "$FES" control --model paper --gains $G --period 20 --ref file:negref.csv -o bad.csv
bad_opts=("--period 0" "--period -20" "--period abc" "--period nan" "--alpha-max 0" "--alpha-max -1" "--alpha-max nan"
          "--alpha-min 3" "--alpha-max 1 --alpha-min 2" "--alpha-min -1" "--anti-windup foo" "--derivative foo"
          "--i-ident 0" "--i-max -3" "--i-max 0" "--delay 6" "--volts-per-ma 0" "--pulse-width -1" "--noise -1"
          "--kb 2" "--kb 0" "--rate-max -1" "--soft-start x" "--dt 0" "--seed -1" "--bogus 1")
for opt in "${bad_opts[@]}"; do
  # shellcheck disable=SC2086 # word splitting of $opt is intended
  expect_fail 2 "period|alpha|anti-windup|derivative|i-ident|i-max|delay|volts|pulse-width|noise|kb|rate|soft|dt|seed|unknown" -- \
    "$FES" control --model paper --gains $G --ref 80@100 --period 20 $opt -o bad.csv
  no_file bad.csv
done
expect_fail 2 "given twice" -- "$FES" control "${base[@]}" --gains $G --period 20 -o bad.csv
expect_fail 2 "required" -- "$FES" control --model paper --period 20 --ref 80@100 -o bad.csv
expect_fail 2 "required" -- "$FES" control --model paper --gains $G --period 20 -o bad.csv
expect_fail 2 "required" -- "$FES" control --gains $G --period 20 --ref 80@100 -o bad.csv
expect_fail 2 "required" -- "$FES" control --model paper --gains $G --ref 80@100 -o bad.csv
expect_fail 2 "neither a preset" -- "$FES" control --model nosuch --gains $G --period 20 --ref 80@100 -o bad.csv
expect_fail 2 "both write to" -- "$FES" control "${base[@]}" --gains $G -o same.csv --pulses same.csv
expect_fail 2 "both write to" -- "$FES" control "${base[@]}" --gains $G --pulses -
expect_fail 2 "cannot create" -- "$FES" control "${base[@]}" --gains $G -o /nonexistent/x.csv
no_file bad.csv; no_file same.csv
echo keep >keep.csv
expect_fail 2 "ref" -- "$FES" control --model paper --gains $G --period 20 --ref banana -o keep.csv
[[ $(cat keep.csv) == keep ]] || fail "keep.csv was changed"
# The outputs commit together or not at all: a write error on one (a full
# device) leaves none of the others, and an existing one keeps its bytes.
if [[ -w /dev/full ]]; then
  expect_fail 1 "/dev/full: write error" -- "$FES" control --model paper --gains $G --period 20 --ref 80@100 -o full_a.csv --pulses full_p.csv --json /dev/full
  no_file full_a.csv
  no_file full_p.csv
  expect_fail 1 "/dev/full: write error" -- "$FES" control --model paper --gains $G --period 20 --ref 80@100 -o keep.csv --json /dev/full
  [[ $(cat keep.csv) == keep ]] || fail "keep.csv was changed by a failed commit"
  ls ./*.tmp.* >/dev/null 2>&1 && fail "a temporary file was left: $(ls ./*.tmp.*)"
fi
finish
