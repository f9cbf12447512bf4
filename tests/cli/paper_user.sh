# fes paper --data on a user's subject: the synthetic biceps-like fixture
# (tests/fixtures/biceps-like: about 30 N, a pulse every 32 ms, Km beyond
# its default bound). Without refs the references come from the fitted
# muscle; with the manifest's refs, period and currents those drive the
# report; every warning that applies is in report.md (first) and in
# summary.json; the report compares nothing with Table 1 or 2; the advice
# of the at-bound flag (widen the bound) frees Km; bad keys exit 2.
source "$(dirname "$0")/lib.bash"

budget=(--runs 3 --iters 40)
full_scale || budget=(--runs 2 --iters 10)
: "${FIXTURES:?}"
cp -r "$FIXTURES/biceps-like" subj

# jq-free JSON access: PATH.TO.KEY (numeric parts index lists)
jget() {
  perl -MJSON::PP -e '
    local $/; open my $fh, "<", $ARGV[0] or die; my $x = decode_json(<$fh>);
    for my $k (split /\./, $ARGV[1]) { $x = ref $x eq "ARRAY" ? $x->[$k] : $x->{$k}; }
    print defined $x ? (ref $x ? JSON::PP->new->canonical->encode($x) : $x) : "null";' "$1" "$2"
}
kinds() { perl -MJSON::PP -e 'local $/; open my $fh, "<", $ARGV[0] or die; my $j = decode_json(<$fh>);
  for my $w (@{$j->{warnings}}) { die "warning without kind or message\n" unless $w->{kind} && $w->{message}; print "$w->{kind}\n" }' "$1"; }

# --- defaults drawn from the data ---
expect_ok "$FES" paper --data subj --out out1 -q "${budget[@]}"
R=out1/report.md S=out1/summary.json
[[ -s $R && -s $S ]] || fail "no report or summary"
head -5 $R | grep -q "user's subject" || fail "the report does not say it is a user's subject"
# the Warnings section comes first, before what the run used
w=$(grep -n '^## Warnings' $R | cut -d: -f1) u=$(grep -n '^## What this run used' $R | cut -d: -f1)
[[ -n $w && -n $u && $w -lt $u ]] || fail "Warnings is not the first section"
[[ $(grep -c '^## ' $R | head -1) -ge 5 ]] || fail "report sections missing"
k=$(kinds $S) || fail "summary.json: a warning lacks kind or message"
for kind in param_at_bound derived_out_of_bounds outside_published_range current_above_limit; do
  grep -qx $kind <<<"$k" || fail "summary.json lacks the warning $kind (has: $(echo $k))"
  grep -q "\`$kind\`" $R || fail "report.md lacks the warning $kind"
done
grep -qx ref_out_of_reach <<<"$k" && fail "references drawn from the muscle are out of its reach"
# the at-bound parameter: Km, its se null with a note, the advice named
grep -q 'Km ended at its search bound' $R || fail "Km at its bound is not named"
grep -q -- '--bounds Km=LO:HI' $R || fail "the advice (widen the bound) is not given"
[[ $(jget $S identify.default.se.Km) == null ]] || fail "se of Km at its bound is not null"
jget $S identify.default.se_note.Km | grep -q 'not meaningful' || fail "no se_note for Km"
[[ $(jget $S identify.default.at_bound) == '["Km"]' ]] || fail "at_bound: $(jget $S identify.default.at_bound)"
grep -q 'se not meaningful (at its bound)' $R || fail "the report prints an se for Km at its bound"
# nothing compared with the paper's tables
grep -Eq 'Table 2 \(paper\)|of Table 2|Table 1 \(paper\)|Table 1.s gains \(N' $R && fail "the report compares with Table 1 or 2"
grep -q 'within .* % of Table 2' $R && fail "headline compares with Table 2"
# what it used: recordings, references as REF strings, current as N mA
for f in train1.csv train2.csv train3.csv 'file:train2_pulses.csv'; do grep -q "\`$f\`" $R || fail "report does not name $f"; done
grep -q '`50 mA`' $R || fail "report does not give the current as 50 mA"
grep -q 'drawn from the fitted muscle' $R || fail "report does not say the references come from the data"
[[ $(jget $S setup.subject) == user ]] || fail "setup.subject"
[[ $(jget $S setup.period_ms) == 32 ]] || fail "the manifest's period_ms is not used"
reach=$(jget $S setup.reach_n) refs=$(jget $S setup.refs)
perl -MJSON::PP -e 'my ($r, $refs) = @ARGV; for my $s (@{decode_json($refs)}) { for my $p (split /,/, $s) {
  my ($v) = split /@/, $p; exit 1 if $v > $r || $v <= 0 } } exit 0' "$reach" "$refs" ||
  fail "drawn references $refs exceed the reach $reach N"
