# fes run and fes plant on bad usage: exit 2, one line on stderr naming the
# option and the value, and no output file; --help for both.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok
run=("$FES" run --model paper --gains $G --period 20 --ref 80@100 --token-file tok -o out.csv --json out.json)
link=(--connect 127.0.0.1:5999)

expect_fail 2 "--listen, --connect or --stdio is required" -- "${run[@]}"
expect_fail 2 "give only one of --listen, --connect and --stdio" -- "${run[@]}" --connect 127.0.0.1:1 --stdio
expect_fail 2 "'nope' is not a numeric address" -- "${run[@]}" --connect nope:80
expect_fail 2 "port 99999 is out of range \[1, 65535\]" -- "${run[@]}" --connect 127.0.0.1:99999
expect_fail 2 "port 0 is out of range \[1, 65535\]" -- "${run[@]}" --connect 127.0.0.1:0
expect_fail 2 "'x' is not a non-negative integer" -- "${run[@]}" --connect 127.0.0.1:x
expect_fail 2 "is not ADDR:PORT or unix:PATH" -- "${run[@]}" --connect :80
expect_fail 2 "the socket path must have 1 to" -- "${run[@]}" --connect unix:
expect_fail 2 "the socket path must have 1 to" -- "${run[@]}" --connect "unix:/$(printf '%0200d' 0)"
expect_fail 2 "--ready-file is for --listen" -- "${run[@]}" "${link[@]}" --ready-file r
expect_fail 2 "--ready-file is for --listen" -- "$FES" run --model paper --gains $G --period 20 --ref 80@100 --stdio -o out.csv --ready-file r
for opt in noise:2 delay:1 dt:0.5; do
  expect_fail 2 "--${opt%:*} belongs to the plant \(fes plant --${opt%:*}\)" -- "${run[@]}" "${link[@]}" --${opt%:*} ${opt#*:}
done
expect_fail 2 "--alpha-max 1e\+09 is above 2.6, the alpha of --i-max 130 mA" -- "${run[@]}" "${link[@]}" --alpha-max 1e9
expect_fail 2 "--i-max 20000 mA is above the protocol's 10000 mA" -- "${run[@]}" "${link[@]}" --i-max 20000 --alpha-max 1
expect_fail 2 "--guard 20 ms must be below the period \(20 ms\)" -- "${run[@]}" "${link[@]}" --guard 20
expect_fail 2 "--hold 25 ms must be below the period \(20 ms\)" -- "${run[@]}" "${link[@]}" --hold 25
expect_fail 2 "--hold 5 ms is below --guard 6 ms" -- "${run[@]}" "${link[@]}" --hold 5 --guard 6
expect_fail 2 "--speed: 0 must be > 0" -- "${run[@]}" "${link[@]}" --speed 0
expect_fail 2 "--speed: 2000 is above 1000" -- "${run[@]}" "${link[@]}" --speed 2000
expect_fail 2 "--watchdog: 0 must be > 0 ms" -- "${run[@]}" "${link[@]}" --watchdog 0
expect_fail 2 "--wait: -1 must be > 0 s" -- "${run[@]}" "${link[@]}" --wait -1
expect_fail 2 "with --stdio, standard output is the protocol" -- "$FES" run --model paper --gains $G --period 20 --ref 80@100 --stdio
expect_fail 2 "--gains is required" -- "$FES" run --model paper --period 20 --ref 80@100 "${link[@]}"
expect_fail 2 "--ref is required" -- "$FES" run --model paper --gains $G --period 20 "${link[@]}"
expect_fail 2 "--period is required" -- "$FES" run --model paper --gains $G --ref 80@100 "${link[@]}"
expect_fail 2 "reference piece 1 '80@-1'" -- "$FES" run --model paper --gains $G --period 20 --ref 80@-1 "${link[@]}" --token-file tok
expect_fail 2 "option '--watchdog' given twice" -- "${run[@]}" "${link[@]}" --watchdog 10 --watchdog 20
no_file out.csv
no_file out.json

plant=("$FES" plant --model paper --listen 127.0.0.1:0 --token-file tok -o out.csv --pulses outp.csv --json out.json)
expect_fail 2 "--model is required" -- "$FES" plant --listen 127.0.0.1:0 --token-file tok
expect_fail 2 "--loss: 1 must be below 1" -- "${plant[@]}" --loss 1
expect_fail 2 "--rate: 0 must be > 0 Hz" -- "${plant[@]}" --rate 0
expect_fail 2 "--rate is above the protocol's 1e\+06" -- "${plant[@]}" --rate 2e6
expect_fail 2 "--delay: -1 must be >= 0 ms" -- "${plant[@]}" --delay -1
expect_fail 2 "--i-max is above the protocol's 10000" -- "${plant[@]}" --i-max 2e4
expect_fail 2 "--late-max: 'nan' is not a number" -- "${plant[@]}" --late-max nan
expect_fail 2 "'nosuch'" -- "$FES" plant --model nosuch --listen 127.0.0.1:0 --token-file tok
expect_fail 2 "with --stdio, standard output is the protocol" -- "$FES" plant --model paper --stdio -o -
expect_fail 2 "unexpected argument 'extra'" -- "${plant[@]}" extra
no_file out.csv
no_file outp.csv
no_file out.json

# help
expect_ok "$FES" run --help
for o in --watchdog --hold --guard --listen --connect --stdio --token-file --speed --gains --ref --anti-windup; do
  grep -q -- "$o" out.txt || fail "fes run --help lacks $o"
done
for o in --noise --delay --dt; do
  grep -q -- "^  $o " out.txt && fail "fes run --help lists $o, which is the plant's"
done
expect_ok "$FES" plant --help
for o in --rate --noise --delay --loss --late-max --listen --token-file --speed --pulses; do
  grep -q -- "$o" out.txt || fail "fes plant --help lacks $o"
done
expect_ok "$FES" help plant
grep -q "^usage: fes plant" out.txt || fail "fes help plant"
expect_ok "$FES" --help
grep -Eq "^  run " out.txt && grep -Eq "^  plant " out.txt || fail "fes --help does not list run and plant"

check_no_strays
finish
