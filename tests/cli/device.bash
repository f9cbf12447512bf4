# Helpers for the device_*.sh tests (sourced after lib.bash and
# realtime.bash, not a test): whole sessions of fes run --stim against fes
# plant --stim-device, the simulated stimulator, on a pseudo-terminal.
#
# A stimulator's timings are wall time (an SM2 device repeats Init every
# 500 ms, acknowledges within 100 ms, stops after 1200 ms without a frame):
# under valgrind (FES_WRAP) a process runs 20-50 times slower and cannot
# keep them, so the session tests are skipped there and run in the plain
# and sanitizer passes only (device_usage.sh, which needs no timing, runs in
# every pass).
if ! timing_checked; then
  echo "skipped under valgrind: the stimulator's wall-time timings (Init every 500 ms, acks within 100 ms) cannot be kept there"
  exit 0
fi
make_token tok

# session PROTO NAME REF [plant options...] -- [run options...]: one
# session; files NAME.run.csv, NAME.run.json, NAME.run.err, NAME.pp.csv,
# NAME.plant.json; exit statuses in run_rc and plant_rc.
session() {
  local proto=$1 name=$2 ref=$3; shift 3
  local popts=() ropts=()
  while (($#)) && [[ $1 != -- ]]; do popts+=("$1"); shift; done
  (($#)) && shift
  ropts=("$@")
  start_plant "${name}_plant" --model paper --token-file tok --rate 100 --stim-device "$proto" \
    --stim-link "$SCRATCH/$name.tty" --pulses "$name.pp.csv" --json "$name.plant.json" "${popts[@]}"
  "$FES" run --model paper --gains $G --period 20 --ref "$ref" --connect "$ADDR" --token-file tok \
    "${wd[@]}" --stim "$proto:$SCRATCH/$name.tty" -o "$name.run.csv" --json "$name.run.json" \
    "${ropts[@]}" 2>"$name.run.err"
  run_rc=$?
  local pv="${name}_plant_pid"
  wait_pid "${!pv}" 10
  plant_rc=$rc
}

# The checks every session's log must pass: pulses on the device's step,
# within the limits, the width asked for; the zero row (if any) last.
check_log() {
  local f=$1 step=$2 width=$3
  awk -F, -v step="$step" -v w="$width" '
    NR == 1 { for (i = 1; i <= NF; i++) c[$i] = i; next }
    $c["event"] == "pulse" {
      I = $c["current_ma"] + 0
      if (I < 0 || I > 130) { print "pulse " $1 ": current " I; bad = 1 }
      if (I / step != int(I / step)) { print "pulse " $1 ": " I " mA is not on the " step " mA step"; bad = 1 }
      if ($c["width_us"] != w) { print "pulse " $1 ": width " $c["width_us"]; bad = 1 }
      if (zero) { print "pulse " $1 " after the stop"; bad = 1 }
      d = I - 50 * $c["alpha"]; if (d < 0) d = -d
      if (d >= step) { print "pulse " $1 ": " I " mA is not the controller s " 50 * $c["alpha"]; bad = 1 }
    }
    $c["event"] == "zero" { zero = 1 }
    END { exit bad }' "$f"
}
