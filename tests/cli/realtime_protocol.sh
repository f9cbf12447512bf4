# Garbage, out-of-order and duplicate lines, as docs/protocol.md says:
#  - to the controller (a plant written in bash, as a device bridge could
#    be): a duplicate or older force sample is ignored and counted, the loop
#    goes on and never uses it; anything malformed (text in a number, NaN,
#    Inf, a huge number, a field too many or too few, a line too long, a
#    non-ASCII byte, an unknown or misplaced message, time going back, a
#    first sample not at 0, a clock running ahead), an error line or the end
#    of the stream in the middle of a line: a zero-current command and a stop
#    reach the plant at once, and fes run exits 3 naming the line;
#  - to the plant (a controller in bash): duplicate and older pulse commands
#    are ignored (never fired twice), a late one fires at once or is dropped,
#    a future one waits and a stop cancels it; a malformed command, one above
#    the current limit, a voltage that contradicts its current or two pulses
#    at one instant: the plant answers `error proto`, applies nothing more and
#    exits 3.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok
TOKEN=$(cat tok)

run_listen() {
  start_run_listening run --model paper --gains $G --period 20 --ref "$1" --token-file tok \
    --watchdog 2000 -o run.csv --json run.json
}

# bad_plant NAME REGEX LINE...: after 10 good samples the plant sends the
# lines (printf format strings); fes run must stop safely naming them.
bad_plant() {
  local name=$1 re=$2; shift 2
  run_listen 80@3000
  fp_open || return
  fp_samples 10
  local line
  for line in "$@"; do printf "$line" >&3; done
  fp_rest
  wait_pid "$run_pid" 10
  [[ $rc -eq 3 ]] || fail "$name: exit $rc, expected 3: $(cat run.err)"
  grep -Eq -- "$re" run.err || fail "$name: stderr lacks /$re/: $(cat run.err)"
  # at once: a zero-current command, then the stop, were the last lines
  local n; n=$(awk -F, 'NR > 1 && $16 == "pulse"' run.csv | wc -l)
  tail -2 fp_in.txt | head -1 | grep -Eq "^pulse $n [0-9.e+-]+ 0 - 0$" ||
    fail "$name: no zero command for pulse $n: $(tail -3 fp_in.txt)"
  tail -1 fp_in.txt | grep -Eq '^stop [a-z_]+$' || fail "$name: no stop: $(tail -1 fp_in.txt)"
  tail -1 run.csv | grep -q ',zero,' || fail "$name: the log does not end with the zero command"
  # Every logged pulse reached the plant, in every pass (the reader that
  # once lost a line is peer_read's, fixed in realtime.bash).
  local got; got=$(grep -c '^pulse .* 1$' fp_in.txt)
  [[ $got -eq $n ]] || fail "$name: $n pulses logged, $got sent: $(cat fp_in.txt)"
  ! grep -q 'pulse.*pulse' fp_in.txt || fail "$name: lines ran together: $(cat fp_in.txt)"
}

# --- duplicates and out-of-order samples are ignored, counted, never used ---
run_listen 80@400
fp_open
fp_samples 10
printf '%s\n' "$LAST" >&3                     # a duplicate of the newest
printf 'force 30 99.9 3\n' >&3               # an older sequence number
printf 'force 31 99.9 2\n' >&3               # older still
fp_samples 40
fp_rest
wait_pid "$run_pid" 10
[[ $rc -eq 0 ]] || fail "duplicates: exit $rc: $(cat run.err)"
[[ $(json_in run.json samples duplicates) == 1 ]] || fail "duplicates: $(json_in run.json samples duplicates)"
[[ $(json_in run.json samples out_of_order) == 2 ]] || fail "out of order: $(json_in run.json samples out_of_order)"
awk -F, 'NR > 1 && $16 == "pulse" { if ($8 < prev || $3 != 12.5) exit 1; prev = $8 }' run.csv ||
  fail "a pulse used an ignored sample: $(cut -d, -f1,3,8 run.csv | head -30)"
[[ $(awk -F, 'NR > 1 && $16 == "pulse"' run.csv | wc -l) -eq 20 ]] || fail "not 20 pulses"
grep -q '^stop end$' fp_in.txt || fail "no stop end: $(tail -2 fp_in.txt)"

