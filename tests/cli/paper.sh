# fes paper: the whole pipeline into a scratch directory (every output
# file, the summary's required keys, every number of report.md in
# summary.json, the acceptance figures at full scale), a user's --data
# manifest with recordings made here, re-running into an existing
# directory, and bad inputs exiting 2 with one line and no output.
source "$(dirname "$0")/lib.bash"

# Under the sanitizers FES_TEST_SCALE is low: a quicker, rougher pipeline.
scale=${FES_TEST_SCALE:-1}
quick=()
user_budget=(--runs 3 --iters 40)
full=1
if awk -v s="$scale" 'BEGIN{exit !(s < 1)}'; then
  quick=(--runs 2 --iters 10)
  user_budget=("${quick[@]}")
  full=0
fi

# --- the pipeline on the embedded data ---
expect_ok "$FES" paper --out run1 "${quick[@]}"
grep -q 'fes paper: .*identification' "$SCRATCH/err.txt" || fail "no progress on stderr"
grep -q 'done: run1/report.md' "$SCRATCH/err.txt" || fail "no final line naming the report"
for f in report.md summary.json \
  ident1_ident_cft80_cft30.csv val1_val_cft100.csv val2_val_cft80.csv val3_val_cft50.csv val4_val_cft30.csv \
  ctl_paper_80.csv ctl_paper_staircase.csv ctl_default_150.csv ctl_paper_T30_120.csv ctl_default_T30_80.csv \
  pulses_paper_80.csv pulses_default_staircase.csv; do
  [[ -s run1/$f ]] || fail "run1/$f missing or empty"
done
for fig in fig_ident fig4 fig5_paper fig5_default fig5_paper_T30 fig5_default_T30 fig6_paper fig6_default; do
  for ext in png svg gp; do [[ -s run1/$fig.$ext ]] || fail "run1/$fig.$ext missing"; done
  head -c 8 "run1/$fig.png" | od -An -c | grep -q 'P   N   G' || fail "$fig.png is not a PNG"
  grep -q '<svg' "run1/$fig.svg" || fail "$fig.svg is not an SVG"
  grep -q "\\]($fig.png)" run1/report.md || fail "report.md does not embed $fig.png"
