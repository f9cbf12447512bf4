#!/usr/bin/env bash
# The main job: until `fes paper` exists, simulate the paper's
# identification protocol with the paper's parameters.
set -euo pipefail
build=${1:-build}
out=out
mkdir -p "$out"
spec=cft80:1000,rest:500,cft30:1000,rest:500
"$build/fes" simulate --model paper --train "$spec" -o "$out/protocol.csv"
echo "wrote $out/protocol.csv"
