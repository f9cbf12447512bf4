#!/usr/bin/env bash
# pid_standalone.sh - src/pid.c builds alone, with libc and libm only, as a
# stimulator's firmware would build it: it must compile with the project's
# warnings, reference no symbol outside a short libc/libm list (so no fes_*,
# no allocator, no stdio), define no global data, and link with a tiny main
# using nothing but -lm.
#
# SPDX-License-Identifier: MIT
set -euo pipefail

: "${SRCDIR:?SRCDIR must name the source tree}"
work=${SCRATCH:-$(mktemp -d)}
mkdir -p "$work"
cc=${CC:-cc}
flags=(-std=c11 -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wstrict-prototypes
       -Wmissing-prototypes -Wvla -Wdouble-promotion -Werror -ffp-contract=off
       -I"$SRCDIR/include")

# What pid.o may need: libm, memset, and assert's failure hook.
allowed='^(nextafter|fabs|fmin|fmax|memset|__assert_fail|__assert|__isnan|__isinf|__finite)$'

fail() { echo "pid_standalone: $*" >&2; exit 1; }

for opt in -O0 -O2 "-O2 -DNDEBUG"; do
    # shellcheck disable=SC2086 # $opt is a list of flags on purpose
    "$cc" "${flags[@]}" $opt -c "$SRCDIR/src/pid.c" -o "$work/pid.o" ||
        fail "src/pid.c does not compile alone ($opt)"
    while read -r sym; do
        [[ $sym =~ $allowed ]] || fail "pid.o ($opt) needs '$sym', which is not libc/libm"
    done < <(nm -u "$work/pid.o" | awk '{print $NF}')
    # Defined symbols: code and read-only data only (no state shared
    # between controllers; nothing for a second controller to race on).
    while read -r type sym; do
        case $type in
        T | t | R | r | N | n) ;;
        *) fail "pid.o ($opt) defines '$sym' of type '$type' (writable global data)" ;;
        esac
    done < <(nm --defined-only "$work/pid.o" | awk 'NF == 3 {print $2, $3}')
done

cat >"$work/main.c" <<'EOF'
/* The paper's first pulse, Table 1 gains, 80 N step from rest: 19.664. */
#include <math.h>
#include <stdio.h>

#include "fes/pid.h"

int main(void)
{
    fes_pid_gains g;
    fes_pid_options o;
    fes_pid pid;
    fes_pid_gains_table1(&g);
    fes_pid_options_paper(&o);
    if (fes_pid_init(&pid, &g, &o, NULL) != FES_OK)
        return 1;
    double alpha = fes_pid_update(&pid, 80.0, 0.0);
    printf("%.9g\n", alpha);
    return fabs(alpha - 19.664) < 1e-12 ? 0 : 1;
}
EOF
"$cc" "${flags[@]}" -O2 -c "$work/main.c" -o "$work/main.o"
"$cc" "${flags[@]}" -O2 -c "$SRCDIR/src/pid.c" -o "$work/pid.o"
# Only libc (implicit) and libm: a reference to any libfes function fails here.
"$cc" "$work/main.o" "$work/pid.o" -lm -o "$work/pid_demo" ||
    fail "pid.o does not link with libc and libm alone"
out=$("$work/pid_demo") || fail "standalone demo gave $out, expected 19.664"
[[ $out == 19.664 ]] || fail "standalone demo printed '$out', expected 19.664"
echo "pid_standalone: ok (alpha $out)"
