#!/usr/bin/env bash
# The main job: reproduce Ben Hmed et al. end to end with `fes paper` on the
# embedded virtual subject (data/virtual-subject), after `make build`.
# Writes the report, summary.json, the CSV traces and the figures to
# out/paper (OUT=DIR to change it) and says where they are.
#
# usage: scripts/run.sh [BUILD_DIR]   (default build; `make run` passes it)
set -euo pipefail
build=${1:-build}
out=${OUT:-out/paper}
# OpenMP threads that spin at barriers slow everything down on a shared
# machine; sleeping is as fast when the cores are free.
export OMP_WAIT_POLICY=${OMP_WAIT_POLICY:-PASSIVE}
start=$(date +%s%N)
"$build/fes" paper --out "$out"
end=$(date +%s%N)
ms=$(( (end - start) / 1000000 ))
printf 'the report is %s/report.md (summary.json, figures as PNG/SVG/.gp and CSV traces beside it); %d.%03d s\n' \
  "$out" $((ms / 1000)) $((ms % 1000))
