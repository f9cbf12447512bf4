#!/usr/bin/env bash
# Install the Debian packages that fes needs to build, test, run and benchmark,
# but only those that are missing, so the common case costs one dpkg query.
# Usage: scripts/deps.sh [--bench] [--check]   (--check: only report, exit 1 if any
# missing; --bench: also what `make bench` runs beside fes, scipy for bench/lab_identify.py)
set -euo pipefail
bench=0
if [[ ${1:-} == --bench ]]; then bench=1; shift; fi

pkgs=(
  build-essential cmake pkg-config
  libgsl-dev libjansson-dev libcmocka-dev
  gnuplot-nox
  valgrind clang libclang-rt-dev
  procps
  time
  python3-dev python3-numpy python3-pytest python3-matplotlib
  python3-distributed
)
if ((bench)); then pkgs+=(python3-scipy); fi

missing=()
for p in "${pkgs[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  exit 0
fi
if [[ ${1:-} == --check ]]; then
  echo "missing packages: ${missing[*]}" >&2
  exit 1
fi

echo "deps: installing ${missing[*]}" >&2
sudo=""
if [[ $(id -u) -ne 0 ]]; then
  if command -v sudo >/dev/null; then sudo=sudo; else
    echo "deps: need root (or sudo) to install: ${missing[*]}" >&2; exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
if ! $sudo apt-get install -y --no-install-recommends "${missing[@]}" >/dev/null; then
  $sudo apt-get update >/dev/null
  $sudo apt-get install -y --no-install-recommends "${missing[@]}" >/dev/null
fi
