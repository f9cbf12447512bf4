# Fatigue on the command line: a five-minute session in the simulate CSV
# (its fatigue columns), fatigue and recruitment against an independent
# rk8pd solution (both R0 rules, DFT, currents), and `fes identify` on a
# synthetic fatiguing recording recovering a subject that is not the start.
source "$(dirname "$0")/lib.bash"

below() { awk -v a="$1" -v b="$2" 'BEGIN{exit !(a < b)}'; }
# repeat N SEGMENT: SEGMENT N times, joined by commas
repeat() { local s=$2; for ((i = 1; i < $1; i++)); do s+=",$2"; done; echo "$s"; }

# --- a five-minute session, 1 s on / 1 s off CFT30 ---
five=$(repeat 150 cft30:1000,rest:1000)
expect_ok "$FES" simulate --model ding2003-fatigue --train "$five" -o s.csv
[[ $(head -1 s.csv) == "t_ms,cn,force_n,a_n_per_ms,tau1_ms,km" ]] || fail "header: $(head -1 s.csv)"
[[ $(wc -l <s.csv) -eq 300002 ]] || fail "rows: $(wc -l <s.csv)"
[[ $(tail -1 s.csv | cut -d, -f1) == 300000 ]] || fail "last row: $(tail -1 s.csv)"
# A falls, tau1 and Km rise, and recover a little in every rest
awk -F, 'NR == 2 {a0 = $4; t0 = $5; k0 = $6} END {exit !($4 < 0.5 * a0 && $5 > t0 && $6 > k0)}' s.csv ||
  fail "the states did not fatigue: $(sed -n 2p s.csv) -> $(tail -1 s.csv)"
a1=$(awk -F, '$1 == 101000 {print $4}' s.csv) a2=$(awk -F, '$1 == 101999 {print $4}' s.csv)
below "$a1" "$a2" || fail "A does not recover during a rest: $a1 -> $a2"

# --- against rk8pd: a subject with fatigue, both R0 rules; DFT; currents ---
cat >subj.json <<'JSON'
{"params": {"A": 2.5, "tau1": 60, "tau2": 100, "Km": 0.15, "tau_c": 20},
 "fatigue": {"alpha_A": -6e-7, "alpha_tau1": 1.5e-5, "alpha_Km": 3e-8, "tau_fat": 90000,
             "r0_follows_km": RULE}}
JSON
sed 's/RULE/true/' subj.json >follow.json
sed 's/RULE/false/' subj.json >fixed.json
cat >both.json <<'JSON'
{"params": {"A": 1.755, "tau1": 68.32, "tau2": 102.2, "Km": 0.5631, "tau_c": 20},
 "fatigue": {}, "recruitment": {}}
JSON
{ echo "t_ms,current_ma"; for i in $(seq 0 299); do echo "$((i * 40)),$((10 + (i % 50) * 3))"; done; } >ramp.csv
check() { # MODEL SPEC
  expect_ok "$FES" simulate --model "$1" --train "$2" -o f.csv
  "$REFSIM" "$1" "$2" >r.csv || fail "refsim $1"
  [[ $(wc -l <f.csv) -eq $(wc -l <r.csv) ]] || fail "$1: $(wc -l <f.csv) rows vs $(wc -l <r.csv)"
  local e; e=$(max_abs_diff f.csv r.csv 3 2)
  below "$e" 1e-4 || fail "$1 ${2:0:40}: max |F - rk8pd| = $e N"
}
check follow.json "$(repeat 10 cft30:1000,rest:1000)"
check fixed.json "$(repeat 10 cft30:1000,rest:1000)"
check follow.json "$(repeat 8 dft50:800,rest:700)"
check both.json file:ramp.csv,rest:1000

# --- identification from a 20 s fatiguing recording ---
twenty=$(repeat 10 cft30:1000,rest:1000)
expect_ok "$FES" simulate --model follow.json --train "$twenty" --noise 2 --seed 7 -o rec.csv
expect_ok "$FES" identify --data rec.csv --train "$twenty" --model ding2003-fatigue \
  --free A,tau1,tau2,Km,alpha_A,alpha_tau1,alpha_Km,tau_fat --runs 3 --threads 1 --json id.json -q
# every estimate within 4 standard errors of the truth (seed 7 is an unlucky
# draw: tau1 lands 3.5 of them off; over 12 seeds the estimates spread by
# 0.9 to 1.4 standard errors, docs/study.md), the force parameters within 3 %
for pair in A:2.5 tau1:60 tau2:100 Km:0.15 alpha_A:-6e-7 alpha_tau1:1.5e-5 alpha_Km:3e-8 \
  tau_fat:90000; do
  k=${pair%%:*} v=${pair#*:}
  case $k in alpha_* | tau_fat) got=$(json_in id.json fatigue "$k") ;; *) got=$(json_in id.json params "$k") ;; esac
  se=$(json_in id.json se "$k")
  awk -v g="$got" -v t="$v" -v s="$se" 'BEGIN{d = g - t; if (d < 0) d = -d; exit !(s > 0 && d < 4 * s)}' ||
    fail "$k = $got, truth $v, se $se"
  case $k in A | tau1 | tau2 | Km)
    awk -v g="$got" -v t="$v" 'BEGIN{d = (g - t) / t; if (d < 0) d = -d; exit !(d < 0.03)}' ||
      fail "$k = $got, truth $v: more than 3 % off" ;;
  esac
done
G=$(json_top id.json G)
awk -v g="$G" 'BEGIN{exit !(g > 3.6 && g < 4.4)}' || fail "G = $G, the noise floor is 4 N^2"
finish
