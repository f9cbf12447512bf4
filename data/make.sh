#!/usr/bin/env bash
# Regenerate the embedded "virtual subject": force recordings at 1 kHz made
# from Table 2 of the paper (the `paper` preset) with seeded white Gaussian
# measurement noise of sigma 2 N, for the identification protocol and the
# four validation trains of Fig. 4. Same fes, same seeds: same bytes.
#
# usage: data/make.sh [path/to/fes [outdir]]   (default build/fes, data/virtual-subject)
set -euo pipefail
fes=${1:-build/fes}
dir=${2:-$(dirname "$0")/virtual-subject}
mkdir -p "$dir"
make_rec() { # name spec seed
  "$fes" simulate --model paper --train "$2" --noise 2 --seed "$3" -o "$dir/$1.tmp"
  cut -d, -f1,3 "$dir/$1.tmp" >"$dir/$1.csv"
  rm -f "$dir/$1.tmp"
}
make_rec ident_cft80_cft30 cft80:1000,rest:500,cft30:1000,rest:500 1
make_rec val_cft100 cft100:1000,rest:500 2
make_rec val_cft80 cft80:1000,rest:500 3
make_rec val_cft50 cft50:1000,rest:500 4
make_rec val_cft30 cft30:1000,rest:500 5
