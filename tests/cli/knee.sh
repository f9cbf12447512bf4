# fes simulate with a knee (--joint, a model's joint block) and with
# Marion's angle factor held at --angle: whole traces against the
# independent rk8pd reference (tests/ref_knee.c), force within 1e-3 N and
# angle within 1e-3 deg (the margins asserted are tighter), and the CSV's
# layout.
source "$(dirname "$0")/lib.bash"

cat >cubic.json <<'JSON'
{"joint": {"type": "knee", "moment_arm_cubic_m": [0.052116, 0.0050376, -0.018346, 0.0046758],
           "theta0_deg": 90, "damping_nms_per_rad": 0.4}}
JSON
spec=vft25:1200,rest:400,cft40:600,rest:300
for model in ding2003 ding2003-fatigue marion2009 marion2009-fatigue; do
  for joint in knee cubic.json; do
    expect_ok "$FES" simulate --model $model --train $spec --joint $joint -o f.csv
    "$REFSIM" knee $model $spec $joint - >ref.csv || fail "refsim $model $joint"
    [[ $(wc -l <f.csv) -eq $(wc -l <ref.csv) ]] || fail "$model $joint: rows"
    ef=$(max_abs_diff f.csv ref.csv 3 2)
    et=$(max_abs_diff f.csv ref.csv 4 3)
    awk -v e="$ef" -v t="$et" 'BEGIN{exit !(e < 3e-4 && t < 1e-4)}' ||
      fail "$model $joint: max errors $ef N, $et deg"
  done
done

# the joint block inside the model file, the same as --joint
cat >mk.json <<'JSON'
{"params": {"A": 3.009, "tau1": 50.957, "tau2": 124.4, "Km": 0.103, "R0": 1.143},
 "joint": {"moment_arm_m": 0.05, "passive_scale": 0.5, "hip_deg": 80, "ankle_deg": 10}}
JSON
expect_ok "$FES" simulate --model mk.json --train cft30:800,rest:500 -o f.csv
"$REFSIM" knee mk.json cft30:800,rest:500 - - >ref.csv
et=$(max_abs_diff f.csv ref.csv 4 3)
awk -v t="$et" 'BEGIN{exit !(t < 1e-4)}' || fail "model's joint block: $et deg"
# --joint replaces the model's block
expect_ok "$FES" simulate --model mk.json --train cft30:800,rest:500 --joint knee -o g.csv
"$REFSIM" knee mk.json cft30:800,rest:500 knee - >ref.csv
et=$(max_abs_diff g.csv ref.csv 4 3)
awk -v t="$et" 'BEGIN{exit !(t < 1e-4)}' || fail "--joint over the block: $et deg"

# layout: the joint's columns, at rest at the start, torque = r F
expect_ok "$FES" simulate --model ding2003 --train cft25:1000 --joint knee -o f.csv
[[ $(head -1 f.csv) == "t_ms,cn,force_n,theta_deg,omega_deg_s,torque_nm" ]] || fail "header: $(head -1 f.csv)"
[[ $(sed -n 2p f.csv) == 0,0,0,77.18789325,0,0 ]] || fail "first row: $(sed -n 2p f.csv)"
awk -F, 'NR > 1 { d = $6 - 0.045 * $3; if (d < 0) d = -d; if (d > 1e-8 * (1 + $6)) bad = 1 } END {exit bad}' f.csv ||
  fail "torque is not 0.045 m x force"
# the knee extends to about 25 deg at ding2003's fused response
min=$(awk -F, 'NR > 1 && (m == "" || $4 < m) {m = $4} END {print m}' f.csv)
awk -v m="$min" 'BEGIN{exit !(m > 5 && m < 30)}' || fail "ding2003 extends the knee to $min deg"
expect_ok "$FES" simulate --model ding2003-fatigue --train cft25:100 --joint knee -o f.csv
[[ $(head -1 f.csv) == "t_ms,cn,force_n,theta_deg,omega_deg_s,torque_nm,a_n_per_ms,tau1_ms,km" ]] ||
  fail "fatigue header: $(head -1 f.csv)"

