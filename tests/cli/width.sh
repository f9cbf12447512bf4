# Pulse width (Ding 2007) on the command line: `fes simulate` of width
# models against the independent rk8pd reference (tests/tools/refsim.c, the
# width term written out in tests/ref_ding.c) on constant, ramped and
# alternating widths and a fatiguing session; the refusals.
source "$(dirname "$0")/lib.bash"

below() { awk -v a="$1" -v b="$2" 'BEGIN{exit !(a < b)}'; }
repeat() { local s=$2; for ((i = 1; i < $1; i++)); do s+=",$2"; done; echo "$s"; }

check() { # MODEL SPEC
  expect_ok "$FES" simulate --model "$1" --train "$2" -o f.csv
  "$REFSIM" "$1" "$2" >r.csv || fail "refsim $1"
  [[ $(wc -l <f.csv) -eq $(wc -l <r.csv) ]] || fail "$1: $(wc -l <f.csv) rows vs $(wc -l <r.csv)"
  local e; e=$(max_abs_diff f.csv r.csv 3 2)
  below "$e" 1e-4 || fail "$1 ${2:0:40}: max |F - rk8pd| = $e N"
}
{ echo "t_ms,width_us"; for i in $(seq 0 79); do echo "$((i * 25)),$((20 + i * 6))"; done; } >ramp.csv
{ echo "t_ms,alpha,width_us"; for i in $(seq 0 59); do echo "$((i * 30)),1,$((i % 2 ? 450 : 160))"; done; } >alt.csv
check ding2007 cft30:1000:w500,rest:500,cft50:1000:w250,rest:500,vft25:800:w350,rest:300
check ding2007 file:ramp.csv,rest:500
check ding2007 file:alt.csv,rest:500
check ding2007-fatigue "$(repeat "$(scaled 10 2)" cft30:1000:w300,rest:1000)"
cat >w.json <<'JSON'
{"params": {"tau1": 55, "tau2": 20, "Km": 0.2, "tau_c": 15},
 "width": {"a_scale": 3.5, "pd0_us": 90, "pdt_us": 150}}
JSON
check w.json cft40:1000:w200,rest:300,dft60:600:w400

# the force rises with the width; at or below pd0 there is none
expect_ok "$FES" simulate --model ding2007 --train cft30:500:w131 -o z.csv
[[ $(awk -F, 'NR > 1 && $3 != 0' z.csv | wc -l) -eq 0 ]] || fail "force below pd0"
# refusals: a width model needs a width on every pulse; A and width both
expect_fail 2 "pulse 4 at 90 ms" -- "$FES" simulate --model ding2007 --train cft30:90:w300,cft30:90
expect_fail 2 "width must be >= 0" -- "$FES" simulate --model ding2007 --train cft30:90:w-3
{ echo "t_ms,width_us"; echo "0,300"; echo "30,nan"; } >bad.csv
expect_fail 2 "bad.csv" -- "$FES" simulate --model ding2007 --train file:bad.csv
sed 's/"tau1"/"A": 3, "tau1"/' w.json >both.json
expect_fail 2 "a_scale takes A's place" -- "$FES" simulate --model both.json --train cft30:90:w300
[[ ! -e out.csv ]] || fail "partial output"
# a model without a width block ignores widths
"$FES" simulate --model ding2003 --train cft30:500 -o a.csv
"$FES" simulate --model ding2003 --train cft30:500:w50 -o b.csv
cmp -s a.csv b.csv || fail "ding2003 depends on widths"

# --- identification across widths: one --data/--train pair per width ---
args=()
for w in 180 280 450; do
  expect_ok "$FES" simulate --model w.json --train cft30:1000:w$w,rest:500 --noise 2 --seed $w -o d$w.csv
  args+=(--data d$w.csv --train cft30:1000:w$w,rest:500)
done
expect_ok "$FES" identify --model ding2007 "${args[@]}" --free a_scale,tau1,tau2,Km,pd0,pdt \
  --fix tau_c=15 --bounds pd0=20:300 --runs 3 --threads 1 --json id.json -q
