# One interface across the commands: the seed names, --settle-band, the
# relaxation that simulate adds after a file: train, the usage line of
# fes paper, and the documented reasons where defaults differ.
source "$(dirname "$0")/lib.bash"

# --- seeds: control's --seed is the noise seed, and tune's --seed seeds the
# noise too (same seed, same noise); --noise-seed is the same in both ---
loop=(--model paper --period 20 --ref 80@400 --noise 2)
expect_ok "$FES" control "${loop[@]}" --gains 0.1,0.001,0.1 --seed 7 --json c7.json -o /dev/null
expect_ok "$FES" control "${loop[@]}" --gains 0.1,0.001,0.1 --noise-seed 7 --json n7.json -o /dev/null
expect_ok "$FES" control "${loop[@]}" --gains 0.1,0.001,0.1 --seed 8 --json c8.json -o /dev/null
[[ $(json_top c7.json mse) == "$(json_top n7.json mse)" ]] || fail "control: --noise-seed 7 differs from --seed 7"
[[ $(json_top c7.json mse) != "$(json_top c8.json mse)" ]] || fail "control: the seed changes nothing"
expect_ok "$FES" tune "${loop[@]}" --iters 2 --seed 7 --json t7.json
grep -q '"noise_seed": 7' t7.json || fail "tune --seed 7 does not seed the noise"
expect_ok "$FES" tune "${loop[@]}" --iters 2 --seed 7 --noise-seed 3 --json t3.json
grep -q '"noise_seed": 3' t3.json || fail "tune --noise-seed does not override --seed"
# tune's gains, scored by control with the same seed, give tune's MSE
python3 - t7.json >g.txt <<'PY'
import json, sys; d = json.load(open(sys.argv[1])); print("%.17g,%.17g,%.17g" % (d["Kp"], d["Ki"], d["Kd"]))
PY
expect_ok "$FES" control "${loop[@]}" --gains "$(cat g.txt)" --seed 7 --json ct.json -o /dev/null
awk -v a="$(json_top t7.json mse)" -v b="$(json_top ct.json mse)" 'BEGIN{exit !(a == b)}' \
  || fail "tune --seed 7's mse $(json_top t7.json mse) != control --seed 7's $(json_top ct.json mse)"

# --- --settle-band: a wider band settles where 2 % does not ---
ripple=(--model paper --gains 0.0935,0.0012,0.1511 --period 20 --ref 80@1000 -o /dev/null)
expect_ok "$FES" control "${ripple[@]}" --json s2.json
expect_ok "$FES" control "${ripple[@]}" --settle-band 10 --json s10.json
python3 - s2.json s10.json <<'PY' || fail "settle band"
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:])
assert a["settings"]["settle_band_pct"] == 2 and b["settings"]["settle_band_pct"] == 10
sa, sb = a["steps"][0]["settle_ms"], b["steps"][0]["settle_ms"]
assert sb is not None and (sa is None or sb < sa), (sa, sb)
PY
expect_fail 2 "--settle-band: 0 must be > 0" -- "$FES" control "${ripple[@]}" --settle-band 0
expect_fail 2 "--settle-band: 101 % is above 100" -- "$FES" control "${ripple[@]}" --settle-band 101
expect_fail 2 "--settle-band.*nan" -- "$FES" control "${ripple[@]}" --settle-band nan

# --- simulate: a train ending in file: runs on to its last pulse + 1000 ms ---
printf 't_ms\n0\n30\n60\n90\n' >p.csv
expect_ok "$FES" simulate --model paper --train file:p.csv -o f.csv
[[ $(tail -1 f.csv | cut -d, -f1) == 1090 ]] || fail "file: train ends at $(tail -1 f.csv | cut -d, -f1), expected 1090"
awk -F, 'END {exit !($3 < 0.01)}' f.csv || fail "the force has not relaxed by 1090 ms"
expect_ok "$FES" simulate --model paper --train file:p.csv --until 200 -o u.csv
[[ $(tail -1 u.csv | cut -d, -f1) == 200 ]] || fail "--until does not win over the relaxation"
# a later segment starts at the train's own end (the last pulse), as before
expect_ok "$FES" simulate --model paper --train file:p.csv,rest:10 -o r.csv
[[ $(tail -1 r.csv | cut -d, -f1) == 100 ]] || fail "file:,rest:10 ends at $(tail -1 r.csv | cut -d, -f1), expected 100"
"$FES" simulate --help | grep -q 'pulse + 1000 ms' || fail "simulate --help does not document the relaxation"

# --- fes paper's usage line names every option its help lists ---
usage=$("$FES" paper --help | sed -n '1,/^$/p')
for opt in $("$FES" paper --help | sed '1,/^$/d' | grep -o -- '--[a-z][a-z-]*' | sort -u); do
  [[ $usage == *"$opt"* ]] || fail "fes paper's usage line omits $opt"
done

# --- where defaults differ, --help says why ---
"$FES" identify --help | grep -q "fes tune defaults to ldiw" || fail "identify --help: no word on the PSO default"
"$FES" tune --help | grep -q "fes identify defaults to" || fail "tune --help: no word on the PSO default"
"$FES" tune --help | grep -q "fes identify, whose threads" || fail "tune --help: no word on the thread default"
# the bounds syntax is the same NAME=LO:HI list in identify and tune
"$FES" identify --help | grep -q -- '--bounds NAME=LO:HI' || fail "identify --bounds syntax"
"$FES" tune --help | grep -q -- 'Kp=0:0.5,Ki=0:0.05' || fail "tune --bounds syntax"
# A message names the path the user gave whole, whatever its length (the
# library keeps a bounded copy, cut at 255 bytes): a 600-character path.
long=$PWD/$(printf 'p%.0s' $(seq 100))
long=$long/$(basename "$long")/$(basename "$long")/$(basename "$long")/$(basename "$long")/$(basename "$long")
mkdir -p "$long"
printf 't_ms,force_n\n0,1\n0,2\n' >"$long/rec.csv"
((${#long} > 600)) || fail "the long path has only ${#long} bytes"
"$FES" identify --data "$long/rec.csv" --train cft80:100 2>long.err
grep -qF "fes identify: $long/rec.csv:3: time 0" long.err || fail "identify cut the path: $(cut -c1-80 long.err)..."
"$FES" simulate --model paper --train "file:$long/absent.csv" 2>long.err
grep -qF "$long/absent.csv: cannot open" long.err || fail "simulate cut the path: $(cut -c1-80 long.err)..."
"$FES" control --model "$long/absent.json" --gains 0.1,0,0 --period 20 --ref 80@100 -o /dev/null 2>long.err
grep -qF "$long/absent.json: cannot open" long.err || fail "control cut the path: $(cut -c1-80 long.err)..."
finish
