# Nothing recorded is lost when the disk refuses a write in the middle of a
# session: the file-size limit (ulimit -f, SIGXFSZ ignored so write fails
# with EFBIG) lets the first recording through and not the second. fes
# record stops (the zero command, exit 3) naming the write, the first
# recording stays whole and listed in the manifest, no temporary file is
# left, and the stimulator fires nothing after the train.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
source "$(dirname "$0")/record.bash"

# recording 1: 200 + 300 + 300 ms of force (about 800 rows, 24 KB: under
# 40 KiB); recording 2: 3.5 s (about 3500 rows, 105 KB: over it)
(
  trap '' XFSZ
  ulimit -f 40
  rig sm2 w1 -- --train cft25:300 --train cft25:3000 --pre 200 --post 300 --rest 300
  echo "$rec_rc $plant_rc" >w1.rc
)
read -r rec_rc plant_rc <w1.rc
[[ $rec_rc -eq 3 ]] || fail "w1: exit $rec_rc, expected 3: $(cat w1.rec.err)"
grep -q "cannot write the recording" w1.rec.err || fail "w1: the write not named: $(cat w1.rec.err)"
check_rec w1 01 12 1
[[ -e w1/rec02_force.csv || -e w1/rec02_pulses.csv ]] && fail "w1: a recording the disk refused is there"
ls w1 | grep -q '\.tmp' && fail "w1: temporary file left: $(ls w1)"
tr -d ' \n' <w1/manifest.json | grep -q '"identification":\[{"data":"rec01_force.csv"' ||
  fail "w1: rec01 not in the manifest: $(cat w1/manifest.json)"
tr -d ' \n' <w1/manifest.json | grep -q 'rec02' && fail "w1: the manifest names rec02: $(cat w1/manifest.json)"
# the second train ran to its end (the write comes after it) and the device
# fired nothing more: 12 + 120 pulses
n=$(awk -F, 'NR > 1 && $9 != "zero"' w1.pp.csv | wc -l)
[[ $n -eq 132 ]] || fail "w1: the device fired $n pulses, expected 132"
finish
