# Nothing recorded is lost: a device fault in the middle of the second
# train leaves the first recording whole and the second as .partial under
# "incomplete" with its reason, no pulse after the fault, exit 3; a sensor
# that falls silent trips the force watchdog (exit 3, the partial kept); a
# sensor that writes garbage lines has them counted and never used; SIGINT
# stops the session with exit 130.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
source "$(dirname "$0")/record.bash"

# the device fails at plant time 2300 ms: inside the second train
# (recording 1 ends about 1.3 s after the plant's start, train 2 runs
# about 1.8-3.3 s)
rig sm2 f1 --stim-fault electrode@2300 -- --train cft25:500 --train cft25:1500 --pre 200 \
  --post 300 --rest 300
[[ $rec_rc -eq 3 ]] || fail "f1: exit $rec_rc, expected 3: $(cat f1.rec.err)"
grep -q "electrode" f1.rec.err || fail "f1: the device's error not named: $(cat f1.rec.err)"
check_rec f1 01 20 1
[[ -e f1/rec02_force.csv || -e f1/rec02_pulses.csv ]] && fail "f1: an interrupted recording written as whole"
[[ -s f1/rec02_force.partial.csv && -s f1/rec02_pulses.partial.csv ]] || fail "f1: no partial files"
n=$(($(wc -l <f1/rec02_pulses.partial.csv) - 1))
((n > 0 && n < 60)) || fail "f1: $n pulses in the partial recording"
tr -d ' \n' <f1/manifest.json | grep -q '"identification":\[{"data":"rec01_force.csv"' || fail "f1: rec01 not in the manifest"
tr -d ' \n' <f1/manifest.json | grep -q '"incomplete":\[{"data":"rec02_force.partial.csv","train":"file:rec02_pulses.partial.csv","label":"cft25:1500","reason":"stimulator:' ||
  fail "f1: incomplete: $(cat f1/manifest.json)"
awk -F, 'NR > 1 && $3 > 2321 && $9 != "zero" { print "fired at " $3; bad = 1 } END { exit bad }' f1.pp.csv ||
  fail "f1: the device fired after the fault"

# a fake load cell on a pseudo-terminal: MODE silent (readings for 600 ms,
# then nothing) or garbage (a bad line after every reading)
fake_sensor() {
  python3 - "$1" "$2" <<'PY' &
import os, pty, sys, time, tty
link, mode = sys.argv[1], sys.argv[2]
m, s = pty.openpty()
tty.setraw(s)
os.symlink(os.ttyname(s), link)
os.set_blocking(m, False)
t0 = time.monotonic()
while time.monotonic() - t0 < 8:
    t = time.monotonic() - t0
    if not (mode == "silent" and t > 0.6):
        try:
            os.write(m, b"  +12.5\r\n" if mode == "garbage" else b"3\n")
            if mode == "garbage":
                os.write(m, b"ERR overload\n")
        except BlockingIOError:
            pass
    time.sleep(0.001)
os.unlink(link)
PY
  pids+=($!)
  wait_link "$1"
}

# rig_fake MODE NAME [record options]: the plant's stimulator, the fake sensor
rig_fake() {
  local mode=$1 name=$2; shift 2
  fake_sensor "$SCRATCH/$name.fake" "$mode"
  start_bg "${name}_plant" "$FES" plant --model paper --stim-device sm4 --stim-link "$SCRATCH/$name.stim" \
    --sensor-link "$SCRATCH/$name.load" --pulses "$SCRATCH/$name.pp.csv"
  wait_link "$SCRATCH/$name.stim"
  "$FES" record --out "$name" --stim "sm4:$SCRATCH/$name.stim" --sensor "serial:$SCRATCH/$name.fake" "$@" \
    2>"$name.rec.err"
  rec_rc=$?
  local pv="${name}_plant_pid"
  wait_pid "${!pv}" 10
}

rig_fake silent w1 --train cft25:1500 --pre 100 --post 100 --watchdog 100
[[ $rec_rc -eq 3 ]] || fail "w1: exit $rec_rc, expected 3: $(cat w1.rec.err)"
grep -q "force watchdog" w1.rec.err || fail "w1: $(cat w1.rec.err)"
grep -q '"reason": "force watchdog' w1/manifest.json || fail "w1: the reason in the manifest: $(cat w1/manifest.json)"
[[ -s w1/rec01_force.partial.csv ]] || fail "w1: no partial force"
n=$(awk -F, 'NR > 1 && $9 != "zero"' w1.pp.csv | wc -l)
((n < 40)) || fail "w1: $n pulses fired after the sensor fell silent"

rig_fake garbage g1 --train cft25:300 --pre 100 --post 100
[[ $rec_rc -eq 0 ]] || fail "g1: exit $rec_rc: $(cat g1.rec.err)"
bad=$(tr -d ' \n' <g1/manifest.json | sed -n 's/.*"sensor_bad_lines":\([0-9]*\).*/\1/p')
((bad > 100)) || fail "g1: $bad bad lines counted"
awk -F, 'NR > 1 && $2 != 12.5 { print; bad = 1 } END { exit bad }' g1/rec01_force.csv || fail "g1: a bad line used"

# SIGINT during the first train: the stop, exit 130, the partial kept
start_bg s1_plant "$FES" plant --model paper --stim-device sm2 --stim-link "$SCRATCH/s1.stim" \
  --sensor-link "$SCRATCH/s1.load"
wait_link "$SCRATCH/s1.stim"
wait_link "$SCRATCH/s1.load"
start_bg s1_rec "$FES" record --out s1 --stim "sm2:$SCRATCH/s1.stim" --sensor "serial:$SCRATCH/s1.load" \
  --train cft25:3000 --pre 100
sleep 1.5
kill -INT "$s1_rec_pid"
wait_pid "$s1_rec_pid" 5
[[ $rc -eq 130 ]] || fail "s1: exit $rc, expected 130: $(cat s1_rec.err)"
grep -q '"reason": "signal 2"' s1/manifest.json || fail "s1: $(cat s1/manifest.json)"
wait_pid "$s1_plant_pid" 5
[[ $rc -eq 0 ]] || fail "s1: the plant did not see the stop (exit $rc)"
finish