# Marion held at fixed angles, and its R0 rule
for a in 20 40 65 90 110; do
  expect_ok "$FES" simulate --model marion2009-fatigue --train cft30:1000 --angle $a -o f.csv
  "$REFSIM" knee marion2009-fatigue cft30:1000 - $a >ref.csv
  ef=$(max_abs_diff f.csv ref.csv 3 2)
  awk -v e="$ef" 'BEGIN{exit !(e < 3e-4)}' || fail "marion at $a deg: $ef N"
done
[[ $(head -1 f.csv) == "t_ms,cn,force_n,a_n_per_ms,tau1_ms,km" ]] || fail "held header: $(head -1 f.csv)"
expect_ok "$FES" simulate --model marion2009 --train cft30:1000 -o at_ref.csv
expect_ok "$FES" simulate --model marion2009 --train cft30:1000 --angle 90 -o at_90.csv
cmp -s at_ref.csv at_90.csv || fail "marion2009 without --angle is not at its theta_ref"
cat >mm.json <<'JSON'
{"params": {"A": 1.473, "tau1": 42.98, "tau2": 105.36, "Km": 0.128},
 "angle": {"a": -0.000449, "b": 0.0344}}
JSON
expect_ok "$FES" simulate --model mm.json --train cft30:1000 --angle 40 -o f.csv
expect_ok "$FES" simulate --model marion2009 --train cft30:1000 --angle 40 -o g.csv
cmp -s f.csv g.csv || fail "a file's angle block without R0 is not marion2009 (R0 = Km + 1.168)"

# Veltink 1992 (with Riener's fitness), the segments' current over their
# whole durations, isometric and driving the knee, in and beyond the clamp
vspec=cft30:1000,rest:500,vft25:700,dft40:600,rest:200
for model in veltink1992 veltink1992-riener; do
  for joint in - knee cubic.json; do
    for i in 50 80 10; do
      jopt=(); [[ $joint != - ]] && jopt=(--joint $joint)
      expect_ok "$FES" simulate --model $model --train $vspec "${jopt[@]}" --i-ident $i -o f.csv
      "$REFSIM" veltink $model $vspec $joint $i >ref.csv || fail "refsim veltink $model"
      col=3; [[ $model == *riener ]] && col=4
      ef=$(max_abs_diff f.csv ref.csv $col 2)
      et=0
      [[ $joint != - ]] && et=$(max_abs_diff f.csv ref.csv $((col + 1)) 3)
      awk -v e="$ef" -v t="$et" 'BEGIN{exit !(e < 1e-5 && t < 1e-5)}' ||
        fail "$model $joint $i mA: max errors $ef N, $et deg"
    done
  done
done
expect_ok "$FES" simulate --model veltink1992-riener --train cft30:100 --joint knee -o f.csv
[[ $(head -1 f.csv) == "t_ms,a,mu,force_n,theta_deg,omega_deg_s,torque_nm" ]] || fail "veltink header: $(head -1 f.csv)"
expect_ok "$FES" simulate --model veltink1992 --train cft30:100 -o f.csv
[[ $(head -1 f.csv) == "t_ms,a,force_n" ]] || fail "veltink header: $(head -1 f.csv)"
# a pulse file: each pulse's current until the next pulse, at most one interval
printf 't_ms,current_ma\n0,40\n25,40\n50,40\n' >vp.csv
expect_ok "$FES" simulate --model veltink1992 --train file:vp.csv,rest:200 -o f.csv
a75=$(awk -F, '$1 == 75 {print $2}' f.csv)
a200=$(awk -F, '$1 == 200 {print $2}' f.csv)
awk -v a="$a75" -v b="$a200" 'BEGIN{x = 0.5 * (1 - exp(-75 / 260)); y = x * exp(-125 / 260);
  exit !((a - x)^2 < 1e-18 && (b - y)^2 < 1e-18)}' || fail "pulse file hold: a(75) $a75, a(200) $a200"

# a model without a joint or an angle block: the same bytes as before
expect_ok "$FES" simulate --model ding2003 --train cft25:1000 -o plain.csv
[[ $(head -1 plain.csv) == "t_ms,cn,force_n" ]] || fail "plain header"
finish
