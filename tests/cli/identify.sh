# fes identify and fes validate end to end: synthetic recordings with noise,
# parameters recovered (checked by simulating the fitted model against the
# truth), JSON chaining, joint fits, real-recording layouts, and bad inputs.
source "$(dirname "$0")/lib.bash"
proto=cft80:1000,rest:500,cft30:1000,rest:500
# The PSO budget scales down in the instrumented passes (LM still polishes
# every run); at full scale these are the defaults.
iters=$(scaled 100 20)
runs() { scaled "$1" 2; }

# a synthetic subject with other parameters, noise 2 N
cat >truth.json <<'JSON'
{"params": {"A": 2.1, "tau1": 55, "tau2": 130, "Km": 0.3}}
JSON
expect_ok "$FES" simulate --model truth.json --train $proto --noise 2 --seed 4 -o rec.csv
expect_ok "$FES" identify --data rec.csv --train $proto --json fit.json --threads 1 --runs "$(runs 10)" --iters "$iters"
grep -q "^A " out.txt || fail "no summary table"
grep -q '"params"' fit.json || fail "no params in fit.json"
grep -q '"se"' fit.json || fail "no standard errors in fit.json"
# the fitted model reproduces the true force within 0.5 N everywhere
expect_ok "$FES" simulate --model fit.json --train $proto -o fitted.csv
expect_ok "$FES" simulate --model truth.json --train $proto -o true.csv
err=$(max_abs_diff fitted.csv true.csv 3 3)
awk -v e="$err" 'BEGIN{exit !(e < 0.5)}' || fail "fitted force differs from the truth by $err N"

# validate on other trains: one line per recording, R^2 near 1
for s in 100 50; do
  expect_ok "$FES" simulate --model truth.json --train cft$s:1000,rest:500 --noise 2 --seed $s -o v$s.csv
done
expect_ok "$FES" validate --model fit.json --data v100.csv --train cft100:1000,rest:500 \
  --data v50.csv --train cft50:1000,rest:500 --json val.json
[[ $(grep -c '^v' out.txt) -eq 2 ]] || fail "validate printed $(grep -c '^v' out.txt) recording lines"
awk '/^v/ {if ($5 < 0.98) bad=1} END{exit bad}' out.txt || fail "R^2 too low: $(cat out.txt)"
grep -q '"rmse"' val.json || fail "validate json lacks rmse"

# joint fit of two recordings, the paper's method, 5 free parameters
expect_ok "$FES" identify --data v100.csv --train cft100:1000,rest:500 --data v50.csv \
  --train cft50:1000,rest:500 --pso paper --refine none --runs 3 -q --json p.json --threads 1 --iters "$iters"
grep -q '"refine": "none"' p.json || fail "paper method not recorded"
expect_ok "$FES" identify --data rec.csv --train $proto --free 5 --runs 2 --threads 1 --json f5.json --iters "$iters"
grep -q '"R0"' f5.json || fail "R0 missing"
grep -q '^R0 .* [0-9]' out.txt || fail "R0 not free in the summary"
expect_ok "$FES" identify --data rec.csv --train $proto --fix tau_c=25,R0=1.4 --runs 2 --threads 1 --iters "$iters"
grep -q 'tau_c .*25 .*(held)' out.txt || fail "tau_c not held: $(grep tau_c out.txt)"

# a real-recording layout: seconds, semicolons, decimal commas, offset, jittered pulses
awk -F, 'NR==1{print "# exported";print "time_s;F (N)"} NR>1{t=$1/1000; f=$3+1.5; gsub(/\./,",",t); gsub(/\./,",",f); print t";"f}' rec.csv >real.csv
printf 't_ms\n' >pulses.csv
awk 'BEGIN{for(i=0;i<13;i++) printf "%.3f\n", i*80+0.3*sin(i); for(i=0;i<34;i++) printf "%.3f\n", 1500+i*30-0.2*cos(i)}' >>pulses.csv
expect_ok "$FES" identify --data real.csv --time-col time_s --force-col "F (N)" --time-unit s \
  --train file:pulses.csv --baseline fit --runs 2 --threads 1 --json real.json --iters "$iters"