for pair in a_scale:3.5 tau1:55 tau2:20 Km:0.2 pd0_us:90 pdt_us:150; do
  k=${pair%%:*} v=${pair#*:}
  case $k in a_scale | pd0_us | pdt_us) got=$(json_in id.json width "$k") ;; *) got=$(json_in id.json params "$k") ;; esac
  se=$(json_in id.json se "$(echo "$k" | sed 's/_us$//')")
  awk -v g="$got" -v t="$v" -v s="$se" 'BEGIN{d = g - t; if (d < 0) d = -d; exit !(s > 0 && d < 4 * s)}' ||
    fail "$k = $got, truth $v, se $se"
done
G=$(json_top id.json G)
awk -v g="$G" 'BEGIN{exit !(g > 3.6 && g < 4.4)}' || fail "G = $G, the noise floor is 4 N^2"
# one width cannot separate a_scale from pd0 and pdt: flagged
"$FES" identify --model ding2007 --data d280.csv --train cft30:1000:w280,rest:500 \
  --free a_scale,tau1,tau2,Km,pd0,pdt --runs 2 --threads 1 >one.txt
grep -Eq '^a_scale .*undetermined' one.txt || fail "a_scale not flagged: $(cat one.txt)"
grep -Eq '^pdt .*undetermined' one.txt || fail "pdt not flagged: $(cat one.txt)"
expect_fail 2 "no width block" -- "$FES" identify --model ding2003 --data d280.csv \
  --train cft30:1000:w280,rest:500 --free A,pd0

# --- control by width ---
expect_ok "$FES" tune --model ding2007 --actuate width --period 25 --ref 60@600,120@600,40@600 \
  --width-min 60 --width-max 400 --current 45 --runs 1 --threads 1 --json g.json
expect_ok "$FES" control --model ding2007 --actuate width --gains g.json --period 25 \
  --ref 60@600,120@600,40@600 --width-min 60 --width-max 400 --current 45 -o t.csv \
  --pulses p.csv --json m.json
[[ $(head -1 p.csv) == "k,t_ms,force_n,error_n,alpha,current_ma,voltage_v,width_us" ]] ||
  fail "pulses header: $(head -1 p.csv)"
awk -F, 'NR > 1 && ($8 < 60 || $8 > 400 || $8 != int($8) || $6 != 45) {exit 1}' p.csv ||
  fail "a width outside [60, 400] us, not whole, or a current not 45 mA"
awk -F, 'NR > 1 && $8 == 400 {hit = 1} END {exit !hit}' p.csv || fail "the 400 us limit is never used"
[[ $(json_in m.json settings actuate) == '"width"' ]] || fail "settings.actuate: $(json_in m.json settings actuate)"
mse=$(json_top m.json mse)
below "$mse" 150 || fail "width loop MSE $mse N^2"
expect_fail 2 "no width block" -- "$FES" control --model paper --actuate width --gains 0.01,0.01,0 \
  --period 25 --ref 60@100
expect_fail 2 "--actuate: 'phase'" -- "$FES" control --model ding2007 --actuate phase --gains 0.01,0.01,0 \
  --period 25 --ref 60@100
expect_fail 2 "--width-min 300 us must be below" -- "$FES" control --model ding2007 --actuate width \
  --gains 0.01,0.01,0 --period 25 --ref 60@100 --width-min 300 --width-max 200
# by current, a width model plays --pulse-width (default 500 us)
expect_ok "$FES" control --model ding2007 --gains 0.005,0.002,0 --period 25 --ref 60@600 --pulses c.csv -o /dev/null
awk -F, 'NR > 1 && $8 != 500 {exit 1}' c.csv || fail "by current, widths are not the 500 us default"
expect_ok "$FES" control --model ding2007 --gains 0.005,0.002,0 --period 25 --ref 60@600 --pulses c.csv \
  --pulse-width 300 -o /dev/null
awk -F, 'NR > 1 && $8 != 300 {exit 1}' c.csv || fail "--pulse-width 300 not played"
"$FES" control --help | grep -q -- "--pulse-width US .*" || fail "control --help lacks --pulse-width"
"$FES" control --help | grep -q "(default 500 us)" || fail "control --help: (default 500 us)"
"$FES" tune --help | grep -q "(default 500 us)" || fail "tune --help: (default 500 us)"
finish
