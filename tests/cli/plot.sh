# --plot and --trace: identify and validate draw each recording against the
# model and the residuals, control the closed loop; .png and .svg by the
# extension, the .gp script beside it; the trace holds every sample; a bad
# extension is exit 2 before any work; without gnuplot the script is
# written with a warning.
source "$(dirname "$0")/lib.bash"
iters=$(scaled 40 20)
expect_ok "$FES" simulate --model paper --train cft30:1000,rest:300 --noise 0.5 --seed 3 -o a.csv
expect_ok "$FES" simulate --model paper --train cft50:800,rest:200 --noise 0.5 --seed 4 -o b.csv
recs=(--data a.csv --train cft30:1000,rest:300 --data b.csv --train cft50:800,rest:200)
have_gnuplot=0
gnuplot -e 'set terminal svg' >/dev/null 2>&1 && have_gnuplot=1

is_png() { [[ $(head -c 8 "$1" | od -An -tx1 | tr -d ' \n') == 89504e470d0a1a0a ]]; }
is_svg() { grep -q '<svg' "$1"; }
check_fig() { # FILE: drawn (with gnuplot), its script beside it, no temporary left
  local f=$1 gp=${1%.*}.gp
  [[ -s $gp ]] || fail "$gp missing"
  grep -q "fes_out = '$(basename "$f")'" "$gp" || fail "$gp does not draw $(basename "$f")"
  if ((have_gnuplot)); then
    case $f in
      *.png) is_png "$f" || fail "$f is not a PNG" ;;
      *.svg) is_svg "$f" || fail "$f is not an SVG" ;;
    esac
  fi
  ls | grep -q '\.tmp\.' && fail "temporary file left beside $f"
  return 0
}

# identify: a figure and the trace (record,t_ms,data_n,model_n, every sample)
expect_ok "$FES" identify "${recs[@]}" --runs 2 --iters "$iters" --threads 1 --plot fit.png --trace fit.csv -q
check_fig fit.png
[[ $(head -1 fit.csv) == record,t_ms,data_n,model_n ]] || fail "trace header: $(head -1 fit.csv)"
n_a=$(($(wc -l <a.csv) - 1)) n_b=$(($(wc -l <b.csv) - 1))
[[ $(awk -F, '$1 == 1' fit.csv | wc -l) -eq $n_a ]] || fail "trace: record 1 rows != $n_a"
[[ $(awk -F, '$1 == 2' fit.csv | wc -l) -eq $n_b ]] || fail "trace: record 2 rows != $n_b"
# the data column is the recording itself; the model is close to it
awk -F, 'NR == FNR {if (FNR > 1) d[FNR - 1] = $3; next} $1 == 1 {k++; if ($3 != d[k] + 0) {print "row " k; exit 1}}' \
  a.csv fit.csv >/dev/null || fail "trace data_n is not a.csv's force"
awk -F, 'NR > 1 {e = $3 - $4; s += e * e; n++} END {exit !(s / n < 2)}' fit.csv || fail "trace: model far from the data"
# the figure's script holds the data (it redraws alone) and both panels
grep -q '^\$rec2 << EOD' fit.gp || fail "fit.gp lacks the second recording's data"
grep -q "residual" fit.gp || fail "fit.gp has no residual panel"
grep -q 'yrange' fit.gp || fail "fit.gp does not scale its axes to the data"

# validate: svg by the extension, short labels and a summary row
expect_ok "$FES" validate --model paper --data "$SCRATCH/a.csv" --train cft30:1000,rest:300 \
  --data b.csv --train cft50:800,rest:200 --plot val.svg --trace val.csv
check_fig val.svg
grep -q "$SCRATCH" out.txt && fail "validate prints full paths: $(cat out.txt)"
grep -Eq '^a\.csv +[0-9]' out.txt || fail "validate: no a.csv row: $(cat out.txt)"
grep -Eq '^all +[0-9]+ ' out.txt || fail "validate: no summary row: $(cat out.txt)"
awk '$1 == "all" {exit !($2 == '"$((n_a + n_b))"')}' out.txt || fail "summary row's n is not every sample"
[[ $(($(wc -l <val.csv) - 1)) -eq $((n_a + n_b)) ]] || fail "validate trace rows"

# control: force and reference, current per pulse
expect_ok "$FES" control --model paper --gains 0.0935,0.0012,0.1511 --period 20 --ref 80@1000,0@300 \
  -o loop.csv --plot loop.png
check_fig loop.png
grep -q 'current' loop.gp || fail "loop.gp has no current panel"
grep -q 'reference' loop.gp || fail "loop.gp has no reference"

# a bad extension: exit 2 before any work, nothing written
for cmd in "identify ${recs[*]}" "validate --model paper ${recs[*]}"; do
  expect_fail 2 "--plot: 'x.pdf' must end in .png or .svg" -- "$FES" $cmd --plot x.pdf --json x.json
done
expect_fail 2 "--plot: 'x' must end" -- "$FES" control --model paper --gains 0.1,0,0 --period 20 --ref 80@100 -o x.csv --plot x
no_file x.json
no_file x.csv
no_file x.gp
# the figure may not replace an input
expect_fail 2 "also an input" -- "$FES" validate --model paper --data a.csv --train cft30:1000 --trace a.csv
# nor its script
cp a.csv a.gp
expect_fail 2 "also an input" -- "$FES" validate --model paper --data a.gp --train cft30:1000 --plot a.png
no_file a.png

# without gnuplot: the script is written, with a warning, and no figure
mkdir -p nognu
PATH=/nonexistent "$FES_BIN" validate --model paper "${recs[@]}" --plot nognu/v.png >out.txt 2>err.txt \
  || fail "without gnuplot: exit $?"
grep -q 'warning: no gnuplot' err.txt || fail "without gnuplot: no warning: $(cat err.txt)"
[[ -s nognu/v.gp && ! -e nognu/v.png ]] || fail "without gnuplot: expected only nognu/v.gp"
finish
