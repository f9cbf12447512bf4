# fes identify: the catalogue of bad inputs (tests/cli/hostile.bash says
# what every row must do: exit 2, one line naming the file, line and value,
# nothing written, no output created or changed). No row may start a fit:
# every one is refused while the options and files are checked.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

"$FES" simulate --model paper --train cft30:1000 -o rec.csv || fail "cannot make rec.csv"
hostile_setup identify --json=fit.json
quick=(--runs 1 --swarm 3 --iters 2 --refine none --threads 1 -q)
base=(--data rec.csv --train cft30:1000 "${quick[@]}")
lean=(--data rec.csv --train cft30:1000 --swarm 3 --iters 2 --threads 1 -q)
accept "${base[@]}"

# --- the recordings and their trains ---
hostile_records_rows "${quick[@]}"
# a recording whose span no fit can simulate in time (each time within the
# reader's +-1e9 ms): refused by the library, as for Python
printf 't_ms,force_n\n-9e8,0\n0,1\n9e8,2\n' >span.csv
reject records "span.csv: the recording spans 1.8e\+09 ms .*: the limit is 100000000 ms" --data span.csv --train cft30:1000 "${quick[@]}"

# --- JSON model files ---
hostile_json_files m_
reject_files json H_JSON "${base[@]}" --model @F
reject json "--model: empty model name" "${base[@]}" --model ""
reject json "--model: 'papr' is neither a preset" "${base[@]}" --model papr

# --- what to fit ---
for v in "" 0 3 7 A,, ,A A,tua1 tua1 "A, tau1" a; do
  reject free "--free" "${base[@]}" --free "$v"
done
reject free "--free: unknown parameter 'tua1'" "${base[@]}" --free A,tua1
reject free "--free: empty item in 'A,,tau1'" "${base[@]}" --free A,,tau1
reject free "duplicate|twice" "${base[@]}" --free A,A
reject free "fatigue" "${base[@]}" --free A,alpha_A
reject free "recruitment" "${base[@]}" --free A,ar
reject free "--free: 'tau1' is also held by --fix" "${base[@]}" --free A,tau1 --fix tau1=50
reject free "no free parameter left" "${base[@]}" --fix A=1,tau1=50,tau2=100,Km=0.3
reject free "--free: the value is longer than 1023 bytes" "${base[@]}" --free "A$(printf ',tau1%.0s' $(seq 300))"
for v in "" tau1 tau1= =5 tau1=abc tau1=nan tau1=inf tau1=0x10 tau1=1e999 "tau1=5," ",tau1=5" nosuch=1 \
         tau1=5,tau1=6 tau1=5,tau1_ms=6; do
  reject fix "--fix" "${base[@]}" --fix "$v"
done
reject fix "--fix: 'tau1' given twice" "${base[@]}" --fix tau1=5,tau1=6
reject fix "tau1 = -3 ms: must be > 0" "${base[@]}" --fix tau1=-3
reject fix "R0 = 0.5: must be >= 1" "${base[@]}" --free A,tau1,tau2,Km --fix R0=0.5
reject fix "--fix offset: use --baseline" "${base[@]}" --fix offset=1
reject fix "--fix alpha_A: the model has no fatigue block" "${base[@]}" --fix alpha_A=1
# A value cut at 1023 bytes used to hold the parameter at its first digits.
reject fix "--fix: the value is longer than 1023 bytes" "${base[@]}" --fix "tau2=100$(printf ',tau2_ms=100%.0s' $(seq 100)),tau_c=25"
for v in "" A A=1 A=1: A=:2 A=5:1 A=1:1 A=nan:2 A=1:inf A=0x1:2 A=1:2, ,A=1:2 nosuch=1:2 \
         R0=1:2 tau1=-5:10 A=1:2:3 "A=1 :2"; do
  reject bounds "--bounds" "${base[@]}" --bounds "$v"
done
reject bounds "lower < upper" "${base[@]}" --bounds A=5:1
reject bounds "not a free" "${base[@]}" --bounds R0=1:2
reject bounds "must stay > 0" "${base[@]}" --bounds tau1=-5:10
reject bounds "--bounds: unknown parameter 'nosuch'" "${base[@]}" --bounds nosuch=1:2

# --- the method ---
for v in "" banana PAPER ldiw2; do
  reject method "--pso: unknown variant '$v'" "${base[@]}" --pso "$v"
done
for v in "" yes LM none2; do
  reject method "--refine: '$v' is not lm or none" "${lean[@]}" --refine "$v"
done
for v in "" lin LOG; do
  reject method "--space: '$v' is not log or linear" "${base[@]}" --space "$v"
done
for opt in --runs --swarm --iters --threads --seed; do
  reject_counts method "$opt" --data rec.csv --train cft30:1000 -q
done
reject method "--runs: 0 is out of range \\[1, 100000\\]" "${lean[@]}" --runs 0
reject method "--runs: 100001 is out of range" --data rec.csv --train cft30:1000 --runs 100001
reject method "--swarm: 0 is out of range" --data rec.csv --train cft30:1000 --swarm 0
reject method "--swarm: 100001 is out of range" --data rec.csv --train cft30:1000 --swarm 100001
reject method "--iters: 0 is out of range" --data rec.csv --train cft30:1000 --iters 0
reject method "--iters: 10000001 is out of range" --data rec.csv --train cft30:1000 --iters 10000001
reject method "--threads: 1025 is out of range" --data rec.csv --train cft30:1000 --threads 1025
reject_numbers method --dt "${base[@]}"
reject method "--dt: 0 must be > 0 ms" "${base[@]}" --dt 0
reject method "step 1e-05 ms: must be finite and >= 0.0001 ms" "${base[@]}" --dt 1e-5

# --- options ---
reject option "unknown option '--bogus'" "${base[@]}" --bogus
reject option "unknown option '-x'" "${base[@]}" -x
reject option "unknown option '--dat' \\(did you mean '--data'\\?\\)" --dat rec.csv --train cft30:1000 "${quick[@]}"
reject option "option '--fix' needs a value" "${base[@]}" --fix
reject option "option '--runs' given twice" "${base[@]}" --runs 2
reject option "option '--model' given twice" "${base[@]}" --model paper --model paper
reject option "unexpected argument 'extra'" "${base[@]}" extra
reject option "option '--quiet' takes no value" "${base[@]}" --quiet=yes
reject option "option '--help' takes no value" "${base[@]}" --help=1

# --- outputs ---
protect rec.csv m_extra.json
reject_unwritable --json "${base[@]}"
reject_out output "--json 'rec.csv' is also an input \\(--data 'rec.csv'\\)" "${base[@]}" --json rec.csv
printf 't_ms\n0\n30\n' >pulses.csv
protect rec.csv pulses.csv
reject_out output "--json 'pulses.csv' is also an input \\(--train 'pulses.csv'\\)" \
  --data rec.csv --train file:pulses.csv "${quick[@]}" --json pulses.csv
printf '{"params": {"A": 2, "tau1": 40, "tau2": 90, "Km": 0.3}}' >m_good.json
protect rec.csv m_good.json
reject_out output "--json 'm_good.json' is also an input \\(--model 'm_good.json'\\)" "${base[@]}" --model m_good.json --json m_good.json
hostile_finish
