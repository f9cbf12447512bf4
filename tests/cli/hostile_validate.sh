# fes validate: the catalogue of bad inputs (tests/cli/hostile.bash says
# what every row must do: exit 2, one line naming the file, line and value,
# nothing written (not even the table on standard output), no output
# created or changed).
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

"$FES" simulate --model paper --train cft30:1000 -o rec.csv || fail "cannot make rec.csv"
hostile_setup validate --json=scores.json
base=(--model paper --data rec.csv --train cft30:1000)
accept "${base[@]}"

# --- the recordings and their trains ---
hostile_records_rows --model paper
reject records "--baseline fit is for identify" "${base[@]}" --baseline fit
# The second recording fails: the first one's line must not be printed.

# --- JSON model files ---
hostile_json_files m_
reject_files json H_JSON --data rec.csv --train cft30:1000 --model @F
reject json "--model: empty model name" --data rec.csv --train cft30:1000 --model ""
reject json "--model: 'papr' is neither a preset" --data rec.csv --train cft30:1000 --model papr
reject json "--model is required" --data rec.csv --train cft30:1000

# --- options ---
reject option "unknown option '--bogus'" "${base[@]}" --bogus
reject option "unknown option '--mod' \\(did you mean '--model'\\?\\)" --mod paper --data rec.csv --train cft30:1000
reject option "unknown option '--runs'" "${base[@]}" --runs 2
reject option "option '--json' needs a value" "${base[@]}" --json
reject option "option '--model' given twice" "${base[@]}" --model paper
reject option "option '--baseline' given twice" "${base[@]}" --baseline none --baseline pre
reject option "unexpected argument 'extra'" "${base[@]}" extra

# --- outputs ---
protect rec.csv m_extra.json
reject_unwritable --json "${base[@]}"
reject_out output "--json 'rec.csv' is also an input \\(--data 'rec.csv'\\)" "${base[@]}" --json rec.csv
printf '{"params": {"A": 2, "tau1": 40, "tau2": 90, "Km": 0.3}}' >m_good.json
protect rec.csv m_good.json
reject_out output "--json 'm_good.json' is also an input \\(--model 'm_good.json'\\)" \
  --model m_good.json --data rec.csv --train cft30:1000 --json m_good.json
hostile_finish
