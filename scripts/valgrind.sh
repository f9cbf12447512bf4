#!/usr/bin/env bash
# Run every unit test under valgrind memcheck: no leak, no invalid access.
# Heavy tests scale down with FES_TEST_SCALE; OpenMP runs one thread (its
# runtime keeps thread-local memory that memcheck would report).
set -euo pipefail
build=${1:-build}
export FES_TEST_SCALE=${FES_TEST_SCALE:-0.1} OMP_NUM_THREADS=1
status=0
for t in "$build"/tests/test_*; do
  [[ -x $t ]] || continue
  if ! valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite,indirect \
       "$t" >"$build/valgrind-$(basename "$t").log" 2>&1; then
    echo "valgrind: $(basename "$t") FAILED (see $build/valgrind-$(basename "$t").log)" >&2
    tail -30 "$build/valgrind-$(basename "$t").log" >&2
    status=1
  else
    echo "valgrind: $(basename "$t") clean"
  fi
done
exit $status
