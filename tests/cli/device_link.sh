# The faults of the line rather than the device's report: a garbled byte
# from the device, a device that stops acknowledging, an unplugged link,
# and a device that never acknowledges at all (no handshake). Each is a
# fault: exit 3, the reason named, no pulse after it.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
source "$(dirname "$0")/device.bash"

cases=("sm2 garble garbled frame" "sm4 garble garbled frame" "sm2 silent no ack" "sm4 silent no ack"
       "sm2 unplug link lost" "sm4 unplug link lost")
for c in "${cases[@]}"; do
  read -r proto kind status <<<"$c"
  name=l_${proto}_$kind
  session $proto $name 80@3000 --stim-fault "$kind@1000"
  [[ $run_rc -eq 3 ]] || fail "$name: fes run exit $run_rc, expected 3: $(cat $name.run.err)"
  [[ $(tail -1 $name.run.csv) == *",zero,,$status" ]] || fail "$name: last row '$(tail -1 $name.run.csv)'"
  [[ $(json_top $name.run.json end) == '"device"' ]] || fail "$name: end $(json_top $name.run.json end)"
  # nothing fired after fes run stopped (a silent device still fires what
  # comes before the missing acknowledgement is noticed, 100 ms later)
  stop_ms=$(tail -1 $name.run.csv | cut -d, -f12)
  awk -F, -v s="$stop_ms" 'NR > 1 && $3 > s { print "fired at " $3; bad = 1 } END { exit bad }' $name.pp.csv ||
    fail "$name: the device fired after the stop"
  awk -v s="$stop_ms" 'BEGIN { exit !(s < 3000) }' || fail "$name: stopped at $stop_ms ms, more than 2 s after the fault"
done
grep -q "bad checksum" l_sm2_garble.run.err || fail "garble: $(cat l_sm2_garble.run.err)"
grep -q "no SinglePulseAck" l_sm2_silent.run.err || fail "silent: $(cat l_sm2_silent.run.err)"
grep -q "hang-up" l_sm4_unplug.run.err || fail "unplug: $(cat l_sm4_unplug.run.err)"

# Never acknowledging: no handshake, no session, no pulse.
session sm2 n_sm2 80@1000 --stim-fault silent@0
[[ $run_rc -eq 3 ]] || fail "never acknowledging sm2: exit $run_rc: $(cat n_sm2.run.err)"
grep -q "no handshake from the stimulator" n_sm2.run.err || fail "never acknowledging sm2: $(cat n_sm2.run.err)"
session sm4 n_sm4 80@1000 --stim-fault silent@0
[[ $run_rc -eq 3 ]] || fail "never acknowledging sm4: exit $run_rc: $(cat n_sm4.run.err)"
grep -q "no Ll_Init_Ack" n_sm4.run.err || fail "never acknowledging sm4: $(cat n_sm4.run.err)"
for n in n_sm2 n_sm4; do
  [[ ! -e $n.run.csv ]] || fail "$n: a log without a session"
  [[ $(tail -n +2 $n.pp.csv 2>/dev/null | wc -l) -eq 0 ]] || fail "$n: pulses fired"
done
check_no_strays
finish
