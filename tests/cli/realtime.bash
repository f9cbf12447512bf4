# Helpers for the realtime_*.sh tests (sourced after lib.bash, not a test).
# Every process a test starts is remembered and killed on exit, and the test
# ends by checking that none is left (check_no_strays).

G=0.0935,0.0012,0.1511
STAIR=80@1000,130@1000,180@1000
pids=()

# Under valgrind (scripts/valgrind.sh sets FES_WRAP) every process runs
# 20-50 times slower and takes about a second to start: a real-time loop
# cannot keep its deadlines there. That pass keeps every exact self-check
# (the law on the run's log, the samples, the plant's physics, the
# accounting of commands) and leaves what only timing decides (how far the
# run gets before its first anomaly, sample ages and the clocks' offset,
# the session's duration) to the plain and sanitizer passes.
timing_checked() { [[ -z ${FES_WRAP:-} ]]; }
# The watchdog's 50 ms default (plant ms; 12.5 ms of wall time at --speed 4)
# is for a real loop on a quiet machine. On a shared CI machine, under a
# sanitizer and beside other tests, a stall that long happens (seen: a
# sample 59 ms old at pulse 26 of realtime_kill's SIGINT session, under
# ASan), and valgrind stalls for longer: sessions that are not about the
# watchdog give it 500 ms, 2 s under valgrind ("${wd[@]}"), so that what
# they test (tokens, signals, the protocol) is not pre-empted by a safe but
# unrelated stop. realtime_watchdog.sh tests the watchdog with its own values,
# and every session still reports its samples' ages and late commands.
wd=(--watchdog 500)
timing_checked || wd=(--watchdog 2000)

cleanup_procs() {
  local p
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null; done
  sleep 0.2
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done
  wait 2>/dev/null
}
trap cleanup_procs EXIT
# A peer in bash writes to sockets the other side may close: an error, not a death.
trap "" PIPE

# A token file only the user can read.
make_token() { printf '%s\n' "${2:-s3cret-token-0042}" >"$1" && chmod 600 "$1"; }

# start_bg NAME cmd...: run in the background, stdout/stderr to NAME.out/.err;
# the pid goes to the variable NAME_pid and into pids.
start_bg() {
  local name=$1; shift
  # emptied here, not by the child's redirection: a wait_grep right after
  # must not read what an earlier process of the same name wrote
  : >"$SCRATCH/$name.out"
  : >"$SCRATCH/$name.err"
  "$@" >"$SCRATCH/$name.out" 2>"$SCRATCH/$name.err" &
  local p=$!
  pids+=("$p")
  printf -v "${name}_pid" '%s' "$p"
}

# wait_file F [SECONDS]: until F exists and is not empty (default 10 s).
wait_file() {
  local i n=$(( ${2:-10} * 20 ))
  for ((i = 0; i < n; i++)); do [[ -s $1 ]] && return 0; sleep 0.05; done
  fail "$1 did not appear"; return 1
}

# wait_grep F REGEX [SECONDS]: until a line of F matches.
wait_grep() {
  local i n=$(( ${3:-10} * 20 ))
  for ((i = 0; i < n; i++)); do grep -Eq -- "$2" "$1" 2>/dev/null && return 0; sleep 0.05; done
  fail "$1 never matched /$2/: $(cat "$1" 2>/dev/null)"; return 1
}

# wait_pid PID [SECONDS]: wait for a background process; its status in $rc
# (124 and a failure if it outlives the time, then it is killed).
wait_pid() {
  local p=$1 i n=$(( ${2:-20} * 20 ))
  for ((i = 0; i < n; i++)); do
    if ! kill -0 "$p" 2>/dev/null; then wait "$p"; rc=$?; return 0; fi
    sleep 0.05
  done
  kill -KILL "$p" 2>/dev/null; wait "$p" 2>/dev/null; rc=124
  fail "process $p still running after ${2:-20} s"
}

# start_plant NAME [options]: fes plant listening on a free loopback port;
# sets ADDR once it listens.
start_plant() {
  local name=$1; shift
  rm -f "$SCRATCH/$name.ready"
  start_bg "$name" "$FES" plant --listen 127.0.0.1:0 --ready-file "$SCRATCH/$name.ready" "$@"
  wait_file "$SCRATCH/$name.ready" && ADDR=$(cat "$SCRATCH/$name.ready")
}

# start_run NAME [options]: fes run listening on a free loopback port.
start_run_listening() {
  local name=$1; shift
  rm -f "$SCRATCH/$name.ready"
  start_bg "$name" "$FES" run --listen 127.0.0.1:0 --ready-file "$SCRATCH/$name.ready" "$@"
  wait_file "$SCRATCH/$name.ready" && ADDR=$(cat "$SCRATCH/$name.ready")
}

