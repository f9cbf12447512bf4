# fes control: the catalogue of bad inputs (tests/cli/hostile.bash says
# what every row must do: exit 2, one line naming the file, line and value,
# nothing written, none of the three outputs created or changed).
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

hostile_setup control -o=trace.csv --pulses=pulses.csv --json=m.json
G=0.0935,0.0012,0.1511
base=(--model paper --gains $G --period 20 --ref 80@100)
accept "${base[@]}"
printf 't_ms,ref_n\n0,10\n50,20\n' >ref.csv
printf '{"Kp": 0.1, "Ki": 0.01, "Kd": 0.1, "runs": [1, 2]}' >gains.json
accept --model paper --gains gains.json --period 20 --ref file:ref.csv

# --- the loop: model, reference, period, limits, variants ---
hostile_loop_rows --gains $G

# --- the gains: a triple or a JSON file ---
for v in "" -1,0,0 0,-0.5,0 nan,0,0 0,inf,0 1e999,0,0 0x1,0,0 1,2 1,2,3,4 1,,3 ,1,2 "1, 2, 3" \
         "1,2,3," abc 1e-3 Kp=1,Ki=0,Kd=0; do
  reject gains "--gains|Kp|Ki|Kd" --model paper --period 20 --ref 80@100 --gains "$v"
done
reject gains "--gains: Kp = -1 must be finite and >= 0" --model paper --period 20 --ref 80@100 --gains -1,0,0
reject gains "--gains: '1,2' is not KP,KI,KD" --model paper --period 20 --ref 80@100 --gains 1,2
H_GAINS=()
h_file H_GAINS g_missing.json '{"Kp": 0.1, "Ki": 0.001}' "g_missing.json: 'Kd' is missing"
h_file H_GAINS g_string.json '{"Kp": "0.1", "Ki": 0.001, "Kd": 0}' "g_string.json: 'Kp' is not a number"
h_file H_GAINS g_bool.json '{"Kp": 0.1, "Ki": true, "Kd": 0}' "g_bool.json: 'Ki' is not a number"
h_file H_GAINS g_null.json '{"Kp": 0.1, "Ki": 0.01, "Kd": null}' "g_null.json: 'Kd' is not a number"
h_file H_GAINS g_nested.json '{"gains": {"Kp": 0.1, "Ki": 0.01, "Kd": 0.1}}' "g_nested.json: 'Kp' is missing"
h_file H_GAINS g_negative.json '{"Kp": -0.1, "Ki": 0.001, "Kd": 0}' "g_negative.json: Kp = -0.1 must be finite and >= 0"
h_file H_GAINS g_huge.json '{"Kp": 1e999, "Ki": 0.001, "Kd": 0}' "--gains: g_huge.json:1: real number overflow"
h_file H_GAINS g_bigint.json '{"Kp": 123456789012345678901234567890, "Ki": 0, "Kd": 0}' "--gains: g_bigint.json:1: too big integer"
h_file H_GAINS g_twice.json '{"Kp": 0.1, "Kp": 0.2, "Ki": 0, "Kd": 0}' "--gains: g_twice.json:1: duplicate object key"
h_file H_GAINS g_array.json '[0.1, 0.001, 0.1]' "g_array.json: 'Kp' is missing|g_array.json: .*not a JSON object"
h_file H_GAINS g_number.json '0.1' "--gains: g_number.json:1: '\\[' or '\\{' expected"
h_file H_GAINS g_truncated.json '{"Kp": 0.1, "Ki": 0.0' "--gains: g_truncated.json:1: "
h_file H_GAINS g_empty.json '' "--gains: g_empty.json:1: "
h_file H_GAINS g_nan.json '{"Kp": NaN, "Ki": 0, "Kd": 0}' "--gains: g_nan.json:1: invalid token"
h_file H_GAINS g_nul.json '{"Kp": 0.1\0, "Ki": 0, "Kd": 0}' "--gains: g_nul.json:1: binary data \\(a NUL byte\\)"
{ printf '{"Kp": '; head -c 100000 /dev/zero | tr '\0' '['; } >g_deep.json
H_GAINS+=("g_deep.json|--gains: g_deep.json:1: maximum parsing depth")
mkdir -p g_dir.json
H_GAINS+=("g_dir.json|--gains: g_dir.json: is a directory")
H_GAINS+=("g_absent.json|--gains: g_absent.json: cannot open: No such file")
H_GAINS+=("/dev/zero|--gains: /dev/zero: is not a regular file \\(a device\\)")
mkfifo g_fifo.json
H_GAINS+=("g_fifo.json|--gains: g_fifo.json: is not a regular file \\(a FIFO\\)")
reject_files gains H_GAINS --model paper --period 20 --ref 80@100 --gains @F

# --- the stimulator's outputs ---
reject_numbers option --volts-per-ma "${base[@]}"
reject_numbers option --pulse-width "${base[@]}"
reject_counts option --seed "${base[@]}"
reject option "--volts-per-ma: 0 must be > 0 V/mA" "${base[@]}" --volts-per-ma 0
reject option "--pulse-width: -1 must be > 0 us" "${base[@]}" --pulse-width -1
reject option "volts per mA 1e\\+308 V/mA: the voltage of the largest current is not finite" "${base[@]}" --volts-per-ma 1e308
reject option "pulse width 1e\\+306 us: the charge of the largest current is not finite" "${base[@]}" --pulse-width 1e306
reject option "unknown option '--bogus'" "${base[@]}" --bogus
reject option "unknown option '--runs'" "${base[@]}" --runs 3
reject option "option '--gains' given twice" "${base[@]}" --gains $G
reject option "option '--ref' given twice" "${base[@]}" --ref 90@100
reject option "unexpected argument 'extra'" "${base[@]}" extra
reject option "--gains is required" --model paper --period 20 --ref 80@100
reject option "--ref is required" --model paper --gains $G --period 20

# --- outputs (each of the three) ---
protect ref.csv gains.json
for o in -o --pulses --json; do
  reject_unwritable $o "${base[@]}"
  reject_out output "$o 'ref.csv' is also an input \\(--ref 'ref.csv'\\)" \
    --model paper --gains $G --period 20 --ref file:ref.csv $o ref.csv
  reject_out output "$o 'gains.json' is also an input \\(--gains 'gains.json'\\)" \
    --model paper --gains gains.json --period 20 --ref 80@100 $o gains.json
done
reject_out output "-o and --pulses both write to 'same.csv'" "${base[@]}" -o same.csv --pulses same.csv
reject_out output "-o and --json both write to 'same.csv'" "${base[@]}" -o same.csv --json ./same.csv
reject_out output "--pulses and --json both write to '-'" "${base[@]}" -o t.csv --pulses - --json -
reject_out output "-o and --pulses both write to '-'" "${base[@]}" --pulses -
[[ -e same.csv || -e t.csv ]] && fail "a rejected run created same.csv or t.csv"
hostile_finish
