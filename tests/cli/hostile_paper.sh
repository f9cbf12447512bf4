# fes paper: the catalogue of bad manifests (tests/cli/hostile.bash says
# what every row must do: exit 2, one line naming the manifest and the
# field, nothing written), then what a data folder must never do: run a
# command from a label or a file name (in fes paper, and when its figure
# scripts are run again by gnuplot), and what a signal must never leave: the
# staging folder.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"
: "${FIXTURES:?}"

# No output option of the harness: every row gives its own --out inside
# the row's directory, which must stay empty.
hostile_setup paper
quick=(-q --runs 1 --iters 2)
cp -r "$FIXTURES/biceps-like" subj
printf 't_ms,alpha\n0,1\n100,1\n' >outside.csv
good='"identification": [{"data": "train1.csv", "train": "cft32:930,rest:600"}]'

# man NAME JSON: the folder NAME with the fixture's recordings and the
# manifest JSON (the members inside the braces).
man() {
  rm -rf "$1" && mkdir "$1" && cp subj/*.csv "$1"/
  printf '{%s}\n' "$2" >"$1/manifest.json"
}
# row CLASS PATTERN JSON: a manifest refused with PATTERN after
# "DIR/manifest.json: ".
n=0
row() {
  n=$((n + 1))
  man "m$n" "$3"
  reject "$1" "m$n/manifest\\.json: $2" --data "m$n" --out "$SCRATCH/rows/fresh/out" "${quick[@]}"
}

man ok "$good"
accept --data ok --out "$SCRATCH/rows/ok/out" "${quick[@]}"

# --- paths outside the manifest's folder: refused before they are read,
# so no message quotes a foreign file ---
ent() { printf '"identification": [{"data": "%s", "train": "%s"}]' "$1" "$2"; }
out="is outside the manifest's folder"
row path "identification\\[0\\]\\.data '\\.\\./\\.\\./\\.\\./etc/passwd' $out" "$(ent ../../../etc/passwd cft32:930)"
row path "identification\\[0\\]\\.data '/etc/passwd' $out" "$(ent /etc/passwd cft32:930)"
row path "identification\\[0\\]\\.data '\\.\\./subj/train1\\.csv' $out" "$(ent ../subj/train1.csv cft32:930)"
row path "identification\\[0\\]\\.data 'sub/\\.\\./\\.\\./x\\.csv' $out" "$(ent sub/../../x.csv cft32:930)"
row path "identification\\[0\\]\\.train: pulse file '/etc/passwd' $out" "$(ent train1.csv file:/etc/passwd)"
row path "identification\\[0\\]\\.train: pulse file '\\.\\./outside\\.csv' $out" "$(ent train1.csv file:../outside.csv)"
row path "validation\\[0\\]\\.data '/etc/hostname' $out" "$good, \"validation\": [{\"data\": \"/etc/hostname\", \"train\": \"cft32:930\"}]"
# symbolic links that lead out: to a file, to a folder, to the parent
n=$((n + 1)) && man "m$n" "$(ent link.csv cft32:930)" && ln -s /etc/passwd "m$n/link.csv"
reject path "m$n/manifest\\.json: identification\\[0\\]\\.data 'link\\.csv' $out" --data "m$n" --out "$SCRATCH/rows/fresh/out" "${quick[@]}"
n=$((n + 1)) && man "m$n" "$(ent etc/passwd cft32:930)" && ln -s /etc "m$n/etc"
reject path "m$n/manifest\\.json: identification\\[0\\]\\.data 'etc/passwd' $out" --data "m$n" --out "$SCRATCH/rows/fresh/out" "${quick[@]}"
n=$((n + 1)) && man "m$n" "$(ent up/subj/train1.csv cft32:930)" && ln -s .. "m$n/up"
reject path "m$n/manifest\\.json: identification\\[0\\]\\.data 'up/subj/train1\\.csv' $out" --data "m$n" --out "$SCRATCH/rows/fresh/out" "${quick[@]}"
n=$((n + 1)) && man "m$n" "$(ent train1.csv file:p.csv)" && ln -s ../outside.csv "m$n/p.csv"
reject path "m$n/manifest\\.json: identification\\[0\\]\\.train: pulse file 'p\\.csv' $out" --data "m$n" --out "$SCRATCH/rows/fresh/out" "${quick[@]}"
# a link that stays inside is a file like any other (a whole run: not
# under valgrind, where the first control row stands for it)
n=$((n + 1)) && man "m$n" "$(ent same.csv cft32:930,rest:600)" && ln -s train1.csv "m$n/same.csv"
[[ -n ${FES_WRAP:-} ]] || accept --data "m$n" --out "$SCRATCH/rows/ok/out" "${quick[@]}"
# not a regular file: a FIFO would block the run for ever, a folder is none
n=$((n + 1)) && man "m$n" "$(ent fifo.csv cft32:930)" && mkfifo "m$n/fifo.csv"
reject path "m$n/manifest\\.json: identification\\[0\\]\\.data 'fifo\\.csv' is not a regular file" --data "m$n" --out "$SCRATCH/rows/fresh/out" "${quick[@]}"
n=$((n + 1)) && man "m$n" "$(ent dir.csv cft32:930)" && mkdir "m$n/dir.csv"
reject path "m$n/manifest\\.json: identification\\[0\\]\\.data 'dir\\.csv' is not a regular file" --data "m$n" --out "$SCRATCH/rows/fresh/out" "${quick[@]}"

# --- numbers: each bounded, each named ---
while IFS='|' read -r json pat; do
  row number "$pat" "$good, $json"
done <<'ROWS'
"period_ms": 1e-9|"period_ms" 1e-09 ms: must be at least 1 ms
"period_ms": 0|"period_ms" must be a number > 0 \(ms\)
"period_ms": -20|"period_ms" must be a number > 0 \(ms\)
"period_ms": "20"|"period_ms" must be a number > 0 \(ms\)
"period_ms": 1e300|"period_ms" 1e\+300 ms: must be at most 1000 ms
"period_ms": 5e8|"period_ms" 500000000 ms: must be at most 1000 ms
"period_ms": 1001|"period_ms" 1001 ms: must be at most 1000 ms
"period_ms": 600, "refs": ["10@500", "10@1000"]|"period_ms" 600 ms is longer than refs\[0\] '10@500' \(500 ms\)
"i_max_ma": 1e308|"i_max_ma" 1e\+308 mA: must be at most 10000 mA
"i_ident_ma": 1e300, "i_max_ma": 1e308|"i_ident_ma" 1e\+300 mA: must be at most 10000 mA
"i_ident_ma": -5|"i_ident_ma" must be a number > 0 \(mA\)
"i_max_ma": 0|"i_max_ma" must be a number > 0 \(mA\)
"i_ident_ma": 60, "i_max_ma": 40|"i_ident_ma" \(60 mA\) is above "i_max_ma" \(40 mA\)
"noise_sd_n": 1e200|"noise_sd_n" 1e\+200 N: must be at most 1000000 N
"noise_sd_n": -1|"noise_sd_n" must be a number >= 0 \(N\)
"refs": ["0@1000", "0@1000"]|refs\[0\] '0@1000' is 0 N throughout
"refs": ["10@1000", "0@500,0@500"]|refs\[1\] '0@500,0@500' is 0 N throughout
"refs": ["1e300@1000", "10@1000"]|refs\[0\] '1e300@1000' asks for 1e\+300 N: at most 1000000 N
"refs": ["10@1000", "10@100000"]|refs\[1\] '10@100000' lasts 100000 ms: at most 60000 ms
"refs": ["10@1000"]|"refs" must be a list of 2 to 7 REF strings
"refs": ["10@500", "10@500", "10@500", "10@500", "10@500", "10@500", "10@500", "10@500"]|"refs" must be a list of 2 to 7
"refs": ["10@500", 3]|refs\[1\] is not a string
"refs": ["x@1", "10@500"]|refs\[0\] 'x@1'
"truth": {"A": "1"}|truth\.A must be a finite number
ROWS
row number "refs\\[0\\] is longer than 159 characters" "$good, \"refs\": [\"$(printf '10@1,%.0s' $(seq 40))10@1\", \"10@500\"]"

# --- a label or a file name never runs a command ---
# Backquotes run a shell command in a gnuplot string between double
# quotes; with quotes, backslashes, a new line, $ and non-ASCII beside them.
mkdir -p evil
cp subj/*.csv evil/
cp subj/train1.csv 'evil/r`touch PWNED_NAME`.csv'
cat >evil/manifest.json <<'EOF'
{"identification": [
   {"data": "train1.csv", "train": "cft32:930,rest:600",
    "label": "x`touch PWNED`y it's ''\\ \"q\" $(touch PWNED_D) $HOME @x\nnext caf\u00e9 \u00b5"},
   {"data": "r`touch PWNED_NAME`.csv", "train": "cft32:930,rest:600"}],
 "validation": [{"data": "train3.csv", "train": "cft32:620,rest:600", "label": "'`touch PWNED_V`'"}]}
EOF
expect_ok "$FES" paper --data evil --out evilout "${quick[@]}"
pwned() { find "$SCRATCH" -name 'PWNED*' | head -3; }
[[ -z $(pwned) ]] || fail "a label ran a command: $(pwned)"
if gnuplot -e 'set terminal svg' >/dev/null 2>&1; then
  for gp in evilout/*.gp; do
    (cd evilout && gnuplot "$(basename "$gp")" >/dev/null 2>&1) || fail "gnuplot fails on $gp run again"
  done
  [[ -z $(pwned) ]] || fail "a figure's script, run again, ran a command: $(pwned)"
  # the labels are drawn as written (a new line a space)
  grep -qF 'x`touch PWNED`y it'"'"'s '"''"'\ "q" $(touch PWNED_D) $HOME @x next café µ' evilout/fig_ident.svg ||
    fail "fig_ident.svg does not show the label as written"
  grep -qF 'r`touch PWNED_NAME`.csv' evilout/fig_ident.svg || fail "fig_ident.svg does not show the file name"
fi
grep -q '"label": "x`touch PWNED`y it'"'"'s' evilout/summary.json || fail "summary.json lacks the label"

# a folder whose name is not UTF-8 is named in summary.json all the same
# (jansson refuses such bytes: U+FFFD stands for them)
cp -r ok $'bad\xffname'
expect_ok "$FES" paper --data $'bad\xffname' --out utf8out "${quick[@]}"
grep -q $'"dir": "bad\xef\xbf\xbdname"' utf8out/summary.json || fail "summary.json lacks the data folder"
grep -q $'"command": ".*--data bad\xef\xbf\xbdname' utf8out/summary.json || fail "summary.json lacks the command"

# --- a signal leaves no staging folder, and the status is 128 + N ---
# (the default budget: the run lasts seconds, the signal comes first)
for sig in TERM INT HUP; do
  rm -rf sig && mkdir sig
  "$FES_BIN" paper --data subj --out sig/out -q &
  pid=$!
  for _ in $(seq 200); do
    compgen -G 'sig/out.tmp.*' >/dev/null && break
    sleep 0.05
  done
  compgen -G 'sig/out.tmp.*' >/dev/null || fail "SIG$sig: no staging folder appeared"
  sleep 0.3
  kill -"$sig" "$pid"
  wait "$pid"
  rc=$?
  want=$((128 + $(kill -l "$sig")))
  [[ $rc -eq $want ]] || fail "SIG$sig: exit $rc, expected $want"
  left=$(ls -A sig)
  [[ -z $left ]] || fail "SIG$sig left: $left"
done

hostile_finish
