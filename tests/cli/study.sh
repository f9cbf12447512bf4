# fes study: a scaled-down run produces every file; the same seed gives the
# same numbers (whatever the thread count); the tables say what the library
# says (the constant amplitude fails first, the safe loops stay within
# 130 mA); the fit in the report is the one `fes identify` makes from the
# files it wrote; help; and every bad input exits 2 with one line and
# writes nothing.
source "$(dirname "$0")/lib.bash"

# below A B: A < B as numbers.
below() { awk -v a="$1" -v b="$2" 'BEGIN{exit !(a < b)}'; }
# col FILE KEY COLUMN: the value of COLUMN (1-based) on the row whose first field is KEY.
col() { awk -F, -v k="$2" -v c="$3" '$1 == k {print $c; exit}' "$1"; }

run=(--scale 0.05 --seed 3)
expect_ok "$FES" study --out d1 "${run[@]}"
for f in study.md study.json session.csv session_bursts.csv endurance.csv robust.csv \
  robust_traces.csv ident_data.csv ident_pulses.csv ident_bursts.csv; do
  [[ -s d1/$f ]] || fail "missing $f"
done
for s in constant paper_table1 pso_paper table1_safe pso_safe; do
  [[ -s d1/endurance_$s.csv ]] || fail "missing endurance_$s.csv"
done
for fig in session endurance robust ident; do
  [[ -s d1/$fig.gp ]] || fail "missing $fig.gp"
  if gnuplot -e 'set terminal svg' >/dev/null 2>&1; then
    [[ -s d1/$fig.svg && -s d1/$fig.png ]] || fail "missing $fig.svg or $fig.png"
  fi
done
ls d1 | grep -q '\.tmp\.' && fail "temporary file left in d1"

# the report: four tables, the README paragraph, the scale said
for h in "## 1. A long session" "## 2. Holding 100 N under fatigue" \
  "## 3. The tuned controller" "## 4. Identifying the fatigue model" "## README paragraph"; do
  grep -qF "$h" d1/study.md || fail "study.md lacks '$h'"
done
grep -q "scaled down" d1/study.md || fail "study.md does not say it is scaled down"
grep -qF "## 6. The knee" d1/study.md || fail "study.md lacks part 6 (the knee)"
for f in knee.csv knee_trace.csv; do [[ -s d1/$f ]] || fail "missing $f"; done
for k in provenance settings plant session tuning endurance robustness identification knee readme; do
  grep -q "^  \"$k\": " d1/study.json || fail "study.json lacks $k"
done
[[ $(head -1 d1/session.csv) == "t_s,force_n,a_n_per_ms,tau1_ms,km" ]] || fail "session header"
[[ $(head -1 d1/endurance_pso_safe.csv) == "t_s,ref_n,force_n,mean_n,alpha,current_ma" ]] ||
  fail "endurance trace header"
# 29 robustness cases (1 + 8 + 16 + 3 noise levels + 1 delay), a header
[[ $(wc -l <d1/robust.csv) -eq 30 ]] || fail "robust.csv rows: $(wc -l <d1/robust.csv)"

# what the tables say: the open loop fails first; the safe loops never pass
# 130 mA; the paper's unbounded loop does
held_c=$(col d1/endurance.csv constant 4) held_s=$(col d1/endurance.csv pso_safe 4)
below "$held_c" "$held_s" || fail "constant held $held_c s, the safe PSO PID $held_s s"
for s in constant table1_safe pso_safe; do
  awk -F, 'NR > 1 && $6 > 130 + 1e-9 {exit 1}' d1/endurance_$s.csv || fail "$s above 130 mA"
done
[[ $(col d1/endurance.csv paper_table1 10) -gt 0 ]] || fail "the paper's loop never above 130 mA"
awk -F, 'NR > 1 && $13 > 130 + 1e-9 {exit 1}' d1/robust.csv || fail "a robustness case above 130 mA"

# the same seed, the same numbers, with 2 threads too
expect_ok "$FES" study --out d2 "${run[@]}" --threads 2
for f in d1/*.csv; do
  cmp -s "$f" "d2/${f#d1/}" || fail "$f differs between two runs of the same seed"
done
# without OpenMP --threads 2 runs one thread: the comparison then checks the
# seed alone, and says so
if ! ldd "$FES" 2>/dev/null | grep -q 'libgomp\|libomp'; then
  echo "note: fes is built without OpenMP: --threads 2 ran one thread (thread independence not tested)" >&2
fi
# another seed, other noise
expect_ok "$FES" study --out d3 --scale 0.02 --seed 4
cmp -s d1/ident_data.csv d3/ident_data.csv && fail "seeds 3 and 4 gave the same recording"

# the fit of the report is what fes identify makes of the files it wrote
expect_ok "$FES" identify --data d1/ident_data.csv --train file:d1/ident_pulses.csv \
  --model ding2003-fatigue --free A,tau1,tau2,Km,alpha_A,alpha_tau1,alpha_Km,tau_fat \
  --seed 3 --runs 2 --threads 1 --json id.json -q
for k in A tau1 tau2 Km; do
  want=$(awk -v k="\"$k\":" '/"fit": \{/ {f = 1} f && $1 == k {v = $2; sub(/,$/, "", v); print v; exit}' d1/study.json)
  got=$(json_in id.json params "$k")
  awk -v a="$want" -v b="$got" 'BEGIN{d = a - b; if (d < 0) d = -d; exit !(d <= 1e-9 * (a < 0 ? -a : a))}' ||
    fail "fit $k: study $want, fes identify $got"
done

# --- help ---
expect_ok "$FES" study --help
grep -q "usage: fes study" out.txt && grep -q -- "--scale" out.txt && grep -q -- "--seed" out.txt ||
  fail "help text"
expect_ok "$FES" help study
"$FES" --help | grep -q "^  study " || fail "fes --help does not list study"

# --- bad inputs: exit 2, one line, nothing written ---
touch afile
for bad in "--target -5" "--target 1000" "--target nan" "--scale 0" "--scale 2" \
  "--noise abc" "--noise 1,,2" "--noise -1" "--band 100" "--band 0" "--error 100" \
  "--delay x" "--delay 51" "--duration 0" "--duration 20000" "--window 0.5" \
  "--window 5000 --duration 2" "--period 0" "--pulse-width -1" "--threads x" \
  "--model nosuch.json" "--seed -1" "--bogus" "--seed 1 --seed 2" "extra"; do
  # shellcheck disable=SC2086
  expect_fail 2 "fes study: " -- "$FES" study --out bad $bad
  no_file bad
done
expect_fail 2 "fes study: .*afile" -- "$FES" study --out afile/sub
expect_fail 2 "fes study: .*afile" -- "$FES" study --out afile
finish
