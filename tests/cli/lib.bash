# Helpers for the CLI tests (sourced, not a test itself).
# Environment from ctest: FES, REFSIM, FIXTURES, SRCDIR, SCRATCH.
set -u
: "${FES:?}" "${SCRATCH:?}"
rm -rf "$SCRATCH" && mkdir -p "$SCRATCH"
cd "$SCRATCH" || exit 1
failures=0

# Under an instrumented pass (scripts/valgrind.sh) every fes run goes
# through FES_WRAP ("valgrind -q --error-exitcode=99 ..."). A wrapper in
# place of the binary wraps the direct calls of "$FES" too.
# FES_BIN stays the real binary (its directory is the build's). The
# wrapper names its tool by absolute path: a test may run fes with a PATH
# that has neither gnuplot nor valgrind on it.
FES_BIN=$FES
if [[ -n ${FES_WRAP:-} ]]; then
  wrap_tool=$(command -v "${FES_WRAP%% *}") || { echo "FES_WRAP: ${FES_WRAP%% *} not found" >&2; exit 1; }
  [[ $FES_WRAP == *" "* ]] && wrap_tool+=" ${FES_WRAP#* }"
  printf '#!/bin/sh\nexec %s "%s" "$@"\n' "$wrap_tool" "$FES" >"$SCRATCH/fes-wrapped"
  chmod +x "$SCRATCH/fes-wrapped"
  FES=$SCRATCH/fes-wrapped
fi

# FES_TEST_SCALE (default 1) scales heavy work down in the instrumented
# passes. scaled N [MIN]: N times the scale, rounded, at least MIN (1).
# full_scale: true at scale 1, where the tests check accuracy too.
FES_TEST_SCALE=${FES_TEST_SCALE:-1}
scaled() { awk -v n="$1" -v s="$FES_TEST_SCALE" -v m="${2:-1}" 'BEGIN{v = int(n * s + 0.5); print (v < m ? m : v)}'; }
full_scale() { awk -v s="$FES_TEST_SCALE" 'BEGIN{exit !(s >= 1)}'; }

fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }

# expect_fail CODE REGEX -- cmd...: exit status CODE, stderr one line matching REGEX.
expect_fail() {
  local code=$1 re=$2; shift 3
  "$@" >"$SCRATCH/out.txt" 2>"$SCRATCH/err.txt"
  local rc=$?
  if [[ $rc -ne $code ]]; then fail "$* -> exit $rc, expected $code; stderr: $(cat "$SCRATCH/err.txt")"; return; fi
  if ! grep -Eq -- "$re" "$SCRATCH/err.txt"; then fail "$* -> stderr '$(cat "$SCRATCH/err.txt")' lacks /$re/"; fi
  local lines; lines=$(wc -l <"$SCRATCH/err.txt")
  if [[ $lines -ne 1 ]]; then fail "$* -> $lines lines on stderr, expected 1"; fi
}

expect_ok() {
  "$@" >"$SCRATCH/out.txt" 2>"$SCRATCH/err.txt" || fail "$* -> exit $?; stderr: $(cat "$SCRATCH/err.txt")"
}

no_file() { [[ ! -e $1 ]] || fail "$1 exists but should not"; ls "$(dirname "$1")" | grep -q '\.tmp\.' && fail "temporary file left in $(dirname "$1")"; return 0; }

# max_abs_diff A.csv B.csv COLA COLB: largest |A[colA] - B[colB]| over rows matched by line.
max_abs_diff() {
  paste -d, <(tail -n +2 "$1" | cut -d, -f"$3") <(tail -n +2 "$2" | cut -d, -f"$4") |
    awk -F, 'BEGIN{m=0} {d=$1-$2; if(d<0)d=-d; if(d>m)m=d} END{printf "%.3e\n", m}'
}

# json_top FILE KEY: a top-level value of fes's JSON (indented by two
# spaces per level, one key per line); json_in FILE OBJ KEY: a value inside
# the top-level object OBJ.
json_top() { awk -v k="\"$2\":" '$1 == k && /^  "/ {v = $2; sub(/,$/, "", v); print v; exit}' "$1"; }
json_in() {
  awk -v o="\"$2\":" -v k="\"$3\":" '/^  "/ {inside = ($1 == o)} inside && $1 == k && /^    "/ {v = $2; sub(/,$/, "", v); print v; exit}' "$1"
}

finish() {
  if [[ $failures -ne 0 ]]; then echo "$failures failure(s)" >&2; exit 1; fi
  echo ok
}
