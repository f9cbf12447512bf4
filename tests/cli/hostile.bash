# hostile.bash - a table of bad inputs for one fes command, sourced (after
# lib.bash) by tests/cli/hostile_<command>.sh. Not a test itself.
#
# Every row is an input the command must reject the way docs/hardening.md
# says: exit 2; exactly one line on stderr, "fes CMD: ...", matching the
# row's pattern (which names the file, line and value where there is one);
# nothing on stdout; no output file created or changed. So a row runs
# twice: once with its outputs absent (they must stay absent, with no
# temporary file left beside them) and once with them present (they must
# keep their bytes). A run may take at most H_TIMEOUT CPU seconds (no hang),
# and an exit above 128 (a signal) or 99 (valgrind's error exit, see
# scripts/valgrind.sh) is reported as a crash.
#
# A command added later (paper, run, plant) gets its own script:
#
#   source "$(dirname "$0")/lib.bash"; source "$(dirname "$0")/hostile.bash"
#   hostile_setup paper --out=outdir        # its output options
#   hostile_csv_files                       # the shared hostile files, if it reads CSV
#   reject CLASS 'PATTERN' ARGS...          # one row per bad input
#   hostile_finish
#
# Rows:
#   reject CLASS PATTERN ARGS...      outputs are appended by the harness
#   reject_out CLASS PATTERN ARGS...  the row gives its own outputs (bad
#                                     paths); files named by protect keep
#                                     their bytes
#   accept ARGS...                    a control row: must succeed (so the
#                                     rows around it fail for their reason)
#
# SPDX-License-Identifier: MIT

H_TIMEOUT=${H_TIMEOUT:-60}
# Under valgrind every run is some 30 times slower.
[[ -n ${FES_WRAP:-} ]] && H_TIMEOUT=600
H_ROWS=0
H_RUN=0
H_STRIDE=1
[[ -n ${FES_WRAP:-} ]] && H_STRIDE=$(awk -v s="${FES_TEST_SCALE:-1}" 'BEGIN{k = int(1 / s + 0.5); print (k < 1 ? 1 : k)}')
declare -A H_CLASS=()
H_PROTECT=()

# hostile_setup CMD OPT=NAME...: the command and its output options (e.g.
# -o=trace.csv --json=m.json); each row gets these outputs.
hostile_setup() {
  H_CMD=$1
  shift
  H_OUTS=("$@")
  mkdir -p "$SCRATCH/rows/fresh" "$SCRATCH/rows/kept"
  # Every run gets H_TIMEOUT s of CPU (SIGXCPU after): a hang is a failure.
  # A limit, not timeout(1): a process less per run, and a catalogue makes
  # thousands of runs. Input is /dev/null, so no run waits on a terminal.
  ulimit -t "$H_TIMEOUT"
}

# The output arguments of a row whose outputs live in directory $1.
h_out_args() {
  local spec
  H_ARGS=()
  for spec in "${H_OUTS[@]}"; do
    H_ARGS+=("${spec%%=*}" "$1/${spec#*=}")
  done
}

# h_run NAME ARG...: run the command; stdout and stderr go to NAME.out and
# NAME.err beside the row directories.
h_run() {
  local name=$1
  shift
  "$FES" "$H_CMD" "$@" </dev/null >"$name.out" 2>"$name.err"
  h_rc=$?
}