grep -q '"offset_n": 1\.[45]' real.json || fail "offset not found near 1.5 N: $(grep offset_n real.json)"
expect_ok "$FES" validate --model real.json --data real.csv --time-col time_s --force-col "F (N)" \
  --time-unit s --train file:pulses.csv
awk '/real.csv/ {exit !($5 > 0.98)}' out.txt || fail "validate with the offset: $(cat out.txt)"

# bad inputs: exit 2, one line naming file and line, no output
printf 't_ms,force_n\n0,1\n1,abc\n' >text.csv
expect_fail 2 "text.csv:3:.*abc" -- "$FES" identify --data text.csv --train $proto --json o.json
printf 't_ms,other\n0,1\n1,2\n' >nocol.csv
expect_fail 2 "no column 'force_n'" -- "$FES" identify --data nocol.csv --train $proto --json o.json
printf 't_ms,force_n\n0,1\n1,nan\n' >nan.csv
expect_fail 2 "nan.csv:3" -- "$FES" identify --data nan.csv --train $proto --json o.json
: >empty.csv
expect_fail 2 "empty.csv.*empty" -- "$FES" identify --data empty.csv --train $proto --json o.json
printf 't_ms,force_n\n0,1\n' >one.csv
expect_fail 2 "one.csv.*one data row" -- "$FES" identify --data one.csv --train $proto --json o.json
expect_fail 2 "lower < upper" -- "$FES" identify --data rec.csv --train $proto --bounds A=5:1 --json o.json
expect_fail 2 "must stay > 0" -- "$FES" identify --data rec.csv --train $proto --bounds tau1=-5:10 --json o.json
expect_fail 2 "not a free" -- "$FES" identify --data rec.csv --train $proto --bounds R0=1:2 --json o.json
expect_fail 2 "unknown parameter 'tua1'" -- "$FES" identify --data rec.csv --train $proto --free A,tua1 --json o.json
expect_fail 2 "one --train per --data" -- "$FES" identify --data rec.csv --json o.json
expect_fail 2 "tau1 = -3" -- "$FES" identify --data rec.csv --train $proto --fix tau1=-3 --json o.json
expect_fail 2 "unknown variant" -- "$FES" identify --data rec.csv --train $proto --pso banana --json o.json
expect_fail 2 "out of range" -- "$FES" identify --data rec.csv --train $proto --runs 0 --json o.json
expect_fail 2 "do not overlap" -- "$FES" identify --data rec.csv --train rest:5000,cft30:100 --json o.json
expect_fail 2 "fatigue" -- "$FES" identify --data rec.csv --train $proto --free A,alpha_A --json o.json
expect_fail 2 "cannot create" -- "$FES" identify --data rec.csv --train $proto --json /nonexistent/o.json
no_file o.json
expect_fail 2 "required" -- "$FES" validate --data rec.csv --train $proto
expect_fail 2 "fit is for identify" -- "$FES" validate --model paper --data rec.csv --train $proto --baseline fit
# --trace and --json commit together: a write error on the JSON (a full
# device) leaves no trace, in identify and validate alike.
if [[ -w /dev/full ]]; then
  "$FES" simulate --model paper --train cft30:1000 -o full_rec.csv || fail "cannot make full_rec.csv"
  expect_fail 1 "/dev/full: write error" -- "$FES" identify --data full_rec.csv --train cft30:1000 --runs 1 --swarm 3 --iters 2 --refine none -q --trace full_t.csv --json /dev/full
  no_file full_t.csv
  expect_fail 1 "/dev/full: write error" -- "$FES" validate --model paper --data full_rec.csv --train cft30:1000 --trace full_v.csv --json /dev/full
  no_file full_v.csv
fi
finish
