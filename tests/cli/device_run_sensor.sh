# fes run on the simulated rig with no line peer: the stimulator and the
# load cell on two pseudo-terminals (--stim sm2:A --sensor serial:B). The
# PID completes on the sensor's forces, tared and scaled, and the device
# fires every pulse; a sensor that falls silent trips the watchdog (zero
# current, the stop, exit 3).
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
source "$(dirname "$0")/record.bash"

start_bg r1_plant "$FES" plant --model paper --stim-device sm2 --stim-link "$SCRATCH/r1.stim" \
  --sensor-link "$SCRATCH/r1.load" --pulses "$SCRATCH/r1.pp.csv" --sensor-gain 2 --sensor-zero 100
wait_link "$SCRATCH/r1.stim"
wait_link "$SCRATCH/r1.load"
"$FES" run --model paper --gains $G --period 20 --ref 40@1000 --stim "sm2:$SCRATCH/r1.stim" \
  --sensor "serial:$SCRATCH/r1.load" --sensor-scale 0.5 --sensor-tare 150 -o r1.csv \
  --json r1.json 2>r1.err
[[ $? -eq 0 ]] || fail "r1: fes run exit: $(cat r1.err)"
wait_pid "$r1_plant_pid" 10
[[ $rc -eq 0 ]] || fail "r1: the plant's exit $rc"
grep -q "tare: offset 100 units" r1.err || fail "r1: the tare: $(cat r1.err)"
# the forces are the sensor's: 0 N before the first pulse, then near 40 N
awk -F, 'NR == 2 && ($3 < -0.5 || $3 > 0.5) { print "first " $3; bad = 1 }
  NR > 30 && $16 == "pulse" { s += $3; n++ } END { if (bad || !n || s / n < 30 || s / n > 50) { print "mean " s / n; exit 1 } }' \
  r1.csv || fail "r1: the log's forces are not the sensor's"
n=$(awk -F, 'NR > 1 && $16 == "pulse" && $18 == "ok"' r1.csv | wc -l)
[[ $n -eq 50 ]] || fail "r1: $n pulses logged, expected 50"
fired=$(awk -F, 'NR > 1 && $9 != "zero"' r1.pp.csv | wc -l)
[[ $fired -eq 50 ]] || fail "r1: the device fired $fired pulses"
# the summary names the load cell and how its readings became force
python3 - "$SCRATCH/r1.load" <<'PY' || fail "r1: the JSON's sensor: $(cat r1.json)"
import json, sys
s = json.load(open("r1.json"))["sensor"]
assert s["path"] == sys.argv[1], s
assert s["scale_n_per_unit"] == 0.5 and s["offset_units"] == 100 and s["tare_ms"] == 150, s
assert s["tare_readings"] > 50 and s["readings"] > 1000 and s["bad_lines"] == 0, s
assert s["delay_ms"] == 0 and s["baud"] > 0, s
PY

# a sensor that falls silent 1.2 s after it appears (as record's fake load cell)
python3 - "$SCRATCH/w1.fake" <<'PY' &
import os, pty, sys, time, tty
m, s = pty.openpty()
tty.setraw(s)
os.symlink(os.ttyname(s), sys.argv[1])
os.set_blocking(m, False)
t0 = time.monotonic()
while time.monotonic() - t0 < 5:
    if time.monotonic() - t0 < 1.2:
        try:
            os.write(m, b"3\n")
        except BlockingIOError:
            pass
    time.sleep(0.001)
os.unlink(sys.argv[1])
PY
pids+=($!)
wait_link "$SCRATCH/w1.fake"
start_bg w1_plant "$FES" plant --model paper --stim-device sm2 --stim-link "$SCRATCH/w1.stim" \
  --sensor-link "$SCRATCH/w1.load" --pulses "$SCRATCH/w1.pp.csv"
wait_link "$SCRATCH/w1.stim"
"$FES" run --model paper --gains $G --period 20 --ref 40@3000 --stim "sm2:$SCRATCH/w1.stim" \
  --sensor "serial:$SCRATCH/w1.fake" --watchdog 100 -o w1.csv 2>w1.err
[[ $? -eq 3 ]] || fail "w1: exit, expected 3: $(cat w1.err)"
wait_pid "$w1_plant_pid" 10
grep -q "watchdog" w1.err || fail "w1: $(cat w1.err)"
[[ $(tail -1 w1.csv | cut -d, -f16) == zero ]] || fail "w1: no zero row last"
n=$(awk -F, 'NR > 1 && $16 == "pulse"' w1.csv | wc -l)
((n > 0 && n < 75)) || fail "w1: $n pulses before the stop"
finish
