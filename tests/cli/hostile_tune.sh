# fes tune: the catalogue of bad inputs (tests/cli/hostile.bash says what
# every row must do: exit 2, one line naming the file, line and value,
# nothing written, no output created or changed). No row may start the
# search: every one is refused while the options and files are checked.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

hostile_setup tune --json=gains.json
quick=(--swarm 3 --iters 2)
base=(--model paper --period 20 --ref 80@100 "${quick[@]}")
accept "${base[@]}"
printf 't_ms,ref_n\n0,10\n50,20\n' >ref.csv
accept --model paper --period 20 --ref file:ref.csv --ref 80@100 "${quick[@]}"

# --- the loop: model, reference, period, limits, variants ---
hostile_loop_rows "${quick[@]}"
# A bad reference among good ones is named by its position.
reject ref "--ref: reference piece 1 'banana'" "${base[@]}" --ref 90@100 --ref banana
reject_files csv H_REFS "${base[@]}" --ref file:@F
many=()
for _ in $(seq 65); do many+=(--ref 80@100); done
reject ref "--ref: at most 64 references" --model paper --period 20 "${many[@]}"
reject ref "--ref is required" --model paper --period 20

# --- the search ---
for opt in --runs --swarm --iters --threads --seed --noise-seed; do
  reject_counts search "$opt" --model paper --period 20 --ref 80@100
done
reject_numbers search --effort "${base[@]}"
while IFS='|' read -r v pat; do
  reject search "$pat" --model paper --period 20 --ref 80@100 $v
done <<'ROWS'
--runs 0|--runs: 0 is out of range \[1, 100000\]
--runs 100001|--runs: 100001 is out of range
--swarm 0|--swarm: 0 is out of range
--iters 0|--iters: 0 is out of range
--iters 10000001|--iters: 10000001 is out of range
--threads 1025|--threads: 1025 is out of range
--effort -1|--effort: -1 must be >= 0 N\^2
--pso nosuch|--pso: 'nosuch' is not one of ldiw, paper, constriction
--pso LDIW|--pso: 'LDIW' is not one of
--runs 2 --runs 3|option '--runs' given twice
--seed 1 --seed 2|option '--seed' given twice
--bounds Kp=0:1 --bounds Ki=0:1|option '--bounds' given twice
--swar 4|unknown option '--swar' \(did you mean '--swarm'\?\)
--bogus|unknown option '--bogus'
--gains 1,2,3|unknown option '--gains'
extra|unexpected argument 'extra'
ROWS
reject search "--pso: '' is not one of" "${base[@]}" --pso ""
for v in "" Kp Kp= Kp=1 Kp=1: Kp=:1 Kp=1:0 Kp=1:1 Kp=-1:1 Kp=0:abc Kp=0:nan Kp=0:inf Kp=0:1e999 \
         Kp=0x0:1 Kx=0:1 kp=0:1 "Kp=0:1," ",Kp=0:1" Kp=0:1,,Ki=0:1 "Kp=0 :1" Kp=0:1:2; do
  reject search "--bounds" "${base[@]}" --bounds "$v"
done
reject search "--bounds: Kp=1:0 needs 0 <= LO < HI" "${base[@]}" --bounds Kp=1:0
reject search "--bounds: 'Kx=0:1' is not Kp=LO:HI" "${base[@]}" --bounds Kx=0:1
reject search "--bounds: Kp given twice in 'Kp=0:1,Kp=0:2'" "${base[@]}" --bounds Kp=0:1,Kp=0:2
reject search "--bounds: empty value" "${base[@]}" --bounds ""

# --- outputs ---
protect ref.csv m_extra.json
reject_unwritable --json "${base[@]}"
reject_out output "--json 'ref.csv' is also an input \\(--ref 'ref.csv'\\)" \
  --model paper --period 20 --ref 80@100 --ref file:ref.csv "${quick[@]}" --json ref.csv
printf '{"params": {"A": 2, "tau1": 40, "tau2": 90, "Km": 0.3}}' >m_good.json
protect ref.csv m_good.json
reject_out output "--json 'm_good.json' is also an input \\(--model 'm_good.json'\\)" \
  --model m_good.json --period 20 --ref 80@100 "${quick[@]}" --json m_good.json
hostile_finish
