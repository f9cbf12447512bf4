#!/usr/bin/env bash
# Run every unit test and every CLI test under valgrind memcheck: no leak,
# no invalid access.
#  - Heavy tests scale down with FES_TEST_SCALE (default here 0.1; the tests
#    read it, tests/cli/lib.bash too).
#  - OpenMP runs one thread: its runtime keeps thread-local memory that
#    memcheck would report, and threads only multiply memcheck's cost.
#  - Unit tests run under valgrind directly, JOBS at a time.
#  - CLI tests run through ctest with FES_WRAP set: tests/cli/lib.bash then
#    starts every fes under valgrind, each process with its own log. A
#    valgrind error exits 99 (the test sees a wrong exit code), and any
#    non-empty log fails the pass even where a test did not check the code.
# Usage: scripts/valgrind.sh [BUILD_DIR]
set -euo pipefail
build=$(cd "${1:-build}" && pwd)
jobs=${JOBS:-2}
export FES_TEST_SCALE=${FES_TEST_SCALE:-0.1} OMP_NUM_THREADS=1
vg="valgrind -q --error-exitcode=99 --leak-check=full --show-leak-kinds=definite,indirect --errors-for-leak-kinds=definite,indirect"
logs=$build/valgrind-logs
rm -rf "$logs" && mkdir -p "$logs"
status=0

unit() {
  local t=$1 name start
  name=$(basename "$t")
  start=$(date +%s)
  # shellcheck disable=SC2086 # $vg is a command line on purpose
  if $vg "$t" >"$logs/$name.log" 2>&1; then
    echo "valgrind: $name clean ($(($(date +%s) - start)) s)"
  else
    echo "valgrind: $name FAILED (see $logs/$name.log)" >&2
    tail -30 "$logs/$name.log" >&2
    return 1
  fi
}
export -f unit
export vg logs
find "$build/tests" -maxdepth 1 -name 'test_*' -type f -perm -u+x | sort |
  xargs -P "$jobs" -I{} bash -c 'unit "$1"' _ {} || status=1

start=$(date +%s)
if ! FES_WRAP="$vg --log-file=$logs/fes.%p.log" \
     ctest --test-dir "$build" -L cli -j "$jobs" --output-on-failure; then
  status=1
fi
reports=0
for f in "$logs"/fes.*.log; do
  if [[ -s $f ]]; then
    reports=$((reports + 1))
    [[ $reports -le 5 ]] && { echo "valgrind: report in $f" >&2; head -40 "$f" >&2; }
  fi
done
runs=$(find "$logs" -name 'fes.*.log' | wc -l)
echo "valgrind: CLI tests: $runs fes runs, $reports with a report ($(($(date +%s) - start)) s)"
[[ $reports -eq 0 ]] || status=1
exit $status
