#!/usr/bin/env bash
# Run every benchmark executable; each prints its figures, and every
# `name: value unit` line is printed again with its ratio to the kept
# baseline (bench/baseline.tsv), so a regression shows at once. Then, if
# python3 has scipy, the lab script (bench/lab_identify.py) for the ratios of
# docs/benchmarks.md.
#
# usage: scripts/bench.sh [BUILD_DIR] [--update]
#   --update   write this run's figures as the new baseline (on purpose, at
#              a release: commit bench/baseline.tsv with a word on why)
# FES_BENCH_LAB=0 skips the lab script (about half a minute).
set -euo pipefail
build=build update=0
for a in "$@"; do
  case $a in
    --update) update=1 ;;
    *) build=$a ;;
  esac
done
src=$(cd "$(dirname "$0")/.." && pwd)
baseline=$src/bench/baseline.tsv
export FES_SRCDIR=$src OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
figures=$(mktemp)
trap 'rm -f "$figures"' EXIT

# Reprint a benchmark's output: figure lines get " [x R of baseline B]".
compare() {
  awk -v base="$baseline" -v out="$figures" '
    BEGIN { FS = "\t"; while ((getline l < base) > 0) { split(l, f, "\t"); b[f[1]] = f[2] } FS = " " }
    /^[A-Za-z0-9_]+: [-+0-9.eE]+( |$)/ {
      name = substr($1, 1, length($1) - 1); v = $2; unit = $3
      printf "%s\t%s\t%s\n", name, v, unit >> out
      if (name in b && b[name] + 0 != 0) printf "%s  [x%.2f of baseline %s]\n", $0, v / b[name], b[name]
      else print $0 "  [no baseline]"
      next
    }
    { print }'
}

for b in "$build"/bench/bench_*; do
  [[ -x $b ]] || continue
  echo "== $(basename "$b")"
  "$b" | compare
done

py=
for p in python3 /usr/bin/python3; do
  if "$p" -c 'import scipy' 2>/dev/null; then py=$p; break; fi
done
if [[ ${FES_BENCH_LAB:-1} != 0 && -n $py ]]; then
  echo "== lab_identify.py (scipy)"
  "$py" "$src/bench/lab_identify.py" --simulate | compare
  awk -F'\t' '{ v[$1] = $2 }
    END {
      if (("lab_identify_time" in v) && ("cli_identify_default_time" in v))
        printf "ratio_identify_lab_over_fes: %.4g x\n", v["lab_identify_time"] / v["cli_identify_default_time"]
      if (("lab_simulate_time" in v) && ("cli_simulate_6s_time" in v))
        printf "ratio_simulate_lab_over_fes: %.4g x\n", v["lab_simulate_time"] / (v["cli_simulate_6s_time"] / 1000)
    }' "$figures" | compare
elif [[ ${FES_BENCH_LAB:-1} != 0 ]]; then
  echo "== lab_identify.py skipped: python3 has no scipy (Debian: apt-get install python3-scipy)"
fi

# fes.population on a dask LocalCluster against the local path (optional)
if ls "$build"/python/fes.*.so >/dev/null 2>&1 && /usr/bin/python3 -c 'import distributed' 2>/dev/null; then
  echo "== bench_population.py (dask.distributed)"
  PYTHONPATH=$build/python /usr/bin/python3 "$src/bench/bench_population.py" 2>/dev/null | compare
else
  echo "== bench_population.py skipped: no Python module or no dask.distributed (Debian: python3-distributed)"
fi

if [[ $update == 1 ]]; then
  { printf '# scripts/bench.sh --update, %s, %s (%s cores): name, value, unit\n' \
      "$(git -C "$src" rev-parse --short HEAD 2>/dev/null || echo unknown)" \
      "$(lscpu 2>/dev/null | sed -n 's/^Model name: *//p' | head -1)" "$(nproc)"
    sort -u -t$'\t' -k1,1 "$figures"; } >"$baseline"
  echo "baseline written: $baseline ($(wc -l <"$baseline") figures)"
fi
