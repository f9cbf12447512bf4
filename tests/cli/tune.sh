# fes tune: the paper's three scenarios in both settings against Table 1,
# chaining into fes control, seeds and threads, runs, bounds, PSO variants,
# the effort penalty, help, and every bad input exiting 2 with one line and
# no file.
source "$(dirname "$0")/lib.bash"

paper=(--alpha-max 1e9 --anti-windup none --derivative error)
three=(--model paper --period 20 --ref 80@1000 --ref 120@1000 --ref 150@1000)

le() { awk -v a="$1" -v b="$2" 'BEGIN{exit !(a <= b)}'; }
close() { awk -v a="$1" -v b="$2" -v r="$3" 'BEGIN{d = a - b; if (d < 0) d = -d; exit !(d <= r * (b < 0 ? -b : b))}'; }

# --- the acceptance checks ---
expect_ok "$FES" tune "${three[@]}" "${paper[@]}" --json lit.json
mse=$(json_top lit.json mse) t1=$(json_in lit.json table1 mse)
close "$t1" 465.953 1e-5 || fail "Table 1 in the paper's loop: $t1 N^2 (expected about 466)"
le "$mse" "$t1" || fail "paper's loop: tuned $mse N^2 is worse than Table 1's $t1 N^2"
expect_ok "$FES" tune "${three[@]}" --json def.json
mse=$(json_top def.json mse) t1=$(json_in def.json table1 mse)
[[ -n $t1 && -n $mse ]] || fail "default limits: both MSEs must be reported"
le "$mse" "$t1" || fail "default limits: tuned $mse N^2 worse than Table 1 $t1 N^2"
[[ $(json_in def.json settings alpha_max) == 2.6000000000000001 ]] || fail "default alpha_max: $(json_in def.json settings alpha_max)"
for k in Kp Ki Kd mse runs table1 baseline provenance; do
  grep -q "^  \"$k\": " def.json || fail "tune JSON lacks $k"
done
grep -q '"simc": {' def.json && grep -q '"zn": {' def.json && grep -q '"fopdt": {' def.json || fail "no baseline in the JSON"
le "$mse" "$(awk '/"simc": \{/ {s = 1} s && /"mse":/ {v = $2; sub(/,$/, "", v); print v; exit}' def.json)" ||
  fail "the PSO does not beat SIMC"

# --- chaining: the tuned gains give the per-reference MSEs ---
i=0
for v in 80 120 150; do
  expect_ok "$FES" control --model paper --gains lit.json --period 20 --ref $v@1000 "${paper[@]}" -o t.csv --json c.json
  want=$(awk -v i=$i '/^  "mse_per_ref": \[/ {s = 1; n = 0; next} s && n == i {v = $1; sub(/,$/, "", v); print v; exit} s {n++}' lit.json)
  close "$(json_top c.json mse)" "$want" 1e-12 || fail "chained $v N: $(json_top c.json mse) vs $want"
  i=$((i + 1))
done
[[ $(json_top c.json Kp) == "$(json_top lit.json Kp)" ]] || fail "control did not read Kp from the tune JSON"

# --- seeds, threads, runs ---
quick=(--model paper --period 20 --ref 100@400 --swarm 6 --iters 20)
expect_ok "$FES" tune "${quick[@]}" --seed 4 --json a.json
expect_ok "$FES" tune "${quick[@]}" --seed 4 --threads 2 --json b.json
for k in Kp Ki Kd mse; do
  [[ $(json_top a.json $k) == "$(json_top b.json $k)" ]] || fail "seed 4: $k differs with 2 threads"
done
expect_ok "$FES" tune "${quick[@]}" --seed 4 --refine none --json a.json
expect_ok "$FES" tune "${quick[@]}" --seed 5 --refine none --json b.json
[[ $(json_top a.json Kp) != "$(json_top b.json Kp)" ]] || fail "seeds 4 and 5 gave the same Kp"
expect_ok "$FES" tune "${quick[@]}" --seed 7 --runs 3 --json r.json
[[ $(grep -c '^      "seed": ' r.json) -eq 3 ]] || fail "runs: expected 3 run seeds"
grep -q '"seed": 9,' r.json || fail "runs use seeds 7, 8, 9"
[[ $(json_in r.json sd mse) != null ]] || fail "3 runs must have an sd"
# the Nelder-Mead refinement's evaluations come on top of the swarm's 3 x 6 x 20
ev=$(json_in r.json pso evals) rev=$(json_in r.json refine evals)
[[ $(json_in r.json refine method) == '"nm"' && $ev -eq $((360 + rev)) && $rev -ge 1 && $rev -le 324 ]] ||
  fail "evals: $ev with $rev of the refinement"
