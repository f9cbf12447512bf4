# fes study population: the catalogue of bad inputs (tests/cli/hostile.bash
# says what every row must do: exit 2, one line naming the value, nothing
# written, no output created or changed). No row runs a subject.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

hostile_setup "study population" --subjects-csv=pop.csv --json=pop.json
# hostile.bash runs "fes $H_CMD": the subcommand's two words as two arguments
h_run() {
  local name=$1
  shift
  "$FES" study population "$@" </dev/null >"$name.out" 2>"$name.err"
  h_rc=$?
}
gains=(--gains 0.0935,0.0012,0.1511)
base=(--model paper --subjects 2 --ref 80@100 "${gains[@]}")
accept "${base[@]}" --spread A=0.2
accept --model ding2003-fatigue --subjects 2 --ref 80@100 "${gains[@]}" --spread tau_fat=0.3,alpha_tau1=0.2

# --- the spread: NAME=CV, positive parameters of the model's blocks ---
while IFS='|' read -r v pat; do
  reject spread "$pat" "${base[@]}" --spread "$v"
done <<'ROWS'
|--spread: the spread is empty
A|--spread: 'A' is not NAME=CV
=0.3|--spread: '=0.3' is not NAME=CV
A=|--spread: A: the CV '' is not a number
A=abc|--spread: A: the CV 'abc' is not a number
A=nan|--spread: A: the CV 'nan' is not a number
A=0|--spread: A: the coefficient of variation 0 must be in \(0, 10\]
A=-0.2|--spread: A: the coefficient of variation -0.2 must be in
A=11|--spread: A: the coefficient of variation 11 must be in
A=0.2,|--spread: '' is not NAME=CV
A=0.2,A=0.1|--spread: 'A' is given twice
foo=0.2|--spread: 'foo' is not a parameter a subject can differ in
offset=0.2|--spread: 'offset' is not a parameter
tau_fat=0.2|--spread: tau_fat: the model has no fatigue block
Is=0.2|--spread: Is: the model has no recruitment block
pd0=0.2|--spread: pd0: the model has no width block
ROWS
fat=(--model ding2003-fatigue --subjects 2 --ref 80@100 "${gains[@]}")
reject spread "--spread: alpha_A = -4e-07 in the model: only positive parameters can be spread" \
  "${fat[@]}" --spread alpha_A=0.2
reject spread "--spread: tau_fat: the subjects have no fatigue" "${fat[@]}" --spread tau_fat=0.2 --no-fatigue

# --- the correlations: A:B=R between spread parameters ---
sp=(--spread A=0.3,tau1=0.2,Km=0.3)
accept "${base[@]}" "${sp[@]}" --corr A:Km=0.5,tau1:Km=-0.3
while IFS='|' read -r v pat; do
  reject corr "$pat" "${base[@]}" "${sp[@]}" --corr "$v"
done <<'ROWS'
|--corr: the correlations are empty
A:Km|--corr: 'A:Km' is not A:B=R
A=0.5|--corr: 'A=0.5' is not A:B=R
:Km=0.5|--corr: ':Km=0.5' is not A:B=R
A:Km=x|--corr: A:Km: the correlation 'x' is not a number
A:Km=1|--corr: A:Km: the correlation 1 must be in \(-1, 1\)
A:Km=-1|--corr: A:Km: the correlation -1 must be in
A:A=0.5|--corr: A:A: a parameter with itself
A:tau2=0.5|--corr: A:tau2: 'tau2' is not a spread parameter
A:Km=0.2,Km:A=0.1|--corr: Km:A: the pair is given twice
A:tau1=0.9,A:Km=0.9,tau1:Km=-0.9|--corr: the correlations do not make a positive definite matrix
ROWS

# --- the fitted subjects to resample from ---
printf 'subject,A,tau1\n0,1.2,60\n1,2.4,80\n' >fits.csv
printf 'A,foo\n1.2,3\n' >fits_foo.csv
printf 'A,tau1\n1.2,60\n-1,80\n' >fits_neg.csv
printf 'A,A\n1.2,1.3\n' >fits_twice.csv
printf 'A,tau1\n' >fits_empty.csv
printf 'A,tau1\n1.2,abc\n' >fits_text.csv
pbase=(--model paper --subjects 2 --ref 80@100 "${gains[@]}")
accept "${pbase[@]}" --resample fits.csv
accept "${pbase[@]}" --resample fits.csv --spread Km=0.2
reject resample "--resample: .*nosuch.csv" "${pbase[@]}" --resample nosuch.csv
reject resample "--resample: fits_foo.csv: 'foo' is not a parameter a subject can differ in" "${pbase[@]}" --resample fits_foo.csv
reject resample "--resample: fits_neg.csv:3: fitted subject 2: A = -1" "${pbase[@]}" --resample fits_neg.csv
reject resample "--resample: fits_twice.csv: 'A' is given twice" "${pbase[@]}" --resample fits_twice.csv
reject resample "--resample: fits_empty.csv: no data rows" "${pbase[@]}" --resample fits_empty.csv
reject resample "--resample: fits_text.csv:2" "${pbase[@]}" --resample fits_text.csv

# --- required options, scenarios, counts ---
reject usage "--model is required" --spread A=0.2 --subjects 2 "${gains[@]}"
reject usage "--spread \(or --resample\) is required" --model paper --subjects 2 "${gains[@]}"
reject usage "--subjects is required" --model paper --spread A=0.2 "${gains[@]}"
reject usage "no scenario: give --gains, --tune or --nmpc" --model paper --spread A=0.2 --subjects 2
reject usage "unexpected argument 'extra'" "${base[@]}" --spread A=0.2 extra
reject usage "option '--spread' given twice" "${base[@]}" --spread A=0.2 --spread Km=0.2
reject_counts count --subjects --model paper --spread A=0.2 --ref 80@100 "${gains[@]}"
reject count "--subjects: 0 is out of range \[1, 100000000\]" --model paper --spread A=0.2 "${gains[@]}" --subjects 0
reject_counts count --seed "${base[@]}" --spread A=0.2
reject_counts count --threads "${base[@]}" --spread A=0.2
reject count "--threads: 1025 is out of range" "${base[@]}" --spread A=0.2 --threads 1025

# --- the model, the reference, the period, the gains ---
reject model "--model: 'nosuch'" --model nosuch --spread A=0.2 --subjects 2 "${gains[@]}"
reject ref "--ref: .*'banana'" --model paper --spread A=0.2 --subjects 2 "${gains[@]}" --ref banana
reject ref "--ref: .*" --model paper --spread A=0.2 --subjects 2 "${gains[@]}" --ref 80@0
reject_numbers period --period "${base[@]}" --spread A=0.2
reject period "--period: 0 must be > 0 ms" "${base[@]}" --spread A=0.2 --period 0
reject gains "--gains: '1,2' is not KP,KI,KD" --model paper --spread A=0.2 --subjects 2 --gains 1,2
reject gains "--gains: .*-1" --model paper --spread A=0.2 --subjects 2 --gains -1,0,0
reject plot "--plot: 'x.pdf' must end in .png or .svg" "${base[@]}" --spread A=0.2 --plot x.pdf
hostile_finish