# --- everything malformed stops the loop at once ---
bad_plant text "malformed line from the plant: force 'abc' is not a number" 'force 120 abc 10\n'
bad_plant nan "force 'nan' is not finite" 'force 120 nan 10\n'
bad_plant inf "force '-inf' is not finite" 'force 120 -inf 10\n'
bad_plant huge "force '1e999' overflows" 'force 120 1e999 10\n'
bad_plant range "force 1e7 is outside" 'force 120 1e7 10\n'
bad_plant extra "force has 4 fields, expected 3" 'force 120 12.5 10 7\n'
bad_plant missing "force needs 3 fields, got 2" 'force 120 12.5\n'
bad_plant comma "'12,5' is not a number" 'force 120 12,5 10\n'
bad_plant long "longer than 256 bytes" "$(printf 'force 120 %0300d 10' 0)\n"
bad_plant byte "byte 0xff at column 11 is not printable ASCII" 'force 120 \xff 10\n'
bad_plant empty "empty line" '\n'
bad_plant unknown "unknown message 'forse'" 'forse 120 12.5 10\n'
bad_plant hello "unexpected 'hello' from the plant" "hello 1 plant $TOKEN\n"
bad_plant backwards "number 10 at 5 ms is newer than 9 but its time is not after" 'force 5 12.5 10\n'
bad_plant ahead "the plant's clock runs ahead of real time" 'force 5000 12.5 10\n'
bad_plant error "the plant reported an error: sensor strain gauge disconnected" 'error sensor strain gauge disconnected\n'
bad_plant stop "the plant stopped the session \(overload\)" 'stop overload\n'
# the stream ends in the middle of a line (here on stdin/stdout, so the end
# is a clean end of file, and no token: stdio is the parent's own pipe)
rm -f p2c c2p && mkfifo p2c c2p
"$FES" run --model paper --gains $G --period 20 --ref 80@3000 --stdio --watchdog 2000 -o run.csv <p2c >c2p 2>run.err &
run_pid=$!
pids+=("$run_pid")
exec 4>p2c 5<c2p
IFS= read -r -t 5 -u 5 l && [[ $l == "hello 1 controller -" ]] || fail "stdio hello: '$l'"
printf 'hello 1 plant -\n' >&4
IFS= read -r -t 5 -u 5 l && [[ $l == "config 20 130 - 1" ]] || fail "stdio config: '$l'"
printf 'ready 100 130\n' >&4
IFS= read -r -t 5 -u 5 l && [[ $l == start ]] || fail "stdio start: '$l'"
printf 'force 0 12.5 0\n' >&4
IFS= read -r -t 5 -u 5 l && [[ $l == "pulse 0 0 130 - 1" ]] || fail "stdio first pulse: '$l'"
sleep 0.05 # (a sample stamped 20 ms may not come before 20 ms have passed)
printf 'force 20 12' >&4
exec 4>&-
while IFS= read -r -t 5 -u 5 l; do echo "$l"; done >stdio_in.txt
exec 5<&-
wait_pid "$run_pid" 10
[[ $rc -eq 3 ]] || fail "midline: exit $rc: $(cat run.err)"
grep -q "plant lost: end of stream in the middle of a line" run.err || fail "midline: $(cat run.err)"
grep -Eq '^pulse [0-9]+ [0-9.e+-]+ 0 - 0$' stdio_in.txt && grep -q '^stop plant_lost$' stdio_in.txt ||
  fail "midline: no zero command and stop: $(cat stdio_in.txt)"
tail -1 run.csv | grep -q ',zero,' || fail "midline: the log does not end with the zero command"

# the first sample must be stamped 0
run_listen 80@3000
fp_open
printf 'force 7 12.5 0\n' >&3
fp_rest
wait_pid "$run_pid" 10
[[ $rc -eq 3 ]] && grep -q "the first force sample is stamped 7 ms" run.err || fail "first sample at 7 ms: exit $rc: $(cat run.err)"

# ---- a controller in bash (fc_open, fc_rest: realtime.bash) ----

# fc_wait MS: let the plant run (its samples are read and dropped).
fc_wait() {
  local l end=$(( ${EPOCHREALTIME/./} / 1000 + $1 ))
  while (( ${EPOCHREALTIME/./} / 1000 < end )) && peer_read l 1; do LASTIN=$l; done
}
status_of() { awk -F, -v k="$2" -v t="$3" 'NR > 1 && $1 == k && $2 == t {print $9}' "$1" | tr '\n' ' ' | sed 's/ $//'; }