# A peer written in bash, as a device bridge could be: open fd 3 on ADDR.
peer_open() { PEER_BUF=; exec 3<>"/dev/tcp/${1%:*}/${1##*:}"; }
peer_close() { exec 3<&- 3>&-; }
# peer_read VAR [SECONDS]: the next line from fd 3 (fails at EOF, or when no
# byte came for SECONDS). One byte at a time: bash's `read -t` for a whole
# line can consume the newline and still report a timeout, when its timer
# runs out just as the newline is read: the line then looks partial and runs
# into the next one, and a line is lost (seen as "10 pulses logged, 9 sent"
# in realtime_protocol, under valgrind and under load; reproduced with a
# bash reader polling with -t 0.001: 6 of 2000 lines merged). A byte read
# with -N 1 is kept even when the timer runs out as it is read, and what
# has come of a line waits in PEER_BUF for the next call.
peer_read() {
  local c
  while :; do
    c=
    IFS= read -r -N 1 -t "${2:-5}" -u 3 c
    [[ -n $c ]] || return 1
    if [[ $c == $'\n' ]]; then
      printf -v "$1" '%s' "$PEER_BUF"
      PEER_BUF=
      return 0
    fi
    PEER_BUF+=$c
  done
}

# Columns of a CSV by header name: col FILE NAME -> the 1-based index.
col() { head -1 "$1" | tr ',' '\n' | grep -nx -- "$2" | cut -d: -f1; }

# Nothing this test started may outlive it: no child of this shell, no
# process whose command line names this test's scratch directory.
check_no_strays() {
  local kids strays
  command -v pgrep >/dev/null || { fail "pgrep is missing (procps): cannot check for strays"; return; }
  # (the command substitution is itself a child: leave it out)
  kids=$(me=$BASHPID; pgrep -P $$ | grep -vx "$me" | tr '\n' ' ')
  strays=$(pgrep -f -- "$SCRATCH" | tr '\n' ' ')
  [[ -z $kids ]] || fail "processes left behind (children): $kids: $(ps -o pid,args -p ${kids// /,} 2>/dev/null | tail -n +2)"
  [[ -z $strays ]] || fail "processes left behind: $strays"
}

# The default safe PID (clamp anti-windup, derivative on the measurement,
# alpha in [0, 2.6], no rate limit) replayed on the run's own log: the alpha
# of every pulse from the force the run logged, and the current 50 alpha.
# check_law RUN.csv REF_AWK_EXPR (an awk expression of t giving the reference).
check_law() {
  awk -F, -v kp=0.0935 -v ki=0.0012 -v kd=0.1511 -v lo=0 -v hi=2.6 '
    NR == 1 { next }
    $16 != "pulse" { next }
    { t = $2; y = $3 + 0; ref = '"$2"'; e = ref - y
      p = kp * e; di = ki * e; d = (n == 0) ? 0 : -kd * (y - yp)
      u = p + (I + di) + d
      if ((u > hi && di > 0) || (u < lo && di < 0)) u = p + I + d; else I += di
      a = u < lo ? lo : (u > hi ? hi : u)
      if (a != $5 + 0) { printf "pulse %s: alpha %s, the law gives %.17g\n", $1, $5, a; bad = 1 }
      if ($6 + 0 != a * 50) { printf "pulse %s: current %s != 50 alpha\n", $1, $6; bad = 1 }
      if ($4 + 0 != ref - y) { printf "pulse %s: error %s != ref - force\n", $1, $4; bad = 1 }
      yp = y; n++ }
    END { exit bad }' "$1"
}

# The plant's physics on the pulses it applied: its trace against fes
# simulate fed the same pulses (times as applied, the scale it used).
# check_physics TRACE.csv PULSES.csv MODEL
check_physics() {
  { echo "t_ms,alpha"; awk -F, 'NR > 1 && ($9 == "on_time" || $9 == "late") {print $3 "," $7}' "$2"; } >"$SCRATCH/applied.csv"
  local end; end=$(tail -1 "$1" | cut -d, -f1)
  if [[ $(wc -l <"$SCRATCH/applied.csv") -lt 2 ]]; then
    # no pulse: the muscle stays at rest
    awk -F, 'NR > 1 && $2 != 0 {exit 1}' "$1" || fail "no pulse applied but the force moved"
    return
  fi
  "$FES" simulate --model "$3" --train "file:$SCRATCH/applied.csv" --until "$end" -o "$SCRATCH/sim.csv" 2>/dev/null ||
    { fail "fes simulate on the applied pulses"; return; }
  # the trace's rows at grid times (every sample here is at an integer ms)
  awk -F, 'NR == FNR { if (FNR > 1) f[$1] = $3; next }
           FNR > 1 { if (!($1 in f)) { print "no simulated row at " $1; bad = 1; exit }
                     d = $2 - f[$1]; if (d < 0) d = -d; s = $2 < 0 ? -$2 : $2
                     if (d > 1e-9 * s + 1e-12) { printf "t %s: plant %s, simulate %s\n", $1, $2, f[$1]; bad = 1; exit } }
           END { exit bad }' "$SCRATCH/sim.csv" "$1" || fail "the plant's force is not fes simulate's on the pulses it applied"
}