le "$(json_top r.json mse)" "$(json_in r.json refine pso_mse)" || fail "the refinement made the MSE worse"
expect_ok "$FES" tune "${quick[@]}" --seed 7 --runs 3 --refine none --json n.json
[[ $(json_in n.json pso evals) == 360 && $(json_in n.json refine method) == '"none"' ]] ||
  fail "--refine none: evals $(json_in n.json pso evals), method $(json_in n.json refine method)"
expect_ok "$FES" tune "${quick[@]}" --pso paper --json n.json
[[ $(json_in n.json refine method) == '"none"' ]] || fail "--pso paper must not refine by default"
expect_ok "$FES" tune "${quick[@]}" --pso paper --refine nm --refine-evals 20 --json n.json
[[ $(json_in n.json refine method) == '"nm"' && $(json_in n.json refine evals) -le 44 ]] ||
  fail "--refine nm --refine-evals 20: $(json_in n.json refine evals) evaluations"
expect_fail 2 "refine" -- "$FES" tune "${quick[@]}" --refine lm
expect_fail 2 "refine-evals" -- "$FES" tune "${quick[@]}" --refine-evals 0
# stdout by default
expect_ok "$FES" tune --model paper --period 20 --ref 100@400 --swarm 3 --iters 3
grep -q '"Kp": ' out.txt || fail "no JSON on standard output"

# --- bounds, variants, effort ---
expect_ok "$FES" tune "${quick[@]}" --bounds Kp=0:0.01,Kd=0:0.001 --json b.json
le "$(json_top b.json Kp)" 0.01 && le "$(json_top b.json Kd)" 0.001 || fail "--bounds not respected"
# gains far too small to track: the best Kp sits on its upper bound
expect_ok "$FES" tune "${quick[@]}" --bounds Kp=0:1e-4,Ki=0:1e-6,Kd=0:1e-4 --json b.json
grep -q 'sits on a bound' err.txt || fail "a gain on its bound is not flagged"
grep -q '"Kp": true' b.json || fail "on_bound.Kp is not set"
expect_ok "$FES" tune "${quick[@]}" --pso paper --json b.json
grep -q '"variant": "paper"' b.json || fail "--pso paper"
expect_ok "$FES" tune "${quick[@]}" --effort 5000 --json e.json
le "$(json_top e.json effort)" "$(json_top a.json effort)" || fail "--effort did not lower the effort"
close "$(json_top e.json cost)" "$(awk -v m="$(json_top e.json mse)" -v e="$(json_top e.json effort)" 'BEGIN{printf "%.17g", m + 5000 * e}')" 1e-12 ||
  fail "cost != mse + W effort"

# --- help ---
expect_ok "$FES" tune --help
grep -q "usage: fes tune" out.txt && grep -q -- "--bounds" out.txt || fail "help text"
expect_ok "$FES" help tune

# --- bad inputs: exit 2, one line, no file ---
bad_opts=("--bounds Kp=1:0" "--bounds Kx=0:1" "--bounds Kp=-1:1" "--bounds Kp=0:abc" "--bounds Kp=0:1," "--bounds Kp"
          "--pso nosuch" "--runs 0" "--swarm 0" "--iters 0" "--effort -1" "--threads x" "--period 0"
          "--alpha-max 0" "--alpha-min 5" "--anti-windup x" "--ref 80@0" "--ref -1@100" "--ref file:nope.csv"
          "--noise-seed -2" "--delay 100" "--bogus")
for opt in "${bad_opts[@]}"; do
  # shellcheck disable=SC2086 # word splitting of $opt is intended
  expect_fail 2 "bounds|pso|runs|swarm|iters|effort|threads|period|alpha|anti-windup|ref|nope|noise-seed|delay|unknown" -- \
    "$FES" tune --model paper --period 20 --ref 80@100 $opt --json bad.json
  no_file bad.json
done
expect_fail 2 "required" -- "$FES" tune --model paper --period 20 --json bad.json
expect_fail 2 "required" -- "$FES" tune --period 20 --ref 80@100 --json bad.json
expect_fail 2 "given twice" -- "$FES" tune --model paper --period 20 --ref 80@100 --seed 1 --seed 2 --json bad.json
expect_fail 2 "cannot create" -- "$FES" tune --model paper --period 20 --ref 80@100 --json /nonexistent/g.json
no_file bad.json

# A period longer than the reference: one pulse, no classical baseline to
# fit, and the summary says so in words, never -nan or nan.
"$FES" tune --model paper --period 1e5 --ref 80@100 --swarm 3 --iters 2 --json long.json 2>long.err \
  || fail "tune --period 1e5: $(cat long.err)"
grep -qi "nan" long.err && fail "tune --period 1e5 printed nan: $(cat long.err)"
grep -q "SIMC none, Ziegler-Nichols none" long.err || fail "tune --period 1e5: $(cat long.err)"
finish
