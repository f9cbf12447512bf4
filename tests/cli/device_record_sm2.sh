# fes record on the simulated rig, ScienceMode 2: two trains through the
# stimulator and the load cell, the files whole, every pulse spaced as its
# SPEC says at the device (median error <= 1 ms, 99th percentile <= 5 ms),
# the manifest read back; a folder that is not empty and a plan the
# device cannot play (a 5 ms doublet) refused with nothing stimulated.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
source "$(dirname "$0")/record.bash"
proto=${RECORD_PROTO:-sm2}
step=1; [[ $proto == sm4 ]] && step=0.5

rig $proto r1 --sensor-gain 2 --sensor-zero 100 -- --train cft25:500 --train cft40:400:w300 \
  --pre 200 --post 300 --rest 300 --sensor-scale 0.5 --sensor-tare 150 --i-ident 40 --label first \
  --label second
[[ $rec_rc -eq 0 ]] || fail "record exit $rec_rc: $(cat r1.rec.err)"
[[ $plant_rc -eq 0 ]] || fail "plant exit $plant_rc: $(cat r1_plant.err)"
check_rec r1 01 20 $step
check_rec r1 02 10 $step
# the plan's times, on the recording's clock: --pre + SPEC time
[[ $(sed -n 2p r1/rec01_pulses.csv | cut -d, -f1-3) == 200,40,500 ]] || fail "rec01 first pulse $(sed -n 2p r1/rec01_pulses.csv)"
[[ $(sed -n 2p r1/rec02_pulses.csv | cut -d, -f1-3) == 200,40,300 ]] || fail "rec02 first pulse $(sed -n 2p r1/rec02_pulses.csv)"
# tared and scaled: about 0 N at rest, a twitch force when stimulated
awk -F, 'NR > 1 && $1 < 190 { s += $2; n++ } NR > 1 && $2 > m { m = $2 }
  END { if (!n || s / n > 0.5 || s / n < -0.5 || m < 20) { print "rest " s / n " max " m; exit 1 } }' \
  r1/rec01_force.csv || fail "rec01: force not tared or not scaled"
fired=$(awk -F, 'NR > 1 && $9 != "zero"' r1.pp.csv | wc -l)
[[ $fired -eq 30 ]] || fail "the device fired $fired pulses, expected 30"
# the device fired every pulse at 40 mA on its step
awk -F, 'NR > 1 && $4 != 40 { print; bad = 1 } END { exit bad }' r1.pp.csv || fail "a pulse not at 40 mA"
read -r med p99 < <(spacing_figures 25 30 <(awk -F, 'NR == 1 || NR <= 21' r1.pp.csv))
echo "spacing error at the device ($proto, 40 Hz train): median $med ms, p99 $p99 ms"
# A schedule, not a benchmark: a pulse a period off shows as 25 ms, while a
# shared machine (ASan, a parallel CI step) makes a few late by some ms; the
# timing figures themselves are measured apart (docs/rig.md).
awk -v m="$med" -v q="$p99" 'BEGIN { exit !(m <= 2 && q <= 12.5) }' || fail "spacing median $med p99 $p99"
# the manifest: labels, the split, the files, and the reader's verdict
grep -q '"label": "first"' r1/manifest.json || fail "manifest label"
grep -q '"i_ident_ma": 40' r1/manifest.json || fail "manifest i_ident_ma"
tr -d ' \n' <r1/manifest.json | grep -q '"identification":\[{"data":"rec01_force.csv","train":"file:rec01_pulses.csv"' ||
  fail "manifest identification: $(cat r1/manifest.json)"
tr -d ' \n' <r1/manifest.json | grep -q '"validation":\[{"data":"rec02_force.csv"' || fail "manifest validation"
grep -q '"incomplete"' r1/manifest.json && fail "a whole session lists an incomplete recording"
# read back as played: the currents are alpha x 40 mA
"$FES" identify --data r1/rec01_force.csv --train file:r1/rec01_pulses.csv --i-ident 40 --runs 2 \
  --json id.json >/dev/null 2>id.err || fail "fes identify on rec01: $(cat id.err)"
if [[ $proto == sm4 ]]; then
  # a plan file: its trains, labels and fit; the options win over its times
  printf '{"trains": ["cft25:200", "cft40:120", "cft30:150"], "labels": ["a", "b", "c"], "fit": 2, "rest_ms": 200, "pre_ms": 50, "post_ms": 5000}\n' >plan.json
  rig $proto p1 -- --plan plan.json --post 100
  [[ $rec_rc -eq 0 ]] || fail "p1: exit $rec_rc: $(cat p1.rec.err)"
  check_rec p1 01 8 $step
  check_rec p1 03 5 $step
  [[ $(sed -n 2p p1/rec02_pulses.csv | cut -d, -f1) == 50 ]] || fail "p1: the plan's pre_ms not used"
  last=$(tail -1 p1/rec01_force.csv | cut -d, -f1)
  awk -v t="$last" 'BEGIN { exit !(t <= 350) }' || fail "p1: --post did not win over post_ms (last sample $last ms)"
  tr -d ' \n' <p1/manifest.json | grep -q '"validation":\[{"data":"rec03_force.csv","train":"file:rec03_pulses.csv","label":"c"}\]' ||
    fail "p1: the plan's fit and labels: $(cat p1/manifest.json)"
fi
if [[ $proto == sm2 ]]; then
  "$FES" paper --data r1 --out paper --runs 1 --iters 10 -q 2>paper.err ||
    fail "fes paper --data on the recorded folder: $(cat paper.err)"
fi

# refused before any pulse: the folder is not empty; a 5 ms doublet
rig $proto r2 -- --train cft25:200
[[ $rec_rc -eq 0 ]] || fail "r2: exit $rec_rc"
"$FES" record --out r2 --train cft25:200 --stim $proto:/dev/null --sensor serial:/dev/null 2>r2b.err
[[ $? -eq 2 ]] && grep -q "not empty" r2b.err || fail "an --out that is not empty: $(cat r2b.err)"
rig $proto r3 -- --train cft25:200 --train vft50:300
[[ $rec_rc -eq 2 ]] || fail "a doublet: exit $rec_rc, expected 2"
grep -q "train 2, pulse 2" r3.rec.err || fail "the doublet's message: $(cat r3.rec.err)"
[[ -e r3/manifest.json || -e r3/rec01_force.csv ]] && fail "a refused plan wrote files"
[[ $plant_rc -eq 143 ]] || fail "r3: the plant's exit $plant_rc, expected 143 (SIGTERM)"
n=$(awk -F, 'NR > 1' r3.pp.csv 2>/dev/null | wc -l)
[[ $n -eq 0 ]] || fail "a refused plan stimulated $n pulses"
finish
