# fes simulate: accuracy against an independent rk8pd solution, layout of
# the CSV, help, and every bad input exiting 2 with one line and no file.
source "$(dirname "$0")/lib.bash"

proto=cft80:1000,rest:500,cft30:1000,rest:500
for model in paper ding2003; do
  for spec in $proto cft100:1000,rest:500 cft50:1000,rest:500 cft20:1000,rest:500; do
    expect_ok "$FES" simulate --model $model --train $spec -o f.csv
    "$REFSIM" $model $spec >ref.csv || fail "refsim $model $spec"
    [[ $(wc -l <f.csv) -eq $(wc -l <ref.csv) ]] || fail "$model $spec: $(wc -l <f.csv) rows vs $(wc -l <ref.csv)"
    err=$(max_abs_diff f.csv ref.csv 3 2)
    awk -v e="$err" 'BEGIN{exit !(e < 1e-4)}' || fail "$model $spec: max error $err N"
  done
done

# header and first/last rows
expect_ok "$FES" simulate --model paper --train $proto -o f.csv
[[ $(head -1 f.csv) == "t_ms,cn,force_n" ]] || fail "header: $(head -1 f.csv)"
[[ $(sed -n 2p f.csv) == "0,0,0" ]] || fail "first row: $(sed -n 2p f.csv)"
[[ $(tail -1 f.csv | cut -d, -f1) == 3000 ]] || fail "last time: $(tail -1 f.csv)"
[[ $(wc -l <f.csv) -eq 3002 ]] || fail "rows: $(wc -l <f.csv)"

# an alpha ramp from a pulse file and a parameter file with other values
{ echo "t_ms,alpha"; for i in $(seq 0 33); do echo "$((i * 30)),$(awk -v i=$i 'BEGIN{print 0.2 + 0.05 * i}')"; done; } >ramp.csv
cat >m.json <<'JSON'
{"params": {"A": 2.2, "tau1": 45.5, "tau2": 80.25, "Km": 0.31, "R0": 1.9, "tau_c": 17}}
JSON
for model in paper m.json; do
  expect_ok "$FES" simulate --model $model --train file:ramp.csv,rest:500 -o f.csv
  "$REFSIM" $model file:ramp.csv,rest:500 >ref.csv
  err=$(max_abs_diff f.csv ref.csv 3 2)
  awk -v e="$err" 'BEGIN{exit !(e < 1e-4)}' || fail "ramp $model: max error $err N"
done

# fatigue columns
expect_ok "$FES" simulate --model ding2003-fatigue --train cft30:1000 -o f.csv
[[ $(head -1 f.csv) == "t_ms,cn,force_n,a_n_per_ms,tau1_ms,km" ]] || fail "fatigue header: $(head -1 f.csv)"

# --sample, --until, stdout
expect_ok "$FES" simulate --model paper --train cft30:1000 --sample 0.5 --until 10
[[ $(wc -l <out.txt) -eq 22 ]] || fail "--sample 0.5 --until 10 gave $(wc -l <out.txt) lines"

# help
expect_ok "$FES" simulate --help
grep -q "usage: fes simulate" out.txt || fail "help text"
expect_ok "$FES" help simulate

# bad inputs: exit 2, one line, no file
for spec in cft0:1000 cft30:-5 cft30 banana cft30:1e999 cft30:100, ,cft30:100 file:nope.csv; do
  expect_fail 2 "train|nope" -- "$FES" simulate --model paper --train "$spec" -o bad.csv
  no_file bad.csv
done
printf 't_ms\n0\n30\n20\n' >back.csv
expect_fail 2 "back.csv:4:.*increase" -- "$FES" simulate --model paper --train file:back.csv -o bad.csv
printf 't_ms\n0\nabc\n' >text.csv
expect_fail 2 "text.csv:3:.*abc" -- "$FES" simulate --model paper --train file:text.csv -o bad.csv
echo '{"params": {"A": 1, "tau1": -4, "tau2": 9, "Km": 0.3}}' >neg.json
expect_fail 2 "tau1 = -4" -- "$FES" simulate --model neg.json --train cft30:100 -o bad.csv
expect_fail 2 "neither a preset" -- "$FES" simulate --model nosuch --train cft30:100 -o bad.csv
expect_fail 2 "unknown option" -- "$FES" simulate --model paper --train cft30:100 --bogus -o bad.csv
expect_fail 2 "needs a value" -- "$FES" simulate --model paper --train cft30:100 -o bad.csv --dt
expect_fail 2 "given twice" -- "$FES" simulate --model paper --train cft30:100 --train cft30:100 -o bad.csv
expect_fail 2 "dt" -- "$FES" simulate --model paper --train cft30:100 --dt -1 -o bad.csv
expect_fail 2 "sample" -- "$FES" simulate --model paper --train cft30:100 --sample abc -o bad.csv
expect_fail 2 "limit" -- "$FES" simulate --model paper --train cft30:100 --sample 1e-9 -o bad.csv
expect_fail 2 "required" -- "$FES" simulate --train cft30:100 -o bad.csv
expect_fail 2 "cannot create" -- "$FES" simulate --model paper --train cft30:100 -o /nonexistent/x.csv
no_file bad.csv
# an existing output is not truncated by a rejected run
echo keep >keep.csv
expect_fail 2 "train" -- "$FES" simulate --model paper --train banana -o keep.csv
[[ $(cat keep.csv) == keep ]] || fail "keep.csv was changed"
expect_fail 2 "not a fes command" -- "$FES" simulat
finish
