#!/usr/bin/env bash
# Build the libFuzzer harnesses (clang, ASan + UBSan) and run each target
# for FUZZ_SECONDS (default 600) on one core. See docs/fuzzing.md.
# Usage: scripts/fuzz.sh [spec] [csv] [json] [ref] [proto] [sm2] [sm4] [gptext] [view]   (default: all nine)
# Environment: FUZZ_SECONDS, FUZZ_BUILD (default build-fuzz), JOBS (build
#   parallelism, at most 2), CMAKE_FLAGS (extra cmake flags, as for make),
#   FUZZ_ARGS (extra libFuzzer flags for every run).
# The seeds in fuzz/corpus/<t> are copied to FUZZ_BUILD/corpus/<t>, which is
# where new inputs go, so running never modifies the repository. Exit status
# 1 if any target found a crash, leak, UB, broken invariant or hang; the
# input is then in FUZZ_BUILD/artifacts/<t>/ (keep it in fuzz/regress/<t>/).
set -euo pipefail
cd "$(dirname "$0")/.."

secs=${FUZZ_SECONDS:-600}
build=${FUZZ_BUILD:-build-fuzz}
jobs=${JOBS:-2}
((jobs > 2)) && jobs=2
targets=("$@")
((${#targets[@]})) || targets=(spec csv json ref proto sm2 sm4 gptext view)
# Inputs up to 2 MiB in part of the CSV run reach the 1 MiB line limit.
csv_big_len=$((2 << 20))

# Debug (assertions on) at -O1: the usual trade between speed and traces.
# shellcheck disable=SC2086
cmake -S . -B "$build" -DCMAKE_C_COMPILER=clang -DCMAKE_BUILD_TYPE=Debug \
  -DCMAKE_C_FLAGS_DEBUG="-O1 -g" -DFES_FUZZ=ON -DFES_SANITIZE=address,undefined \
  -DFES_OPENMP=OFF -DFES_BUILD_TESTS=OFF -DFES_BUILD_CLI=OFF ${CMAKE_FLAGS:-} >/dev/null
cmake --build "$build" -j "$jobs" --target "${targets[@]/#/fuzz_}"

export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
mkdir -p "$build/logs"
status=0
summary=()

# run TARGET SECONDS NAME [flags and extra corpus dirs...]: one libFuzzer
# run, new inputs in corpus/NAME (libFuzzer writes to the first directory
# only), output in logs/NAME.log; appends a summary line.
run() {
  local t=$1 s=$2 name=$3
  shift 3
  local corpus=$build/corpus/$name art=$build/artifacts/$t
  mkdir -p "$corpus" "$art"
  local dirs=("$corpus")
  [[ -d fuzz/regress/$t ]] && dirs+=("fuzz/regress/$t")
  # Exec-time scaling: a SPEC such as cft1:1e7 legitimately builds 10^7
  # pulses (seconds under ASan); without it such inputs would take most of
  # the time while exercising no more code than cft1:10.
  local args=(-max_total_time="$s" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
              -entropic_scale_per_exec_time=1 -artifact_prefix="$art/")
  [[ -f fuzz/$t.dict ]] && args+=(-dict="fuzz/$t.dict")
  echo "fuzz: $name for $s s"
  local rc=0
  # shellcheck disable=SC2086
  "$build/fuzz/fuzz_$t" "${args[@]}" ${FUZZ_ARGS:-} "${dirs[@]}" "$@" \
    >"$build/logs/$name.log" 2>&1 || rc=$?
  local execs cov
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$build/logs/$name.log" | tail -1)
  cov=$(grep -Eo 'cov: [0-9]+ ft: [0-9]+ corp: [0-9]+/[0-9]+[a-zA-Z]*' "$build/logs/$name.log" |
        tail -1)
  summary+=("$(printf '%-9s %5s s  %10s execs  %s  exit %s' "$name" "$s" "${execs:-?}" \
                      "${cov:-?}" "$rc")")
  if ((rc != 0)); then
    status=1
    echo "fuzz: $name FAILED (exit $rc); last lines of $build/logs/$name.log:" >&2
    tail -40 "$build/logs/$name.log" >&2
  fi
}

for t in "${targets[@]}"; do
  mkdir -p "$build/corpus/$t"
  cp -n fuzz/corpus/"$t"/* "$build/corpus/$t/"
  if [[ $t == csv ]]; then
    # Two thirds at the default length, then long inputs: seeds with a line
    # just under and just over FES_CSV_MAX_LINE, kept in their own corpus.
    big=$build/corpus/csv-big
    mkdir -p "$big"
    { printf 't_ms,force_n\n0,'; head -c $((1 << 20)) /dev/zero | tr '\0' 1; printf '\n'; } \
      >"$big/line-over-limit"
    { printf 't_ms,force_n\n'; head -c $(((1 << 20) - 3)) /dev/zero | tr '\0' ' '
      printf '0,1\n'; } >"$big/line-at-limit"
    run csv $((secs * 2 / 3)) csv
    run csv $((secs - secs * 2 / 3)) csv-big -max_len=$csv_big_len -len_control=0 \
      "$build/corpus/csv"
  elif [[ $t == spec ]]; then
    # Past 4096 bytes (libFuzzer's default) to reach the 4 KiB path limit.
    run spec "$secs" spec -max_len=8192
  else
    run "$t" "$secs" "$t"
  fi
done

echo
echo "fuzz summary (logs in $build/logs):"
printf '  %s\n' "${summary[@]}"
exit $status
