# fes simulate: the catalogue of bad inputs (tests/cli/hostile.bash says
# what every row must do: exit 2, one line naming the file, line and value,
# nothing written, no output created or changed).
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

hostile_setup simulate -o=force.csv
base=(--model paper --train cft30:200)
accept "${base[@]}"
printf 't_ms,alpha\n0,1\n30,0.5\n' >pulses.csv
accept --model paper --train file:pulses.csv,rest:100

# --- CSV: the pulse file of a file: segment, alone and after a segment ---
hostile_pulse_files
reject_files csv H_PULSES --model paper --train file:@F
reject_files csv H_PULSES --model paper --train file:@F,rest:100
printf 't_ms\n0\n30\n' >p_ok.csv
reject csv "p_ok.csv: pulse at 0 ms comes before the end" --model paper --train cft30:100,file:p_ok.csv

# --- SPEC strings ---
for spec in "${H_BAD_SPECS[@]}"; do
  reject spec "--train" --model paper --train "$spec"
done
reject spec "--train: train segment 1 'cft30:100\\\\nrest:5'" --model paper --train $'cft30:100\nrest:5'
reject spec "--train: train segment 1 'x{200}': expected" --model paper --train "$(head -c 100000 /dev/zero | tr '\0' x)"
reject spec "--train: train segment 3 'banana'" --model paper --train cft30:100,rest:50,banana
reject spec "train has more than 10000000 pulses" --model paper --train "$(printf 'cft1:100000,%.0s' $(seq 1 200))rest:1"
reject spec "nope/x.csv: cannot open" --model paper --train file:nope/x.csv

# --- JSON model files ---
hostile_json_files m_
reject_files json H_JSON --model @F --train cft30:100
reject json "--model: empty model name" --model "" --train cft30:100
reject json "--model: 'papr' is neither a preset" --model papr --train cft30:100

# --- options ---
for opt in --dt --sample --until --noise; do
  reject_numbers option "$opt" "${base[@]}"
done
reject_counts option --seed "${base[@]}"
reject option "--dt: -1 must be > 0 ms" "${base[@]}" --dt -1
reject option "--dt: 0 must be > 0 ms" "${base[@]}" --dt 0
reject option "step 1e-05 ms: must be finite and >= 0.0001 ms" "${base[@]}" --dt 1e-5
reject option "--sample: 0 must be > 0 ms" "${base[@]}" --sample 0
reject option "--sample: -0 must be > 0 ms" "${base[@]}" --sample -0
reject option "the limit is 50000000 rows" "${base[@]}" --sample 1e-9
reject option "--until: -1 must be >= 0 ms" "${base[@]}" --until -1
reject option "end time 200000000 ms: must be finite, >= 0 and <= 100000000" "${base[@]}" --until 2e8
reject option "--noise: -2 must be >= 0 N" "${base[@]}" --noise -2
reject option "unknown option '--bogus'" "${base[@]}" --bogus
reject option "unknown option '-x'" "${base[@]}" -x
reject option "unknown option '--mod' \\(did you mean '--model'\\?\\)" --mod paper --train cft30:100
reject option "unknown option '--samp' \\(did you mean '--sample'\\?\\)" "${base[@]}" --samp=2
reject option "unknown option '--output' \\(did you mean|unknown option" "${base[@]}" --outp x.csv
reject option "option '--dt' needs a value" "${base[@]}" --dt
reject option "option '-o' needs a value" "${base[@]}" -o
reject option "option '--train' given twice" "${base[@]}" --train cft30:100
reject option "option '--dt' given twice" "${base[@]}" --dt 1 --dt 1
reject option "option '--model' given twice" "${base[@]}" --model paper
reject option "unexpected argument 'extra'" "${base[@]}" extra
reject option "--model is required" --train cft30:100
reject option "--train is required" --model paper
reject option "--help|unknown option" "${base[@]}" --help=yes

# --- outputs ---
echo keep >kept.csv
protect pulses.csv m_extra.json kept.csv
reject_unwritable -o "${base[@]}"
reject_out output "-o 'pulses.csv' is also an input" --model paper --train file:pulses.csv -o pulses.csv
reject_out output "-o '\\./pulses.csv' is also an input \\(--train 'pulses.csv'\\)" --model paper --train file:pulses.csv,rest:100 -o ./pulses.csv
ln -sf pulses.csv link.csv
reject_out output "-o 'link.csv' is also an input" --model paper --train file:pulses.csv -o link.csv
cp m_extra.json m_good.json && printf '{"params": {"A": 2, "tau1": 40, "tau2": 90, "Km": 0.3}}' >m_good.json
protect pulses.csv m_good.json kept.csv
reject_out output "-o 'm_good.json' is also an input \\(--model 'm_good.json'\\)" --model m_good.json --train cft30:100 -o m_good.json
[[ -d ro ]] && rmdir ro
hostile_finish
