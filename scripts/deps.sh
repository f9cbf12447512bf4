#!/usr/bin/env bash
# Install the Debian packages that fes needs to build, test, run and benchmark,
# but only those that are missing, so the common case costs one dpkg query.
# Usage: scripts/deps.sh [--bench] [--check]   (--check: only report, exit 1 if any
# missing; --bench: also what `make bench` runs beside fes, scipy for bench/lab_identify.py)
# The live view (docs/view.md) needs libmicrohttpd, and uPlot from the npm
# registry, installed into ${BUILD:-build}/npm where CMake embeds it; its
# browser test needs chromium, chromium-driver and python3-selenium.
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
  libmicrohttpd-dev curl
  chromium chromium-driver python3-selenium python3-pil
)
if ((bench)); then pkgs+=(python3-scipy); fi
# (an npm that came with another Node.js, e.g. NodeSource's, will do)
command -v npm >/dev/null || pkgs+=(npm)

# uPlot for the live view's page, pinned (CMake embeds its dist/ files)
uplot() {
  local dir=${BUILD:-build}/npm
  [[ -s $dir/node_modules/uplot/dist/uPlot.iife.min.js ]] && return 0
  command -v npm >/dev/null || { echo "deps: no npm: the live view will have no chart" >&2; return 0; }
  mkdir -p "$dir"
  npm install --no-audit --no-fund --silent --prefix "$dir" uplot@1.6.32 >/dev/null ||
    echo "deps: npm install uplot@1.6.32 failed: the live view will have no chart" >&2
}

missing=()
for p in "${pkgs[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  [[ ${1:-} == --check ]] || uplot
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
uplot