for s in $(perl -MJSON::PP -e 'print join " ", @{decode_json($ARGV[0])}' "$refs"); do grep -qF "\`$s\`" $R || fail "report lacks the REF $s"; done
[[ -s out1/pulses_default_ref1.csv && -s out1/ctl_default_staircase.csv ]] || fail "control traces missing"
head -3 out1/pulses_default_ref1.csv | tail -1 | cut -d, -f2 | grep -qx 32 || fail "the loop does not pulse every 32 ms"

# --- the manifest's refs, period and currents ---
perl -0pi -e 's/"period_ms": 32,/"period_ms": 32, "i_ident_ma": 20, "i_max_ma": 30,\n  "refs": ["10\@800", "12\@600", "60\@500,8\@500"],/' subj/manifest.json
# and a validation recording played with the wrong train (a fifth of its pulses): poorly predicted
perl -0pi -e 's/("label": "train 3, CFT32 0.6 s"\})/$1,\n    {"data": "train3.csv", "train": "cft32:120,rest:1100", "label": "wrong train"}/' subj/manifest.json
expect_ok "$FES" paper --data subj --out out2 -q "${budget[@]}"
R=out2/report.md S=out2/summary.json
k=$(kinds $S)
grep -qx ref_out_of_reach <<<"$k" || fail "a 60 N reference at 30 mA is not out of reach"
grep -qx poor_validation <<<"$k" || fail "a poorly predicted recording is not warned about"
grep -q "recording 'wrong train' poorly" $R || fail "the poorly predicted recording is not named"
[[ $(grep -c "poorly" $R) -eq 1 ]] || fail "the well predicted recording is warned about too"
grep -q "reference '60@500,8@500' asks for 60 N" $R || fail "the out-of-reach reference is not named"
for s in 10@800 12@600 60@500,8@500; do grep -qF "\`$s\`" $R || fail "report lacks the REF $s"; done
grep -q '`20 mA`' $R && grep -q '`30 mA`' $R || fail "the manifest's currents are not in the report"
grep -q 'drawn from the fitted muscle' $R && fail "manifest refs reported as drawn from the data"
[[ $(jget $S tune.refs) == '["10@800","12@600"]' ]] || fail "tune.refs: $(jget $S tune.refs)"
[[ $(jget $S control.staircase) == 60@500,8@500 ]] || fail "control.staircase"
[[ $(jget $S tune.cases.default.settings.alpha_max) == 1.5 ]] || fail "alpha_max is not 30 mA / 20 mA"
[[ $(wc -l <out2/ctl_default_ref1.csv) -eq 802 ]] || fail "ref1 lasts 800 ms"

# --- fes identify on the same recording: the same honesty ---
expect_ok "$FES" identify --data subj/train1.csv --train cft32:930,rest:600 --json narrow.json "${budget[@]}"
grep -q '^Km .* n/a .*at_bound' "$SCRATCH/out.txt" || fail "identify prints an se for Km at its bound"
grep -q "^note: Km is at its search bound" "$SCRATCH/out.txt" || fail "identify: no note for Km at its bound"
grep -q "^note: R0 = Km + 1.04 = 6.04 lies outside R0's own bounds" "$SCRATCH/out.txt" || fail "identify: no note for R0"
grep -q "^note: Km = 5 lies outside the published values" "$SCRATCH/out.txt" || fail "identify: no published-range note"
[[ $(jget narrow.json se.Km) == null ]] || fail "identify --json: se of Km at its bound is not null"
jget narrow.json se_note.Km | grep -q 'not meaningful' || fail "identify --json: no se_note for Km"
[[ $(jget narrow.json se_note.A) == null ]] || fail "identify --json: an se_note for A, which is not at a bound"

# --- the advice of the at-bound flag: a wider bound frees Km ---
expect_ok "$FES" identify --data subj/train1.csv --train cft32:930,rest:600 --bounds Km=0.005:50 \
  --json wide.json "${budget[@]}"
km=$(jget wide.json params.Km)
awk -v k="$km" 'BEGIN{exit !(k > 5.5 && k < 50)}' || fail "with Km's bound widened Km is $km"

# --- bad keys ---
bad() { # REGEX: manifest on stdin
  rm -rf badsubj && cp -r "$FIXTURES/biceps-like" badsubj && cat >badsubj/manifest.json
  expect_fail 2 "$1" -- "$FES" paper --data badsubj --out badout -q "${budget[@]}"
  no_file badout
}
ident='"identification": [{"data": "train1.csv", "train": "cft32:930,rest:600"}]'
bad 'refs.*2 to' <<<"{$ident, \"refs\": [\"10@500\"]}"
bad 'refs\[1\].*not a string' <<<"{$ident, \"refs\": [\"10@500\", 3]}"
bad "refs\\[0\\] 'x@1'" <<<"{$ident, \"refs\": [\"x@1\", \"10@500\"]}"
bad 'i_max_ma.*> 0' <<<"{$ident, \"i_max_ma\": -1}"
bad 'i_ident_ma.*above' <<<"{$ident, \"i_ident_ma\": 60, \"i_max_ma\": 40}"
bad 'period_ms.*> 0' <<<"{$ident, \"period_ms\": \"20\"}"
finish