start_plant plant --model paper --token-file tok --pulses pp.csv -o trace.csv --json plant.json
fc_open
printf 'pulse 0 0 50 - 1\n' >&3            # stated 0: on time, or late if the plant is past it
printf 'pulse 0 0 50 - 1\n' >&3            # duplicate: ignored
printf 'pulse 2 300 60 - 1\n' >&3          # in the future: waits until 300 ms
printf 'pulse 1 10 55 - 1\n' >&3           # an older number than 2: ignored
fc_wait 500
printf 'pulse 4 350 40 - 1\n' >&3          # about 150 ms late, within --late-max (the period, 1000)
printf 'pulse 5 5000 70 - 1\n' >&3         # far in the future: cancelled by the stop
printf 'stop end\n' >&3
fc_rest
wait_pid "$plant_pid" 10
[[ $rc -eq 0 ]] || fail "plant after duplicates: exit $rc: $(cat plant.err)"
[[ $(status_of pp.csv 0 0) =~ ^(on_time|late)\ duplicate$ ]] || fail "pulse 0: $(status_of pp.csv 0 0)"
[[ $(status_of pp.csv 2 300) == on_time ]] || fail "pulse 2: $(status_of pp.csv 2 300)"
[[ $(awk -F, '$1 == 2 {print $3}' pp.csv) == 300 ]] || fail "pulse 2 fired at $(awk -F, '$1 == 2 {print $3}' pp.csv), not 300"
[[ $(status_of pp.csv 1 10) == old ]] || fail "pulse 1: $(status_of pp.csv 1 10)"
[[ $(status_of pp.csv 4 350) == late ]] || fail "pulse 4: $(status_of pp.csv 4 350)"
[[ $(status_of pp.csv 5 5000) == cancelled ]] || fail "pulse 5: $(status_of pp.csv 5 5000)"
[[ $(json_top plant.json pulses_applied) == 3 ]] || fail "applied: $(json_top plant.json pulses_applied)"
check_physics trace.csv pp.csv paper

# a late command beyond --late-max is dropped, never fired
start_plant plant --model paper --token-file tok --pulses pp.csv --late-max 50
fc_open
fc_wait 200
printf 'pulse 0 0 50 - 1\nstop end\n' >&3
fc_rest
wait_pid "$plant_pid" 10
[[ $(status_of pp.csv 0 0) == dropped ]] || fail "a command 200 ms late: $(status_of pp.csv 0 0)"

# bad_controller NAME REGEX LINE...: after one good pulse, the lines; the
# plant must end the session, apply nothing more, and (but for the
# controller's own error) say why to the controller.
bad_controller() {
  local name=$1 re=$2; shift 2
  start_plant plant --model paper --token-file tok --pulses pp.csv --json plant.json
  fc_open "${CONFIG:-}" || return
  printf '%s\n' "${FIRST:-pulse 0 0 50 - 1}" >&3
  local line
  for line in "$@"; do printf "$line" >&3; done
  fc_rest
  wait_pid "$plant_pid" 10
  [[ $rc -eq 3 ]] || fail "$name: plant exit $rc, expected 3: $(cat plant.err)"
  grep -Eq -- "$re" plant.err || fail "$name: stderr lacks /$re/: $(cat plant.err)"
  [[ $name == err || $LASTIN == "error proto "* ]] || fail "$name: the controller was not told: '$LASTIN'"
  [[ $(json_top plant.json pulses_applied) == 1 ]] || fail "$name: applied $(json_top plant.json pulses_applied)"
}
bad_controller text "pulse number 'x' is not a non-negative integer" 'pulse x 20 50 - 1\n'
bad_controller nan "current 'nan' is not finite" 'pulse 1 20 nan - 1\n'
bad_controller over "pulse 1: 131 mA is above the limit \(130 mA\)" 'pulse 1 20 131 - 1\n'
bad_controller trigger0 "a command with trigger 0 must have zero current" 'pulse 1 20 50 - 0\n'
bad_controller twice "pulse 1: a second pulse at 0 ms" 'pulse 1 0 50 - 1\n'
bad_controller back "pulse number 2 at 200 ms is newer than 1 but its time is before 300 ms" 'pulse 1 300 50 - 1\npulse 2 200 50 - 1\n'
bad_controller volts "pulse 1: voltage given does not match 50 mA" 'pulse 1 20 50 0.5 1\n'
bad_controller long "longer than 256 bytes" "$(printf 'pulse 1 20 %0300d - 1' 0)\n"
bad_controller force "unexpected 'force' during the session" 'force 1 2 3\n'
bad_controller err "the controller reported an error: oops" 'error oops\n'
# with an analogue output configured, the voltage must match the current
CONFIG="config 1000 130 0.01 1" FIRST="pulse 0 0 50 0.5 1"
bad_controller volts2 "pulse 1: voltage given does not match 60 mA x the configured factor" 'pulse 1 20 60 0.5 1\n'
bad_controller novolts "pulse 1: voltage - does not match 60 mA" 'pulse 1 20 60 - 1\n'
unset CONFIG FIRST
# a configuration the device cannot honour
start_plant plant --model paper --token-file tok --i-max 100
peer_open "$ADDR"
printf 'hello 1 controller %s\nconfig 20 130 - 1\n' "$TOKEN" >&3
peer_read l; peer_read l
[[ $l == "error config current limit 130 mA is above this device's 100 mA" ]] || fail "config over the device's limit: '$l'"
peer_close
wait_pid "$plant_pid" 10
[[ $rc -eq 2 ]] || fail "plant refusing a config: exit $rc"

check_no_strays
finish
