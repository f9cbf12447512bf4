# Numerical limits through the commands: extreme but valid parameters give
# output files without a NaN or an infinity, or one clear error (exit 2, one
# line, no file). (long_run.sh: an hour in constant memory.)
source "$(dirname "$0")/lib.bash"

# finite_or_refused LABEL OUT... -- CMD...: exit 0 with every OUT free of
# nan/inf, or exit 2 with one line and no OUT left.
finite_or_refused() {
  local label=$1 outs=() f
  shift
  while [[ $1 != -- ]]; do outs+=("$1"); shift; done
  shift
  rm -f "${outs[@]}"
  "$@" >out.txt 2>err.txt
  local rc=$?
  case $rc in
  0)
    for f in "${outs[@]}"; do
      [[ -s $f ]] || { fail "$label: $f missing or empty"; continue; }
      if grep -Eqiw -- 'nan|[-+]?inf|[-+]?infinity' "$f"; then
        fail "$label: $f holds $(grep -Eoiw -- 'nan|[-+]?inf|[-+]?infinity' "$f" | sort -u | tr '\n' ' ')"
      fi
    done
    ok_runs=$((ok_runs + 1))
    ;;
  2)
    [[ $(wc -l <err.txt) -eq 1 ]] || fail "$label: refused with $(wc -l <err.txt) lines: $(head -3 err.txt)"
    for f in "${outs[@]}"; do [[ -e $f ]] && fail "$label: refused but left $f"; done
    refused_runs=$((refused_runs + 1))
    ;;
  *) fail "$label: exit $rc: $(head -c 300 err.txt)" ;;
  esac
}

ok_runs=0 refused_runs=0
dur=$(scaled 1000 300)
n=0
while read -r what A tau1 tau2 Km R0 tau_c; do
  [[ -z $what || $what == \#* ]] && continue
  n=$((n + 1))
  # the instrumented passes take paper and every third set (both kinds of
  # outcome among them)
  full_scale || [[ $n -eq 1 || $((n % 3)) -eq 0 ]] || continue
  printf '{"params": {"A": %s, "tau1": %s, "tau2": %s, "Km": %s, "R0": %s, "tau_c": %s}}\n' \
    "$A" "$tau1" "$tau2" "$Km" "$R0" "$tau_c" >x.json
  finite_or_refused "simulate $what" f.csv -- \
    "$FES" simulate --model x.json --train "cft20:$dur,rest:500" -o f.csv
  finite_or_refused "simulate $what (dense)" f.csv -- \
    "$FES" simulate --model x.json --train "cft5:$((dur / 4)),dft30:$((dur / 4))" --noise 1 -o f.csv
  finite_or_refused "control $what" t.csv p.csv m.json -- \
    "$FES" control --model x.json --gains 0.0935,0.0012,0.1511 --period 20 --ref "100@$((dur / 2)),150@$((dur / 4))" \
    --volts-per-ma 0.01 -o t.csv --pulses p.csv --json m.json
  finite_or_refused "control $what (the paper's loop)" t.csv p.csv -- \
    "$FES" control --model x.json --gains 0.0935,0.0012,0.1511 --period 20 --ref "100@$((dur / 2))" \
    --alpha-max 1e9 --anti-windup none --derivative error -o t.csv --pulses p.csv
done <<'SETS'
# what                     A        tau1    tau2    Km      R0        tau_c
paper                      1.755    68.32   102.2   0.5631  1.6031    20
tau1-4e-5ms                1.755    4e-5    102.2   0.5631  1.6031    20
tau1-1e-6ms                1.755    1e-6    102.2   0.5631  1.6031    20
tau1-0.05ms                1.755    0.05    102.2   0.5631  1.6031    20
tau1-1e6ms                 1.755    1e6     102.2   0.5631  1.6031    20
tau1-1e300ms               1.755    1e300   102.2   0.5631  1.6031    20
tau2-0                     1.755    68.32   0       0.5631  1.6031    20
tau2-1e300ms               1.755    68.32   1e300   0.5631  1.6031    20
tau_c-1e-3ms               1.755    68.32   102.2   0.5631  1.6031    1e-3
tau_c-1e-300ms             1.755    68.32   102.2   0.5631  1.6031    1e-300
tau_c-1e300ms              1.755    68.32   102.2   0.5631  1.6031    1e300
A-1e-300                   1e-300   68.32   102.2   0.5631  1.6031    20
A-1e6                      1e6      68.32   102.2   0.5631  1.6031    20
A-1e300                    1e300    68.32   102.2   0.5631  1.6031    20
A-1.7e308                  1.7e308  68.32   102.2   0.5631  1.6031    20
Km-1e-300                  1.755    68.32   102.2   1e-300  1.6031    20
Km-1e300                   1.755    68.32   102.2   1e300   1.6031    20
R0-1                       1.755    68.32   102.2   0.5631  1         20
R0-1e300                   1.755    68.32   102.2   0.5631  1e300     20
R0-1.7e308                 1.755    68.32   102.2   0.5631  1.7e308   20
all-tiny                   1e-300   4e-5    0       1e-300  1         1e-300
all-huge                   1e300    1e300   1e300   1e300   1e300     1e300
huge-A-short-tau1          1e300    1e-3    1e300   1e-300  1e300     1e-3
SETS
echo "limits: $n parameter sets: $ok_runs runs with finite outputs, $refused_runs refused"
[[ $ok_runs -gt 0 && $refused_runs -gt 0 ]] || fail "expected both finite runs and refusals"

finish