# The run used what the plant sent: force_n of each pulse is the plant's
# measured_n of the sample the run names (same text: 17 digits both sides).
check_samples() {
  awk -F, 'NR == FNR { if (FNR > 1) m[$4] = $3; next }
           FNR > 1 && $16 == "pulse" { if (!($8 in m)) { print "pulse " $1 ": sample " $8 " was never taken"; bad = 1; exit }
                                       if (m[$8] != $3) { print "pulse " $1 ": force " $3 ", the plant sent " m[$8]; bad = 1; exit } }
           END { exit bad }' "$2" "$1" || fail "the run's forces are not the samples the plant sent"
}

# ---- a plant in bash (TOKEN must be set) ----

# Milliseconds since the bash plant's start.
since_start_ms() { local us=${EPOCHREALTIME/./}; echo $(((us - T0US) / 1000)); }

# fp_open: connect to the controller at $ADDR and open the session.
fp_open() {
  peer_open "$ADDR" || { fail "cannot connect to $ADDR"; return 1; }
  printf 'hello 1 plant %s\n' "$TOKEN" >&3
  local l
  peer_read l && [[ $l == "hello 1 controller $TOKEN" ]] || { fail "controller's hello: '$l'"; return 1; }
  peer_read l && [[ $l == "config 20 130 - 1" ]] || { fail "config: '$l'"; return 1; }
  printf 'ready 100 130\n' >&3
  peer_read l && [[ $l == start ]] || { fail "start: '$l'"; return 1; }
  T0US=${EPOCHREALTIME/./}
  SEQ=0
  : >"$SCRATCH/fp_in.txt"
}

# fp_samples N: N samples 10 ms apart, stamped with the time since start
# (half of it with CLOCK_SLOW=1); what the controller sends meanwhile goes
# to fp_in.txt.
fp_samples() {
  local i l t
  for ((i = 0; i < $1; i++)); do
    t=$(since_start_ms)
    ((${CLOCK_SLOW:-0})) && t=$((t / 2))
    ((SEQ == 0)) && t=0
    printf 'force %d 12.5 %d\n' "$t" "$SEQ" >&3 || return 1
    LAST="force $t 12.5 $SEQ"
    SEQ=$((SEQ + 1))
    while peer_read l 0.01; do echo "$l" >>"$SCRATCH/fp_in.txt"; done
  done
}

# fp_rest: read what is left until the controller closes (5 s at most).
fp_rest() {
  local l
  while peer_read l 5; do echo "$l" >>"$SCRATCH/fp_in.txt"; done
  peer_close
}

# ---- a controller in bash (TOKEN must be set) ----

# fc_open [CONFIG [READY]]: connect to the plant at $ADDR and start a session
# (the plant must answer READY, by default "ready 1000 130").
fc_open() {
  peer_open "$ADDR" || { fail "cannot connect to $ADDR"; return 1; }
  printf 'hello 1 controller %s\n' "$TOKEN" >&3
  local l
  peer_read l && [[ $l == "hello 1 plant $TOKEN" ]] || { fail "plant's hello: '$l'"; return 1; }
  printf '%s\n' "${1:-config 1000 130 - 1}" >&3
  peer_read l && [[ $l == "${2:-ready 1000 130}" ]] || { fail "ready: '$l'"; return 1; }
  printf 'start\n' >&3
  peer_read l && [[ $l == "force 0 0 0" ]] || { fail "first sample: '$l'"; return 1; }
}
# fc_rest: read what is left until the plant closes (the last line in LASTIN).
fc_rest() { local l; while peer_read l 5; do LASTIN=$l; done; peer_close; }

# first_anomaly RUN.csv PLANT_PULSES.csv: the first pulse of a 150-pulse run
# whose sample was not its own or whose command was late (150 when none).
first_anomaly() {
  awk -F, 'NR == FNR { if (FNR > 1 && $9 != "on_time") late[$1] = 1; next }
           FNR > 1 && $16 == "pulse" && ($10 != 0 || ($1 in late)) { print $1; found = 1; exit }
           END { if (!found) print 150 }' "$2" "$1"
}

# offline_match OFF.csv RUN.csv N: the first N pulses of fes run's log are
# fes control --pulses' (force and alpha, to the rounding of the text).
offline_match() {
  paste -d, <(tail -n +2 "$1" | cut -d, -f1,3,5) <(tail -n +2 "$2" | cut -d, -f1,3,5) |
    awk -F, -v n="$3" 'NR <= n { if ($1 != $4) { print "k", $1, $4; bad = 1 }
        df = $2 - $5; if (df < 0) df = -df; da = $3 - $6; if (da < 0) da = -da
        if (df > 1e-9 * ($2 < 0 ? -$2 : $2) + 1e-9 || da > 1e-12 * ($3 > 1 ? $3 : 1)) {
          printf "pulse %s: offline F %s alpha %s, real time F %s alpha %s\n", $1, $2, $3, $5, $6; bad = 1 } }
      END { exit bad }'
}
