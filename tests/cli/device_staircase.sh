# A whole staircase through the simulated stimulator on both protocols:
# handshake, one command per pulse at its deadline with the controller's
# current on the device's step and the width asked for, every pulse fired
# by the device with that current and width and played into the muscle,
# the stop acknowledged at the end, exit 0 on both sides.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
source "$(dirname "$0")/device.bash"

for proto in sm2 sm4; do
  step=1; [[ $proto == sm4 ]] && step=0.5
  session $proto st_$proto 80@1000,130@1000 -- --pulse-width 300 --channel 3
  [[ $run_rc -eq 0 ]] || fail "$proto: fes run exit $run_rc: $(cat st_$proto.run.err)"
  [[ $plant_rc -eq 0 ]] || fail "$proto: fes plant exit $plant_rc: $(cat "$SCRATCH/st_${proto}_plant.err")"
  [[ $(head -1 st_$proto.run.csv) == *",event,width_us,device_status" ]] || fail "$proto: header $(head -1 st_$proto.run.csv)"
  n=$(awk -F, 'NR > 1 && $16 == "pulse" && $18 == "ok"' st_$proto.run.csv | wc -l)
  [[ $n -eq 100 ]] || fail "$proto: $n pulses with status ok, expected 100"
  check_log st_$proto.run.csv $step 300 || fail "$proto: the run's log"
  # the device fired exactly those pulses, in order, with those currents
  fired=$(tail -n +2 st_$proto.pp.csv | wc -l)
  [[ $fired -eq 100 ]] || fail "$proto: the device fired $fired pulses"
  paste -d, <(awk -F, 'NR > 1 && $16 == "pulse" { print $6 }' st_$proto.run.csv) \
            <(tail -n +2 st_$proto.pp.csv | cut -d, -f4) |
    awk -F, '$1 != $2 { print "pulse " NR - 1 ": sent " $1 " mA, fired " $2 " mA"; bad = 1 } END { exit bad }' ||
    fail "$proto: currents fired differ from those sent"
  grep -q '"stop_acknowledged": true' st_$proto.run.json || fail "$proto: the stop was not acknowledged"
  [[ $(json_top st_$proto.run.json end) == '"complete"' ]] || fail "$proto: end $(json_top st_$proto.run.json end)"
  [[ $(json_in st_$proto.plant.json stimulator fired) == 100 ]] || fail "$proto: plant json fired $(json_in st_$proto.plant.json stimulator fired)"
  [[ $(json_in st_$proto.plant.json stimulator watchdog_expiries) == 0 ]] || fail "$proto: the device's watchdog expired"
done
# The NMPC through a stimulator: its currents on the device's step too, every
# pulse fired as sent (the controller's model is told the device's current).
session sm2 st_nmpc 80@1000,130@1000 -- --pulse-width 300 --controller nmpc --horizon 5
[[ $run_rc -eq 0 ]] || fail "nmpc: fes run exit $run_rc: $(cat st_nmpc.run.err)"
n=$(awk -F, 'NR > 1 && $16 == "pulse" && $18 == "ok"' st_nmpc.run.csv | wc -l)
[[ $n -eq 100 ]] || fail "nmpc: $n pulses with status ok, expected 100"
awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) c[$i] = i; next }
  $c["event"] == "pulse" && ($c["current_ma"] != int($c["current_ma"]) || $c["current_ma"] > 130 || $c["width_us"] != 300) {
    print "nmpc: pulse " $1 ": " $c["current_ma"] " mA, " $c["width_us"] " us"; bad = 1 } END { exit bad }' st_nmpc.run.csv ||
  fail "nmpc: a pulse off the device's step, over the limit or at another width"
paste -d, <(awk -F, 'NR > 1 && $16 == "pulse" { print $6 }' st_nmpc.run.csv) <(tail -n +2 st_nmpc.pp.csv | cut -d, -f4) |
  awk -F, '$1 != $2 { bad = 1 } END { exit bad }' || fail "nmpc: currents fired differ from those sent"
check_no_strays
finish