done
ls -a . | grep -q '\.tmp\.' && fail "a staging directory was left behind"
# the figures' scripts remake them where they are
(cd run1 && gnuplot fig4.gp) || fail "gnuplot fig4.gp does not run in the output directory"
# the pool of gnuplot processes draws what each script draws alone, byte for byte
figs=(fig_ident fig4 fig5_paper fig5_default fig5_paper_T30 fig5_default_T30 fig6_paper fig6_default)
mkdir -p remake && cp run1/*.csv run1/*.gp remake/
(cd remake && for g in *.gp; do gnuplot "$g" || exit 1; done) || fail "the figures' scripts do not run"
for fig in "${figs[@]}"; do
  for ext in svg png; do
    cmp -s "run1/$fig.$ext" "remake/$fig.$ext" || fail "$fig.$ext is not what gnuplot $fig.gp draws alone"
  done
done
# on one thread, the same results bit for bit (the steps run side by side)
expect_ok env OMP_NUM_THREADS=1 "$FES" paper --out run1t -q "${quick[@]}"
for f in run1/*.csv run1/*.svg run1/*.png; do
  cmp -s "$f" "run1t/${f#run1/}" || fail "${f#run1/} differs between 1 thread and the default"
done
untimed() { grep -Ev '"(seconds|figures_seconds|[a-z]+_s|command|utc)":' "$1"; }
cmp -s <(untimed run1/summary.json) <(untimed run1t/summary.json) ||
  fail "summary.json differs between 1 thread and the default: $(diff <(untimed run1/summary.json) <(untimed run1t/summary.json) | head -5)"
head -1 run1/ctl_paper_80.csv | grep -q '^t_ms,ref_n,force_tuned_n,alpha_tuned,current_tuned_ma,stim_tuned,force_table1_n' ||
  fail "trace header: $(head -1 run1/ctl_paper_80.csv)"
[[ $(wc -l <run1/ctl_paper_80.csv) -eq 1002 ]] || fail "1 s trace should have 1001 rows"
[[ $(wc -l <run1/ctl_paper_staircase.csv) -eq 3002 ]] || fail "staircase trace should have 3001 rows"
[[ $(wc -l <run1/pulses_paper_80.csv) -eq 51 ]] || fail "CFT20 for 1 s: 50 pulses"
[[ $(wc -l <run1/pulses_paper_T30_80.csv) -eq 35 ]] || fail "MCFT30 for 1 s: 34 pulses"

# the Warnings section comes first, and summary.json has the list
[[ $(grep -m1 '^## ' run1/report.md) == '## Warnings' ]] || fail "Warnings is not the report's first section"
grep -q '^  "warnings": \[' run1/summary.json || fail "summary.json has no top-level warnings list"
grep -q 'within .* % of Table 2' run1/report.md || fail "the embedded subject's report lost its comparison with Table 2"

# --- summary.json: the required keys, and the report's numbers ---
perl -MJSON::PP -e '
  local $/; open my $fh, "<", $ARGV[0] or die; my $j = decode_json(<$fh>);
  my @need = (
    (map { "identify.default.params.$_" } qw(A tau1 tau2 Km R0 tau_c)),
    (map { "identify.paper.mean.$_" } qw(A tau1 tau2 Km R0 tau_c)),
    (map { "identify.paper.sd.$_" } qw(A tau1 tau2 Km)),
    (map { "identify.free5.default.params.$_" } qw(A tau1 tau2 Km R0)),
    (map { "tune.gains.$_" } qw(Kp Ki Kd)), "tune.mse_tuned", "tune.mse_paper_gains",
    "tune.cases.default.mse_tuned", "tune.cases.default.mse_paper_gains",
    "validation.records.3.default.mse", "control.cases.paper.runs.0.tuned.mse",
    "provenance.fes_version", "provenance.command", "provenance.seed", "timing.total_s");
  for my $p (@need) {
    my $x = $j;
    for my $k (split /\./, $p) { $x = ref $x eq "ARRAY" ? $x->[$k] : $x->{$k}; last unless defined $x }
    print "summary.json lacks $p\n" unless defined $x;
  }' run1/summary.json >keys.txt
[[ -s keys.txt ]] && fail "$(cat keys.txt)"

# Every number of report.md, printed with %.4g, is a number of summary.json
# printed the same way. Not numbers: code spans (commands, specs, file
# names), link targets, and labels of the paper (Eq. 8, Fig. 5, Table 1,
# section 3.2).
check_numbers() { # REPORT SUMMARY
  perl -MJSON::PP -e '
    local $/;
    open my $fh, "<", $ARGV[1] or die; my $j = decode_json(<$fh>);
    my %ok;
    my $walk; $walk = sub {
      my $x = shift;
      if (ref $x eq "HASH") { $walk->($_) for values %$x }
      elsif (ref $x eq "ARRAY") { $walk->($_) for @$x }
      elsif (defined $x && !ref $x && $x =~ /^-?[0-9.]+(?:[eE][-+]?[0-9]+)?$/) { $ok{sprintf "%.4g", $x} = 1 }
    };
    $walk->($j);
    open my $rh, "<", $ARGV[0] or die; my $t = <$rh>;
    $t =~ s/`[^`\n]*`//g;
    $t =~ s/\]\([^)]*\)//g;
    $t =~ s/\b(?:Eq|Fig|Table|Algorithm)\.?\s*[0-9]+//g;
    $t =~ s/\bsection\s+[0-9]+(?:\.[0-9]+)?//g;
    my ($n, $bad) = (0, 0);
    while ($t =~ /(?<![\w.])(-?[0-9]+(?:\.[0-9]+)?(?:e[-+][0-9]+)?)(?!\w|\.[0-9])/g) {
      $n++;
      next if $ok{$1};
      print "report number $1 is not in summary.json\n"; $bad++;
    }
    print "only $n numbers found in the report\n" if $n < 200;
  ' "$1" "$2"
}
check_numbers run1/report.md run1/summary.json >numbers.txt
[[ -s numbers.txt ]] && fail "$(head -20 numbers.txt)"
# the check itself catches a number that is not in the summary
sed 's/| Kp | 0.0935 |/| Kp | 0.09351 |/' run1/report.md >tampered.md
check_numbers tampered.md run1/summary.json | grep -q 'report number 0.09351' ||
  fail "the report/summary check does not catch a changed number"

num() { perl -MJSON::PP -e 'local $/; open my $fh, "<", $ARGV[0] or die; my $x = decode_json(<$fh>);
  for my $k (split /\./, $ARGV[1]) { $x = ref $x eq "ARRAY" ? $x->[$k] : $x->{$k} } print $x' "$1" "$2"; }
le() { awk -v a="$1" -v b="$2" 'BEGIN{exit !(a <= b)}'; }

# --- the acceptance figures (full scale only: the quick pass is rougher) ---
if [[ $full == 1 ]]; then
  for p in A tau1 tau2 Km; do
    d=$(num run1/summary.json identify.default.diff_pct.$p)
    awk -v d="$d" 'BEGIN{exit !(d <= 2 && d >= -2)}' || fail "default method: $p is $d % from Table 2 (> 2 %)"
  done
  for c in paper default paper_T30 default_T30 paper_trapezoid default_trapezoid; do
    le "$(num run1/summary.json tune.cases.$c.mse_tuned)" "$(num run1/summary.json tune.cases.$c.mse_paper_gains)" ||
      fail "$c: the tuned gains do worse than Table 1's"
  done
  [[ $(num run1/summary.json tune.mse_tuned) == "$(num run1/summary.json tune.cases.paper.mse_tuned)" ]] ||
    fail "tune.mse_tuned is not the paper's loop"
  # the paper loop's first pulse is Eq. 8's kick: F_ref (Kp + Ki + Kd) with Table 1
  awk -v a="$(num run1/summary.json control.cases.paper.runs.0.table1.first_alpha)" \
    'BEGIN{d = a - 80 * (0.0935 + 0.0012 + 0.1511); exit !(d < 1e-9 && d > -1e-9)}' ||
    fail "the paper loop's first pulse is not 19.664"
  le "$(num run1/summary.json control.cases.default.runs.2.tuned.alpha_max)" 2.6 ||
    fail "the default limits let alpha above 2.6"
fi

# --- the pipeline agrees with the commands run by hand on its model ---
# (the text of identify.default.params as written, all 17 digits: re-encoding
# in perl would round the numbers to 15)
perl -e 'local $/; my $t = <>; $t =~ /"identify": \{.*?"default": \{.*?"params": (\{[^}]*\})/s or die;
  print "{\"params\": $1}\n"' run1/summary.json >model.json
iters=${quick[3]:-100}
expect_ok "$FES" tune --model model.json --period 20 --ref 80@1000 --ref 120@1000 --ref 150@1000 \
  --alpha-max 1e9 --anti-windup none --derivative error --integral trapezoid --iters "$iters" --json trap.json
same() { awk -v a="$1" -v b="$2" 'BEGIN{d = a - b; if (d < 0) d = -d; exit !(d <= 1e-9 * (b < 0 ? -b : b))}'; }
same "$(num trap.json mse)" "$(num run1/summary.json tune.cases.paper_trapezoid.mse_tuned)" ||
  fail "fes tune --integral trapezoid: $(num trap.json mse) vs the pipeline's $(num run1/summary.json tune.cases.paper_trapezoid.mse_tuned)"
same "$(num trap.json table1.mse)" "$(num run1/summary.json tune.cases.paper_trapezoid.mse_paper_gains)" ||
  fail "Table 1 under the trapezoid: fes tune and the pipeline differ"
g=$(num run1/summary.json tune.cases.default.gains.Kp),$(num run1/summary.json tune.cases.default.gains.Ki),$(num run1/summary.json tune.cases.default.gains.Kd)
expect_ok "$FES" control --model model.json --gains "$g" --period 20 --ref 120@1000 -o c.csv --json c.json
same "$(num c.json mse)" "$(num run1/summary.json control.cases.default.runs.1.tuned.mse)" ||
  fail "fes control with the tuned gains: $(num c.json mse) vs the pipeline's"
max_abs_diff c.csv run1/ctl_default_120.csv 3 3 | awk '{exit !($1 < 1e-6)}' ||
  fail "fes control's force differs from the pipeline's trace"

# --- a user's recordings: --data DIR with its own manifest ---
mkdir -p user
"$FES" simulate --model ding2003 --train cft40:800,rest:400 --noise 1 --seed 7 -o user/sim1.csv 2>/dev/null
cut -d, -f1,3 user/sim1.csv >user/ident.csv
printf 't_ms\n0\n25\n50\n75\n100\n130\n160\n190\n220\n250\n280\n310\n340\n370\n400\n' >user/pulses.csv
"$FES" simulate --model ding2003 --train file:user/pulses.csv --until 700 --noise 1 --seed 8 -o user/sim2.csv 2>/dev/null
# another layout: time in seconds, other column names
awk -F, 'NR == 1 {print "time_s;F"; next} {printf "%.3f;%s\n", $1 / 1000, $3}' user/sim2.csv >user/val.csv
cat >user/manifest.json <<'EOF'
{
  "description": "two recordings made by the test from the ding2003 preset",
  "identification": [{"data": "ident.csv", "train": "cft40:800,rest:400", "label": "CFT40 0.8 s"}],
  "validation": [{"data": "val.csv", "train": "file:pulses.csv", "label": "a pulse file",
                  "time_col": "time_s", "force_col": "F", "time_unit": "s"}],
  "noise_sd_n": 1
}
EOF
expect_ok "$FES" paper --data user --out deep/er/out -q "${user_budget[@]}"
for f in report.md summary.json fig4.png fig5_paper.svg fig6_default.png ident1_ident.csv val1_val.csv; do
  [[ -s deep/er/out/$f ]] || fail "user data: deep/er/out/$f missing"
done
grep -q 'a pulse file' deep/er/out/report.md || fail "user data: the label is not in the report"
grep -q '"noise_var_n2": 1' deep/er/out/summary.json || fail "user data: the manifest's noise is not used"
[[ $(num deep/er/out/summary.json identify.default.method.runs) == "${user_budget[1]}" ]] || fail "--runs is not used"
check_numbers deep/er/out/report.md deep/er/out/summary.json | grep -v '^only' >numbers.txt
[[ -s numbers.txt ]] && fail "user data: $(head -5 numbers.txt)"

# re-running into an existing directory replaces our files and keeps others
echo mine >deep/er/out/notes.txt
cp deep/er/out/summary.json before.json
expect_ok "$FES" paper --data user --out deep/er/out/ -q "${user_budget[@]}" --seed 2
[[ -f deep/er/out/notes.txt ]] || fail "a user's file in the output directory was removed"
cmp -s before.json deep/er/out/summary.json && fail "the second run did not replace summary.json"
[[ $(num deep/er/out/summary.json provenance.seed) == 2 ]] || fail "--seed is not in the provenance"
ls -a deep/er | grep -q '\.tmp\.' && fail "a staging directory was left behind"

# --- bad inputs: exit 2, one line, nothing written ---
bad_data() { # NAME REGEX: the manifest user/bad/NAME.json
  rm -rf bad && mkdir bad && cp user/ident.csv user/val.csv user/pulses.csv bad/
  cat >bad/manifest.json
  expect_fail 2 "$2" -- "$FES" paper --data bad --out badout/x "${quick[@]}"
  [[ -e badout ]] && fail "$1: the output directory was created"
  rm -rf badout
}
expect_fail 2 "no-such-dir.*No such file" -- "$FES" paper --data no-such-dir --out badout/x
[[ -e badout ]] && fail "missing --data: output created"
mkdir -p empty
expect_fail 2 "manifest.json" -- "$FES" paper --data empty --out badout/x
[[ -e badout ]] && fail "missing manifest: output created"
bad_data syntax 'manifest.json:3' <<'EOF'
{
  "identification": [
    {"data": "ident.csv" "train": "cft40:800"}
  ]
}
EOF
bad_data notobject 'not a JSON object' <<<'[1, 2]'
bad_data noident 'no "identification"' <<<'{"validation": []}'
bad_data emptyident 'is empty' <<<'{"identification": []}'
bad_data missingrec 'nothere.csv' <<<'{"identification": [{"data": "nothere.csv", "train": "cft40:800"}]}'
bad_data notrain 'needs "train"' <<<'{"identification": [{"data": "ident.csv"}]}'
bad_data badtrain "identification\\[0\\]\\.train 'cft0:800'" <<<'{"identification": [{"data": "ident.csv", "train": "cft0:800"}]}'
bad_data badpulses 'nopulses.csv' <<<'{"identification": [{"data": "ident.csv", "train": "file:nopulses.csv"}]}'
bad_data typo "unknown key 'validaton'" <<<'{"identification": [{"data": "ident.csv", "train": "cft40:800"}], "validaton": []}'
bad_data entrytypo "unknown key 'trian'" <<<'{"identification": [{"data": "ident.csv", "trian": "cft40:800"}]}'
bad_data clock 'share one clock' <<<'{"identification": [{"data": "ident.csv", "train": "rest:5000,cft40:800"}]}'
bad_data badval 'val.csv' <<<'{"identification": [{"data": "ident.csv", "train": "cft40:800"}], "validation": [{"data": "val.csv", "train": "cft40:800"}]}'
bad_data truth "truth: unknown parameter 'B'" <<<'{"identification": [{"data": "ident.csv", "train": "cft40:800"}], "truth": {"B": 1}}'

# --- a run that fails late (gnuplot breaks) leaves nothing; no gnuplot at all
# gives the report without figures ---
mkdir -p fakebin
printf '#!/bin/sh\n[ "$1" = -e ] && exit 0\nexit 3\n' >fakebin/gnuplot
chmod +x fakebin/gnuplot
expect_fail 1 "figure fig_ident: gnuplot failed" -- env PATH="$SCRATCH/fakebin:$PATH" "$FES" paper --out late/x -q --runs 1 --iters 5
[[ -e late/x ]] && fail "a run that failed left its output directory"
ls -a late 2>/dev/null | grep -q '\.tmp\.' && fail "a failed run left its staging directory"
mkdir -p nobin && ln -sf "$(command -v env)" nobin/env
expect_ok env PATH="$SCRATCH/nobin" "$FES" paper --out nofig -q --runs 1 --iters 5
grep -q 'no gnuplot' "$SCRATCH/err.txt" || fail "no warning without gnuplot"
[[ -s nofig/report.md && -s nofig/summary.json && ! -e nofig/fig4.png ]] || fail "without gnuplot: report and summary, no figures"

echo notadir >afile
expect_fail 2 "exists and is not a directory" -- "$FES" paper --out afile
expect_fail 2 "unknown option" -- "$FES" paper --bogus
expect_fail 2 "--runs" -- "$FES" paper --runs 0
expect_ok "$FES" paper --help
grep -q -- '--data DIR' "$SCRATCH/out.txt" || fail "--help does not describe --data"
finish