# h_judge LABEL PATTERN NAME: the verdict on one rejected run. Bash
# builtins only: a catalogue runs hundreds of rows, and a process per check
# would cost more than fes itself.
h_judge() {
  local label=$1 re=$2 name=$3 msg="" lines=()
  mapfile -t lines <"$name.err"
  msg=${lines[*]:0:3}
  msg=${msg:0:400}
  if [[ $h_rc -eq 152 || $h_rc -eq 137 ]]; then
    fail "$label: still running after $H_TIMEOUT s of CPU"
    return 1
  fi
  if [[ $h_rc -gt 128 || $h_rc -eq 99 ]]; then
    fail "$label: crashed (exit $h_rc): $msg"
    return 1
  fi
  if [[ $h_rc -ne 2 ]]; then
    fail "$label: exit $h_rc, expected 2: $msg"
    return 1
  fi
  if [[ ${#lines[@]} -ne 1 || ${#lines[0]} -gt 1200 ]]; then
    fail "$label: ${#lines[@]} lines on stderr, expected one short line: $msg"
    return 1
  fi
  if [[ $msg != "fes $H_CMD: "* ]]; then
    fail "$label: the message does not start with 'fes $H_CMD: ': $msg"
  elif ! [[ $msg =~ $re ]]; then
    fail "$label: message '$msg' lacks /$re/"
  fi
  if [[ -s $name.out ]]; then
    local out
    read -r -n 200 out <"$name.out"
    fail "$label: wrote to stdout: $out"
  fi
  return 0
}

# h_count CLASS: count a row; false when an instrumented pass skips it.
# Under valgrind a run costs a second, and most rows of a class take the
# same code path: there every H_STRIDE-th row runs, and the first of each
# class (ASan runs every row).
h_count() {
  H_ROWS=$((H_ROWS + 1))
  H_CLASS[$1]=$((${H_CLASS[$1]:-0} + 1))
  [[ $H_STRIDE -eq 1 || ${H_CLASS[$1]} -eq 1 || $((H_ROWS % H_STRIDE)) -eq 0 ]] || return 1
  H_RUN=$((H_RUN + 1))
}

# h_left DIR: the names in DIR (hidden ones included) into H_LEFT.
h_left() {
  local f
  H_LEFT=()
  for f in "$1"/* "$1"/.[!.]*; do
    [[ -e $f ]] && H_LEFT+=("${f##*/}")
  done
}

# h_absent LABEL PATTERN ARG...: the row with its outputs absent: none may
# appear, nor a temporary file beside them.
h_absent() {
  local label=$1 re=$2 fresh=$SCRATCH/rows/fresh
  shift 2
  h_out_args "$fresh"
  h_run "$fresh" "${H_ARGS[@]}" "$@"
  if h_judge "$label (outputs absent)" "$re" "$fresh"; then
    h_left "$fresh"
    [[ ${#H_LEFT[@]} -eq 0 ]] || fail "$label: created ${H_LEFT[*]}"
  fi
  h_left "$fresh"
  [[ ${#H_LEFT[@]} -eq 0 ]] || rm -rf "${fresh:?}"/* "$fresh"/.[!.]*
}

# h_present CLASS LABEL PATTERN ARG...: the row with its outputs present:
# they keep their bytes, and nothing else appears beside them.
h_present() {
  local class=$1 label=$2 re=$3 kept=$SCRATCH/rows/kept spec f i=0 line
  shift 3
  for spec in "${H_OUTS[@]}"; do
    printf 'keep %s %d\n' "$class" "$i" >"$kept/${spec#*=}"
    i=$((i + 1))
  done
  h_out_args "$kept"
  h_run "$kept" "${H_ARGS[@]}" "$@"
  if h_judge "$label (outputs present)" "$re" "$kept"; then
    i=0
    for spec in "${H_OUTS[@]}"; do
      f=$kept/${spec#*=}
      line=""
      [[ -f $f ]] && IFS= read -r -d '' line <"$f"
      [[ $line == "keep $class $i"$'\n' ]] || fail "$label: ${spec#*=} was changed"
      i=$((i + 1))
    done
    h_left "$kept"
    [[ ${#H_LEFT[@]} -eq ${#H_OUTS[@]} ]] || fail "$label: left ${H_LEFT[*]}"
  fi
  rm -rf "${kept:?}"/* "$kept"/.[!.]*
}

# reject CLASS PATTERN ARG...: outputs absent, then present (under valgrind
# one of the two, in turn: the code path is the same). The outputs come
# first, so that a row ending with an option lacks its value.
reject() {
  local class=$1 re=$2
  shift 2
  h_count "$class" || return 0
  local label="row $H_ROWS [$class] fes $H_CMD $*"
  [[ $H_STRIDE -eq 1 || $((H_RUN % 2)) -eq 1 ]] && h_absent "$label" "$re" "$@"
  [[ $H_STRIDE -eq 1 || $((H_RUN % 2)) -eq 0 ]] && h_present "$class" "$label" "$re" "$@"
  return 0
}

# protect FILE...: files whose bytes the next reject_out rows must keep.
protect() {
  local f
  H_PROTECT=("$@")
  for f in "$@"; do
    cp -p "$f" "$SCRATCH/rows/.$(basename "$f").orig"
  done
}

# reject_out CLASS PATTERN ARG...: a row that names its own outputs.
reject_out() {
  local class=$1 re=$2 f
  shift 2
  h_count "$class" || return 0
  local label="row $H_ROWS [$class] fes $H_CMD $*"
  h_run "$SCRATCH/rows/$H_ROWS" "$@"
  h_judge "$label" "$re" "$SCRATCH/rows/$H_ROWS"
  for f in "${H_PROTECT[@]}"; do
    cmp -s "$f" "$SCRATCH/rows/.$(basename "$f").orig" || fail "$label: $f was changed"
  done
  # No temporary output file may be left anywhere.
  local left
  left=$(find "$SCRATCH" /proc -maxdepth 1 -name '*.tmp.*' 2>/dev/null | head -3)
  [[ -z $left ]] || fail "$label: temporary files left: $left"
}

# reject_unwritable OPT ARG...: the output option OPT, after the valid
# arguments ARG, naming a path that cannot be written: in a missing
# directory, under a regular file, a directory itself, empty, in a
# read-only directory (/proc: root writes anywhere else; and a chmod 555
# directory when not root).
reject_unwritable() {
  local opt=$1
  shift
  mkdir -p "$SCRATCH/outdir"
  : >"$SCRATCH/plainfile"
  reject_out output "nodir/x.out: cannot create: No such file" "$@" "$opt" nodir/x.out
  reject_out output "plainfile/x.out: cannot create: Not a directory" "$@" "$opt" plainfile/x.out
  reject_out output "outdir: cannot write: is a directory" "$@" "$opt" outdir
  reject_out output "outdir/: cannot write: is a directory" "$@" "$opt" outdir/
  reject_out output "empty output path" "$@" "$opt" ""
  reject_out output "/proc/x.out: cannot create" "$@" "$opt" /proc/x.out
  if [[ $(id -u) -ne 0 ]]; then
    mkdir -p "$SCRATCH/ro" && chmod 555 "$SCRATCH/ro"
    reject_out output "ro/x.out: cannot create: Permission denied" "$@" "$opt" ro/x.out
    chmod 755 "$SCRATCH/ro" && rmdir "$SCRATCH/ro"
  fi
}

# accept ARG...: a control row that must succeed with the outputs appended.
accept() {
  local dir=$SCRATCH/rows/ok
  rm -rf "$dir" && mkdir -p "$dir"
  h_out_args "$dir"
  h_run "$dir" "${H_ARGS[@]}" "$@"
  [[ $h_rc -eq 0 ]] || fail "control row fes $H_CMD $*: exit $h_rc: $(head -c 400 "$dir.err")"
  rm -rf "$dir"
}

# h_bytes N LOW: N pseudo-random bytes from LOW to 255, the same every run.
h_bytes() {
  LC_ALL=C awk -v n="$1" -v lo="$2" 'BEGIN { srand(7); for (i = 0; i < n; i++) printf "%c", lo + int(rand() * (256 - lo)) }'
}

# h_file LIST NAME TEXT PATTERN: write TEXT (printf escapes) to NAME and
# add "NAME|PATTERN" to the array LIST.
h_file() {
  local -n list=$1
  printf "$3" >"$2"
  list+=("$2|$4")
}

# hostile_csv_files PREFIX COL1 COL2: the hostile CSV files every reader
# must refuse, for a table whose columns are COL1,COL2 (t_ms,force_n,
# t_ms,alpha or t_ms,ref_n), named PREFIX*.csv. Defines H_CSV:
# "file|pattern" entries, the pattern naming the file, line and value.
hostile_csv_files() {
  local p=$1 h="$2,$3"
  H_CSV=()
  h_file H_CSV "${p}text.csv" "$h\n0,1\n10,abc\n20,2\n" "${p}text.csv:3: column '$3': 'abc' is not a finite number"
  h_file H_CSV "${p}suffix.csv" "$h\n0,1\n10,1.5x\n" "${p}suffix.csv:3: .*'1.5x'"
  h_file H_CSV "${p}ragged.csv" "$h\n0,1\n10,2,3\n" "${p}ragged.csv:3: expected 2 fields, found 3"
  h_file H_CSV "${p}short.csv" "$h\n0,1\n10\n" "${p}short.csv:3: expected 2 fields, found 1"
  h_file H_CSV "${p}emptyfield.csv" "$h\n0,1\n10,\n" "${p}emptyfield.csv:3: empty field in column '$3'"
  h_file H_CSV "${p}nan.csv" "$h\n0,1\n10,nan\n" "${p}nan.csv:3: .*'nan'"
  h_file H_CSV "${p}NaN.csv" "$h\n0,1\n10,NaN\n" "${p}NaN.csv:3: .*'NaN'"
  h_file H_CSV "${p}inf.csv" "$h\n0,1\n10,inf\n" "${p}inf.csv:3: .*'inf'"
  h_file H_CSV "${p}ninf.csv" "$h\n0,1\n-Infinity,1\n" "${p}ninf.csv:3: column '$2': '-Infinity'"
  h_file H_CSV "${p}huge.csv" "$h\n0,1\n10,1e999\n" "${p}huge.csv:3: .*'1e999' is out of range"
  h_file H_CSV "${p}hex.csv" "$h\n0,1\n10,0x1A\n" "${p}hex.csv:3: .*'0x1A'"
  h_file H_CSV "${p}binary.csv" "$h\n0,1\n\0\001\002binary\377\n" "${p}binary.csv:3: binary data"
  h_file H_CSV "${p}utf16.csv" '\377\376t\0_\0m\0s\0\n\0' "${p}utf16.csv:1: binary data"
  h_file H_CSV "${p}empty.csv" "" "${p}empty.csv: empty file"
  h_file H_CSV "${p}blank.csv" '\n# only a comment\n   \n' "${p}blank.csv: empty file"
  h_file H_CSV "${p}header.csv" "$h\n" "${p}header.csv: no data rows"
  # Three rows at one time: a pulse or data file refuses the second, a
  # reference (where two make a step) the third.
  h_file H_CSV "${p}dup.csv" "$h\n0,1\n20,1\n20,2\n20,3\n" "${p}dup.csv:[45]: .*(equal to|three times)"
  h_file H_CSV "${p}back.csv" "$h\n0,1\n20,1\n10,2\n" "${p}back.csv:4: .*before"
  h_file H_CSV "${p}far.csv" "$h\n0,1\n1e300,1\n" "${p}far.csv:3: .*1e\+300"
  h_file H_CSV "${p}manycols.csv" "$(printf 'c%d,' $(seq 1 300))x\n" "${p}manycols.csv:1: more than 256 columns"
  { printf '%s\n0,' "$h"; head -c 10000000 /dev/zero | tr '\0' '7'; printf '\n'; } >"${p}longline.csv"
  H_CSV+=("${p}longline.csv|${p}longline.csv:2: line longer than 1048576 bytes")
  h_bytes 3000 1 | tr '\n\r' 'xx' >"${p}noise.csv"
  H_CSV+=("${p}noise.csv|${p}noise.csv")
  mkdir -p "${p}dir.csv"
  H_CSV+=("${p}dir.csv|${p}dir.csv: is a directory")
  H_CSV+=("${p}absent.csv|${p}absent.csv: cannot open: No such file")
  # endless devices and FIFOs: refused before the first read (a FIFO
  # without a writer blocked the open forever, /dev/zero read on)
  H_CSV+=("/dev/zero|/dev/zero: is not a regular file \\(a device\\)" "/dev/urandom|/dev/urandom: is not a regular file \\(a device\\)")
  rm -f "${p}fifo.csv" && mkfifo "${p}fifo.csv"
  H_CSV+=("${p}fifo.csv|${p}fifo.csv: is not a regular file \\(a FIFO\\)")
}

# hostile_pulse_files: H_CSV for pulse files (t_ms,alpha), then what only
# a pulse file can get wrong. Defines H_PULSES.
hostile_pulse_files() {
  hostile_csv_files p_ t_ms alpha
  H_PULSES=("${H_CSV[@]}")
  h_file H_PULSES p_negalpha.csv 't_ms,alpha\n0,1\n30,-0.5\n' "p_negalpha.csv:3: alpha -0.5: must be >= 0"
  h_file H_PULSES p_negtime.csv 't_ms,alpha\n-5,1\n' "p_negtime.csv:2: pulse time -5 ms"
  h_file H_PULSES p_both.csv 't_ms,alpha,current_ma\n0,1,20\n' "p_both.csv:1: both 'alpha' and 'current_ma'"
  h_file H_PULSES p_negcurrent.csv 't_ms,current_ma\n0,20\n30,-25\n' "p_negcurrent.csv:3: current_ma -25"
  h_file H_PULSES p_three.csv '0,1,2\n30,1,2\n' "p_three.csv:1: 3 columns without a header"
  h_file H_PULSES p_names.csv 'time,amp\n0,1\n' "p_names.csv:1: no column 't_ms'"
  # (p_current.csv: fes identify and validate read currents as alpha =
  # current / --i-ident; fes simulate refuses them, hostile_simulate.sh)
}

# hostile_data_files: H_CSV for recordings (t_ms,force_n), then what only a
# recording can get wrong. Defines H_DATA.
hostile_data_files() {
  hostile_csv_files d_ t_ms force_n
  H_DATA=("${H_CSV[@]}")
  h_file H_DATA d_one.csv 't_ms,force_n\n0,1\n' "d_one.csv:2: only one data row"
  h_file H_DATA d_nohead.csv '0,1\n1,2\n' "d_nohead.csv:1: no column 't_ms'|d_nohead.csv:1: no header"
  h_file H_DATA d_nocol.csv 't_ms,other\n0,1\n1,2\n' "d_nocol.csv:1: no column 'force_n' \(columns: 't_ms', 'other'\)"
  h_file H_DATA d_notime.csv 'time,force_n\n0,1\n1,2\n' "d_notime.csv:1: no column 't_ms'"
  h_file H_DATA d_forcenan.csv 't_ms,force_n\n0,1\n1,2\n2,-nan\n' "d_forcenan.csv:4: .*'-nan'"
  printf 't_ms,force_n\n0,1\n1e7,2\n' >d_bigtime.csv
}

# hostile_ref_files: H_CSV for reference files (t_ms,ref_n), then what
# only a reference can get wrong. Defines H_REFS.
hostile_ref_files() {
  hostile_csv_files r_ t_ms ref_n
  H_REFS=("${H_CSV[@]}")
  h_file H_REFS r_neg.csv 't_ms,ref_n\n0,10\n50,-3\n' "r_neg.csv:3: reference -3 N: must be finite and >= 0"
  h_file H_REFS r_zero.csv 't_ms,ref_n\n0,10\n' "r_zero.csv: the reference must last more than 0 ms"
  h_file H_REFS r_three.csv '0,1,2\n30,1,2\n' "r_three.csv:1: 3 columns without a header"
  h_file H_REFS r_names.csv 'time,value\n0,1\n' "r_names.csv:1: no column 't_ms'"
  h_file H_REFS r_long.csv 't_ms,ref_n\n0,10\n2e8,10\n' "r_long.csv:3: time 200000000 ms: must be finite, >= 0 and <= 100000000"
}

# Bad train SPECs (simulate, identify, validate): the message names --train.
H_BAD_SPECS=("" banana cft cft30 cft30: :100 cft:100 30:100 cft30:100:5 cftx:100 cft30:abc
  cft0:100 cft-30:100 cft30:0 cft30:-100 cftnan:100 cft30:nan cftinf:100 cft30:inf
  cft0x10:100 cft30:1e999 cft1e-300:100 "cft30 :100" " cft30:100" cft30:100, ,cft30:100
  cft30:100,,rest:5 rest rest:0 rest:-1 rest:abc vft0:100 dft5:100 dft3:100 xft30:100
  CFT30:100 cft30:1e9 rest:2e8 cft1e-5:1e5 cft30:100,rest:99999999 file:
  "cft30:100;rest:5" "cft30:100 rest:5" $'cft30:100\nrest:5' "cft30:1_000" "cft٣٠:100")

# Bad REFs (control, tune): the message names --ref.
H_BAD_REFS=("" 80 80@ @100 80@@100 80@100@5 -5@100 80@0 80@-1 nan@100 80@nan inf@100 80@inf
  0x50@100 80@0x10 1e999@100 80@1e999 80@1e9 80@100, ,80@100 80@100,,90@100 "80 @100"
  " 80@100" 80@100,file:x file: "80@100;90@100" $'80@100\n90@100' "80N@100" "80@100ms"
  banana)

# hostile_json_files PREFIX: model files that must be refused (every
# command reads --model). Defines H_JSON: "file|pattern" entries.
hostile_json_files() {
  local p=$1 f
  H_JSON=()
  h_json() { printf '%s' "$2" >"$p$1.json"; H_JSON+=("$p$1.json|$3"); }
  local ok='"A": 2.2, "tau1": 45.5, "tau2": 80.25'
  h_json string "{\"params\": {$ok, \"Km\": \"0.3\"}}" "${p}string.json: params: 'Km' must be a number"
  h_json bool "{\"params\": {$ok, \"Km\": true}}" "${p}bool.json: params: 'Km' must be a number"
  h_json null "{\"params\": {$ok, \"Km\": null}}" "${p}null.json: params: 'Km' must be a number"
  h_json array "{\"params\": {$ok, \"Km\": [0.3]}}" "${p}array.json: params: 'Km' must be a number"
  h_json missing "{\"params\": {$ok}}" "${p}missing.json: params: missing 'Km'"
  h_json extra "{\"params\": {$ok, \"Km\": 0.3, \"Kmm\": 1}}" "${p}extra.json: params: unknown key 'Kmm'"
  h_json twice "{\"params\": {$ok, \"Km\": 0.3, \"Km\": 0.4}}" "${p}twice.json:1: duplicate object key"
  h_json alias "{\"params\": {$ok, \"Km\": 0.3, \"tau_c\": 20, \"tau_c_ms\": 20}}" "${p}alias.json: params: 'tau_c' given twice"
  h_json huge "{\"params\": {$ok, \"Km\": 1e999}}" "${p}huge.json:1: real number overflow"
  h_json bigint "{\"params\": {$ok, \"Km\": 99999999999999999999999}}" "${p}bigint.json:1: too big integer"
  h_json negative "{\"params\": {$ok, \"Km\": -0.3}}" "${p}negative.json: Km = -0.3: must be > 0"
  h_json zero_tau1 "{\"params\": {\"A\": 2, \"tau1\": 0, \"tau2\": 80, \"Km\": 0.3}}" "${p}zero_tau1.json: tau1 = 0 ms: must be > 0"
  h_json r0 "{\"params\": {$ok, \"Km\": 0.3, \"R0\": 0.5}}" "${p}r0.json: R0 = 0.5: must be >= 1"
  h_json nanlit "{\"params\": {$ok, \"Km\": NaN}}" "${p}nanlit.json:1: invalid token"
  h_json inflit "{\"params\": {$ok, \"Km\": Infinity}}" "${p}inflit.json:1: invalid token"
  h_json notobj '[1, 2, 3]' "${p}notobj.json: expected a JSON object"
  h_json number '42' "${p}number.json:1: '\\[' or '\\{' expected near '42'"
  h_json nostring '"params"' "${p}nostring.json:1: '\\[' or '\\{' expected"
  h_json noparams '{"model": "paper"}' "${p}noparams.json: no 'params' object"
  h_json paramsarray '{"params": [2.2, 45.5, 80.25, 0.3]}' "${p}paramsarray.json: 'params' must be an object"
  h_json truncated "{\"params\": {$ok, \"Km\"" "${p}truncated.json:1: "
  h_json trailing "{\"params\": {$ok, \"Km\": 0.3}} x" "${p}trailing.json:1: end of file expected"
  h_json comma "{\"params\": {$ok, \"Km\": 0.3,}}" "${p}comma.json:1: "
  h_json empty '' "${p}empty.json:1: "
  h_json fatigue_type "{\"params\": {$ok, \"Km\": 0.3}, \"fatigue\": 5}" "${p}fatigue_type.json: 'fatigue' must be an object"
  h_json fatigue_key "{\"params\": {$ok, \"Km\": 0.3}, \"fatigue\": {\"alpha_a\": 1}}" "${p}fatigue_key.json: fatigue: unknown key 'alpha_a'"
  h_json fatigue_tau "{\"params\": {$ok, \"Km\": 0.3}, \"fatigue\": {\"tau_fat\": -1}}" "${p}fatigue_tau.json: tau_fat = -1 ms: must be finite and > 0"
  h_json fatigue_bool "{\"params\": {$ok, \"Km\": 0.3}, \"fatigue\": {\"r0_follows_km\": 1}}" "${p}fatigue_bool.json: fatigue: 'r0_follows_km' must be true or false"
  h_json recruit_key "{\"params\": {$ok, \"Km\": 0.3}, \"recruitment\": {\"ar\": 1, \"Ar\": 1}}" "${p}recruit_key.json: recruitment: unknown key 'Ar'"
  h_json recruit_bs "{\"params\": {$ok, \"Km\": 0.3}, \"recruitment\": {\"bs\": 0}}" "${p}recruit_bs.json: bs = 0 mA\^-1: must be finite and > 0"
  h_json both "{\"params\": {$ok, \"Km\": 0.3, \"fatigue\": {}}, \"fatigue\": {}}" "${p}both.json: 'fatigue' given both inside and beside"
  # 100000 nested arrays: the parser's depth limit, not the stack.
  { printf '{"params": '; head -c 100000 /dev/zero | tr '\0' '['; } >"${p}deep.json"
  H_JSON+=("${p}deep.json|${p}deep.json:1: maximum parsing depth")
  printf '{"params": {"A": 2\0.2}}' >"${p}nul.json"
  H_JSON+=("${p}nul.json|${p}nul.json:1: binary data \\(a NUL byte\\)")
  printf '{"params": {"\377\376": 1}}' >"${p}utf8.json"
  H_JSON+=("${p}utf8.json|${p}utf8.json:1: unable to decode byte 0xff")
  h_bytes 2000 0 >"${p}random.json"
  H_JSON+=("${p}random.json|${p}random.json")
  mkdir -p "${p}dir.json"
  H_JSON+=("${p}dir.json|${p}dir.json: is a directory")
  H_JSON+=("${p}absent.json|${p}absent.json: cannot open: No such file")
  H_JSON+=("/dev/zero|/dev/zero: is not a regular file \\(a device\\)")
  rm -f "${p}fifo.json" && mkfifo "${p}fifo.json"
  H_JSON+=("${p}fifo.json|${p}fifo.json: is not a regular file \\(a FIFO\\)")
  unset -f h_json
}

# Bad values for options taking a number: each must be refused by name.
# One of each way a number goes wrong: empty; not numeric (letters, NaN,
# Inf, hex, a decimal comma, a space); numeric only in part (a bare
# exponent, two points, two signs); out of range.
H_BAD_NUMBERS=("" abc nan -inf 0x10 1,5 " 1" 1e 1.2.3 +-1 1e999 -1e999)
# Bad values for options taking a count or a seed.
H_BAD_COUNTS=("" abc -1 1.5 1e3 0x10 " 1" 99999999999999999999999)

# hostile_records_rows ARG...: the rows of the --data/--train options that
# identify and validate share; ARG are the command's other (valid)
# arguments. Needs rec.csv, a valid recording of cft30:1000 (0..1000 ms).
hostile_records_rows() {
  local spec
  hostile_data_files
  reject_files csv H_DATA "$@" --data @F --train cft30:1000
  reject_files csv H_DATA "$@" --data rec.csv --train cft30:1000 --data @F --train cft30:1000
  hostile_pulse_files
  reject_files csv H_PULSES "$@" --data rec.csv --train file:@F
  for spec in "${H_BAD_SPECS[@]}"; do
    reject spec "--train" "$@" --data rec.csv --train "$spec"
  done
  reject spec "--train 'rest:1000' \\(for rec.csv\\) has no pulse" "$@" --data rec.csv --train rest:1000
  reject spec "rec.csv: the recording .* do not overlap" "$@" --data rec.csv --train rest:5000,cft30:100
  reject records "1 --data but 0 --train" "$@" --data rec.csv
  reject records "2 --data but 1 --train" "$@" --data rec.csv --data rec.csv --train cft30:1000
  reject records "--data is required" "$@" --train cft30:1000
  local many=()
  for _ in $(seq 65); do many+=(--data rec.csv --train cft30:1000); done
  reject records "--data: at most 64 recordings" "$@" "${many[@]}"
  reject records "rec.csv:1: no column 'time' \\(columns: 't_ms', 'cn', 'force_n'\\); choose one with --time-col" \
    "$@" --data rec.csv --train cft30:1000 --time-col time
  reject records "rec.csv:1: no column ''" "$@" --data rec.csv --train cft30:1000 --force-col ""
  reject records "option '--time-col' given twice" "$@" --data rec.csv --train cft30:1000 --time-col t_ms --time-col t_ms
  for v in min "" S 1000 seconds; do
    reject records "--time-unit: '$v' is not s or ms" "$@" --data rec.csv --train cft30:1000 --time-unit "$v"
  done
  reject records "d_bigtime.csv:3: time 1e\\+10 ms is out of range" "$@" --data rec.csv --train cft30:1000 --time-unit s --data d_bigtime.csv --train cft30:1000
  for v in "${H_BAD_NUMBERS[@]}"; do
    reject records "--baseline: '$(re_quote "$v")' is (not a number|out of range)" "$@" --data rec.csv --train cft30:1000 --baseline "$v"
  done
  reject records "rec.csv: --baseline pre needs samples before the first pulse" "$@" --data rec.csv --train cft30:1000 --baseline pre
}

# hostile_loop_rows ARG...: the rows of the closed-loop options that
# control and tune share (cli/loop.c); ARG are the command's other valid
# arguments, without --model, --period and --ref.
hostile_loop_rows() {
  local opt v ref
  hostile_json_files m_
  reject_files json H_JSON "$@" --period 20 --ref 80@100 --model @F
  reject json "--model: empty model name" "$@" --period 20 --ref 80@100 --model ""
  reject json "--model: 'papr' is neither a preset" "$@" --period 20 --ref 80@100 --model papr
  reject json "--model is required" "$@" --period 20 --ref 80@100
  reject option "--period is required" "$@" --model paper --ref 80@100
  hostile_ref_files
  reject_files csv H_REFS "$@" --model paper --period 20 --ref file:@F
  for ref in "${H_BAD_REFS[@]}"; do
    reject ref "--ref" "$@" --model paper --period 20 --ref "$ref"
  done
  reject ref "--ref: reference piece 1 '80@100\\\\n90@100'" "$@" --model paper --period 20 --ref $'80@100\n90@100'
  reject ref "--ref: reference piece 1 '8{200}'" "$@" --model paper --period 20 --ref "$(head -c 100000 /dev/zero | tr '\0' 8)@100"
  reject ref "nope/r.csv: cannot open" "$@" --model paper --period 20 --ref file:nope/r.csv
  local loop=("$@" --model paper --ref 80@100)
  for opt in --alpha-max --alpha-min --kb --i-ident --i-max --rate-max --noise --dt; do
    reject_numbers loop "$opt" "${loop[@]}" --period 20
  done
  reject_numbers loop --period "${loop[@]}"
  for opt in --soft-start --delay; do
    reject_counts loop "$opt" "${loop[@]}" --period 20
  done
  for v in "" foo None CLAMP back-calc; do
    reject loop "--anti-windup: '$v' is not one of none, clamp, backcalc" "${loop[@]}" --period 20 --anti-windup "$v"
  done
  for v in "" foo Error meas; do
    reject loop "--derivative: '$v' is not one of measurement, error" "${loop[@]}" --period 20 --derivative "$v"
  done
  local period
  while IFS='|' read -r opt v pat; do
    period=(--period 20)
    [[ $opt == --period ]] && period=()
    # shellcheck disable=SC2086 # $v is one or more words on purpose
    reject loop "$pat" "${loop[@]}" "${period[@]}" $opt $v
  done <<'ROWS'
--period|0|--period: 0 must be > 0 ms
--period|-20|--period: -20 must be > 0 ms
--period|1e-300|1e\+302 pulses of 1e-300 ms: the limit is 10000000
--period|1e-8|pulses of 1e-08 ms: the limit is 10000000
--alpha-max|0|--alpha-max: 0 must be > 0
--alpha-max|-1|--alpha-max: -1 must be > 0
--alpha-min|-1|--alpha-min: -1 must be >= 0
--alpha-min|3|alpha_max = 2.6 \(from --i-max 130 mA\) must be above --alpha-min 3
--alpha-min|2 --alpha-max 1|--alpha-max 1 must be above --alpha-min 2
--alpha-min|1 --alpha-max 1|--alpha-max 1 must be above --alpha-min 1
--kb|0|--kb: 0 must be > 0
--kb|2|--kb: 2 must be <= 1
--i-ident|0|--i-ident: 0 must be > 0 mA
--i-ident|-50|--i-ident: -50 must be > 0 mA
--i-max|0|--i-max: 0 must be > 0 mA
--i-max|-3|--i-max: -3 must be > 0 mA
--rate-max|-0.1|--rate-max: -0.1 must be >= 0
--noise|-1|--noise: -1 must be >= 0 N
--noise|1e308|noise sd 1e\+308 N: must be finite, >= 0 and <= 1e\+300
--i-ident|1e308 --alpha-max 2|the largest current .* is not finite
--alpha-max|1e308|the largest current .* is not finite
--period|1e300|--period: 1e\+300 is above the limit of 1e\+06 ms
--period|1e8|--period: 100000000 is above the limit of 1e\+06 ms
--delay|6|delay of 6 pulses: the session has only 5
--delay|10000001|--delay: 10000001 is out of range
--soft-start|10000001|--soft-start: 10000001 is out of range
--dt|0|--dt: 0 must be > 0 ms
--dt|1e-5|step 1e-05 ms: must be finite and >= 0.0001 ms
--anti-windup|none --anti-windup clamp|option '--anti-windup' given twice
--period|20 --period 20|option '--period' given twice
--model|paper|option '--model' given twice
--alpha|2|unknown option '--alpha'
--i-m|100|unknown option '--i-m' \(did you mean '--i-max'\?\)
ROWS
  # By width: every current in use checked against --i-max, given or
  # defaulted (--current defaults to --i-ident), with the PID or the NMPC;
  # the widths' order; a derived alpha_max named by what the user gave.
  local w=("$@" --model ding2007 --period 25 --ref 80@100 --actuate width)
  reject loop "--current 1000 mA \(the default: --i-ident\) is above --i-max 60 mA" "${w[@]}" --i-ident 1000 --i-max 60
  reject loop "--current 1000 mA \(the default: --i-ident\) is above --i-max 60 mA" "${w[@]}" --i-ident 1000 --i-max 60 --controller nmpc
  reject loop "--current 400 mA is above --i-max 130 mA" "${w[@]}" --current 400
  reject loop "--current 130 mA for --width-max 600 us is 78 uC a phase: above the limit of 65 uC" "${w[@]}" --current 130 --width-max 600
  reject loop "--width-min 300 us must be below --width-max 200 us" "${w[@]}" --width-min 300 --width-max 200
  reject loop "^fes [a-z]*: alpha_max = 0.580389611 \(the width fraction at --width-max 300 us\) must be above --alpha-min 0.9$" "${w[@]}" --width-max 300 --alpha-min 0.9
}

# re_quote TEXT: TEXT as an extended regular expression matching itself.
re_quote() { printf '%s' "$1" | sed 's/[][\\.^$*+?(){}|/]/\\&/g'; }

# reject_files CLASS ENTRIES ARG...: one row per "file|pattern" entry of
# the array named ENTRIES, with @F in the arguments replaced by the file.
reject_files() {
  local class=$1 entry a
  local -n entries=$2
  shift 2
  for entry in "${entries[@]}"; do
    local args=()
    for a in "$@"; do args+=("${a//@F/${entry%%|*}}"); done
    reject "$class" "${entry#*|}" "${args[@]}"
  done
}

# reject_numbers CLASS OPT ARG...: OPT with each of H_BAD_NUMBERS after the
# valid arguments ARG; the message must name the option and the value.
reject_numbers() {
  local class=$1 opt=$2 v
  shift 2
  for v in "${H_BAD_NUMBERS[@]}"; do
    reject "$class" "$(re_quote "$opt"): '$(re_quote "$v")' is (not a number|out of range)" "$@" "$opt" "$v"
  done
}

# reject_counts CLASS OPT ARG...: the same with H_BAD_COUNTS, for an option
# taking a non-negative integer.
reject_counts() {
  local class=$1 opt=$2 v
  shift 2
  for v in "${H_BAD_COUNTS[@]}"; do
    if [[ -z $v ]]; then
      reject "$class" "$(re_quote "$opt"): empty value" "$@" "$opt" "$v"
    else
      reject "$class" "$(re_quote "$opt"): '$(re_quote "$v")' is (not a non-negative integer|out of range)" "$@" "$opt" "$v"
    fi
  done
}

hostile_finish() {
  local c summary=""
  for c in $(printf '%s\n' "${!H_CLASS[@]}" | sort); do
    summary+=" $c ${H_CLASS[$c]},"
  done
  echo "hostile $H_CMD: $H_ROWS rows:${summary%,} ($H_RUN run)"
  finish
}
