# Helpers for the device_record_*.sh tests (sourced after lib.bash and
# realtime.bash, not a test): fes record against fes plant as the whole
# simulated rig, a stimulator and a load cell on two pseudo-terminals.
#
# The stimulator's timings are wall time: skipped under valgrind, as the
# other device sessions (device.bash).
if ! timing_checked; then
  echo "skipped under valgrind: the stimulator's wall-time timings cannot be kept there"
  exit 0
fi

# wait_link PATH: until the symbolic link a plant makes exists (5 s).
wait_link() {
  local i
  for ((i = 0; i < 100; i++)); do [[ -L $1 ]] && return 0; sleep 0.05; done
  fail "$1 did not appear"; return 1
}

# rig PROTO NAME [plant options...] -- [record options...]: one session
# into the folder NAME; the plant's pulse log NAME.pp.csv; exit statuses
# in rec_rc and plant_rc, the record's messages in NAME.rec.err.
rig() {
  local proto=$1 name=$2; shift 2
  local popts=() ropts=()
  while (($#)) && [[ $1 != -- ]]; do popts+=("$1"); shift; done
  (($#)) && shift
  ropts=("$@")
  start_bg "${name}_plant" "$FES" plant --model paper --stim-device "$proto" \
    --stim-link "$SCRATCH/$name.stim" --sensor-link "$SCRATCH/$name.load" \
    --pulses "$SCRATCH/$name.pp.csv" "${popts[@]}"
  wait_link "$SCRATCH/$name.stim"
  wait_link "$SCRATCH/$name.load"
  "$FES" record --out "$name" --stim "$proto:$SCRATCH/$name.stim" \
    --sensor "serial:$SCRATCH/$name.load" "${ropts[@]}" 2>"$name.rec.err"
  rec_rc=$?
  local pv="${name}_plant_pid"
  # a refused session never opened the stimulator: the plant waits on
  [[ $rec_rc -eq 2 ]] && kill -TERM "${!pv}"
  wait_pid "${!pv}" 10
  plant_rc=$rc
}

# check_rec DIR NN PULSES STEP: DIR/recNN_{force,pulses}.csv whole: the
# headers, PULSES pulses on the device's current step, force times
# increasing, one sample a ms or so.
check_rec() {
  local d=$1 nn=$2 np=$3 step=$4
  [[ $(head -1 "$d/rec${nn}_force.csv") == t_ms,force_n ]] || fail "$d rec$nn: force header"
  [[ $(head -1 "$d/rec${nn}_pulses.csv") == t_ms,current_ma,width_us,sent_ms ]] ||
    fail "$d rec$nn: pulses header"
  local n
  n=$(($(wc -l <"$d/rec${nn}_pulses.csv") - 1))
  [[ $n -eq $np ]] || fail "$d rec$nn: $n pulses, expected $np"
  awk -F, -v s="$step" 'NR > 1 { if ($2 / s != int($2 / s) || $2 > 130 || $3 < 20 || $3 > 500) {
      print "pulse " NR - 1 ": " $2 " mA " $3 " us"; bad = 1 } } END { exit bad }' \
    "$d/rec${nn}_pulses.csv" || fail "$d rec$nn: a pulse off the device's step or limits"
  awk -F, 'NR > 2 && !($1 > t) { print "time " $1 " after " t; bad = 1 } NR > 1 { t = $1 }
    END { exit bad }' "$d/rec${nn}_force.csv" || fail "$d rec$nn: force times do not increase"
}

# spacing_figures PP: the plant's pulse log (applied_ms as the device fired
# them) against the plan's spacing SPACING_MS within each train (a gap
# over GAP_MS starts a new train): "median p99" of |error| in ms.
spacing_figures() {
  awk -F, -v T="$1" -v G="$2" 'NR == 1 { for (i = 1; i <= NF; i++) c[$i] = i; next }
    $c["status"] != "zero" && $c["applied_ms"] != "" {
      a = $c["applied_ms"]; if (n && a - p < G) { e = a - p - T; if (e < 0) e = -e; print e } p = a; n++ }' \
    "$3" | sort -g | awk '{ v[NR] = $1 } END { if (!NR) { print "none"; exit }
      m = v[int((NR + 1) / 2)]; q = v[int(0.99 * NR + 0.999)]; if (q == "") q = v[NR]; print m, q }'
}
