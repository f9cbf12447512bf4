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
check_no_strays
finish
