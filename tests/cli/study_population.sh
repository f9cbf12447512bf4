# fes study population: the distribution's percentiles in the JSON are
# those of the per-subject CSV (numpy's linear interpolation, here in awk);
# subject i is the same for N = 50 and N = 500 and for any thread count; the
# scenarios' columns, the JSON's keys, the progress line, the figure.
source "$(dirname "$0")/lib.bash"

spread=A=0.3,tau1=0.2,Km=0.3
common=(--model paper --spread "$spread" --seed 11)
gains=(--gains 0.0935,0.0012,0.1511)

# --- N = 50 and N = 500 (the PID alone: cheap), the first 50 rows equal ---
expect_ok "$FES" study population "${common[@]}" "${gains[@]}" --ref 80@300,130@300 --subjects 50 \
  --subjects-csv p50.csv --json p50.json
grep -q 'subjects' err.txt || fail "no progress line on stderr: $(cat err.txt)"
grep -Eq '^pid +mse ' out.txt || fail "no table on stdout: $(cat out.txt)"
expect_ok "$FES" study population "${common[@]}" "${gains[@]}" --ref 80@300,130@300 --subjects 500 \
  --subjects-csv p500.csv
[[ $(head -1 p50.csv) == subject,A,tau1,Km,pid_mse,pid_rmse,pid_iae ]] ||
  fail "columns: $(head -1 p50.csv)"
[[ $(wc -l <p50.csv) -eq 51 && $(wc -l <p500.csv) -eq 501 ]] || fail "rows: $(wc -l p50.csv p500.csv)"
cmp -s p50.csv <(head -51 p500.csv) || fail "subjects 0-49 differ between N = 50 and N = 500"

# --- percentiles of the JSON against those computed from the CSV ---
# pct COL Q: numpy.percentile(column COL, 100 Q), linear interpolation
pct() {
  tail -n +2 p50.csv | cut -d, -f"$1" | sort -g |
    awk -v q="$2" '{v[NR] = $1} END {h = q * (NR - 1); lo = int(h); f = h - lo;
      hi = lo + 1 < NR ? lo + 1 : lo; printf "%.17g\n", v[lo + 1] + f * (v[hi + 1] - v[lo + 1])}'
}
# jstat METRIC KEY: scenarios.pid.METRIC.KEY of p50.json
jstat() {
  awk -v m="\"$1\":" -v k="\"$2\":" '$1 == "\"pid\":" {p = 1} p && $1 == m {q = 1}
    q && $1 == k {v = $2; sub(/,$/, "", v); print v; exit}' p50.json
}
col=5
for m in mse rmse iae; do
  for kq in median:0.5 p5:0.05 p95:0.95; do
    k=${kq%%:*} q=${kq#*:}
    want=$(pct "$col" "$q") got=$(jstat "$m" "$k")
    awk -v a="$want" -v b="$got" 'BEGIN {d = a - b; if (d < 0) d = -d; exit !(d <= 1e-9 * (a < 0 ? -a : a))}' ||
      fail "pid $m $k: JSON $got, from the CSV $want"
  done
  col=$((col + 1))
done
worst=$(tail -n +2 p50.csv | sort -t, -k5 -g | tail -1 | cut -d, -f1)
grep -A4 '"worst"' p50.json | grep -q "\"subject\": $worst," || fail "worst subject is not $worst"
for key in subjects seed spread scenarios; do
  grep -q "^  \"$key\":" p50.json || fail "p50.json has no $key"
done
[[ $(json_top p50.json subjects) == 50 && $(json_top p50.json seed) == 11 ]] ||
  fail "subjects/seed: $(json_top p50.json subjects) $(json_top p50.json seed)"
grep -q '"failed": \[\]' p50.json || fail "a failure among the nominal subjects"

# --- all three scenarios, one thread or two: the same bytes ---
expect_ok "$FES" study population "${common[@]}" "${gains[@]}" --tune --nmpc --subjects 3 \
  --ref 100@200 --threads 1 --subjects-csv t1.csv --json t1.json
expect_ok "$FES" study population "${common[@]}" "${gains[@]}" --tune --nmpc --subjects 3 \
  --ref 100@200 --threads 2 --subjects-csv t2.csv
cmp -s t1.csv t2.csv || fail "the subjects depend on --threads"
[[ $(head -1 t1.csv) == subject,A,tau1,Km,pid_mse,pid_rmse,pid_iae,pid_tuned_mse,pid_tuned_rmse,pid_tuned_iae,nmpc_mse,nmpc_rmse,nmpc_iae ]] ||
  fail "columns: $(head -1 t1.csv)"
for s in pid pid_tuned nmpc; do grep -q "\"$s\": {" t1.json || fail "t1.json lacks scenario $s"; done

# --- a failed subject: R0 below 1 is outside the model ---
expect_ok "$FES" study population --model paper --spread R0=0.8 --subjects 20 --ref 80@100 \
  "${gains[@]}" --json f.json --subjects-csv f.csv
nf=$(grep '"n_failed"' f.json | head -1 | tr -dc 0-9)
want=$(tail -n +2 f.csv | awk -F, '$2 < 1 {n++} END {print n + 0}')
[[ $nf == "$want" && $nf -gt 0 ]] || fail "n_failed $nf, subjects with R0 < 1: $want"

# --- resampled from fitted subjects: each subject one of the rows ---
printf 'subject,A,tau1\n0,1.2,60\n1,2.4,80\n2,1.9,71.5\n' >fits.csv
expect_ok "$FES" study population --model paper --resample fits.csv --subjects 30 --ref 80@100 \
  "${gains[@]}" --subjects-csv r.csv --json r.json
[[ $(head -1 r.csv) == subject,pool_row,A,tau1,pid_mse,pid_rmse,pid_iae ]] || fail "columns: $(head -1 r.csv)"
bad=$(tail -n +2 r.csv | awk -F, 'BEGIN {a[0] = 1.2; t[0] = 60; a[1] = 2.4; t[1] = 80; a[2] = 1.9; t[2] = 71.5}
  !($2 in a) || $3 != a[$2] || $4 != t[$2] {n++} END {print n + 0}')
[[ $bad == 0 ]] || fail "$bad subjects are not their pool row"
[[ $(tail -n +2 r.csv | cut -d, -f2 | sort -u | wc -l) == 3 ]] || fail "not every fitted subject drawn"
grep -q '"pool": {' r.json || fail "r.json has no pool"

# --- the figure ---
if command -v gnuplot >/dev/null; then
  expect_ok "$FES" study population "${common[@]}" "${gains[@]}" --ref 80@100 --subjects 10 --plot pop.png
  [[ -s pop.png && -s pop.gp ]] || fail "no figure"
fi
finish
