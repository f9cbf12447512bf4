# fes tune --controller nmpc: the NMPC's weights by PSO in log space, and the
# chain to fes control --w-rate/--w-effort (docs/nmpc.md).
source "$(dirname "$0")/lib.bash"
R=80@300,130@300
expect_ok "$FES" tune --controller nmpc --model paper --period 20 --ref $R --noise 2 --swarm 4 --iters 3 --json nt.json
[[ $(json_top nt.json controller) == '"nmpc"' ]] || fail "controller: $(json_top nt.json controller)"
wr=$(json_top nt.json w_rate) we=$(json_top nt.json w_effort) mse=$(json_top nt.json mse)
awk -v a="$wr" -v b="$we" 'BEGIN {exit !(a >= 1e-3 && a <= 1e3 && b >= 1e-4 && b <= 1e2)}' || fail "weights $wr $we outside the search"
[[ $(json_in nt.json pso evals) == 12 ]] || fail "evals: $(json_in nt.json pso evals)"
grep -q '"w_rate": ' <(sed -n '/"settings"/,$p' nt.json) || fail "settings.w_rate"
# the tuned weights chain: fes control reproduces the tuned MSE
expect_ok "$FES" control --controller nmpc --w-rate "$wr" --w-effort "$we" --model paper --period 20 --ref $R --noise 2 -o /dev/null --json c.json
awk -v a="$(json_top c.json mse)" -v b="$mse" 'BEGIN {d = a - b; exit !(d < 1e-9 * b && -d < 1e-9 * b)}' ||
  fail "fes control with the tuned weights: mse $(json_top c.json mse), tuned $mse"
[[ $(json_in c.json settings w_rate) == "$wr" ]] || fail "control settings.w_rate $(json_in c.json settings w_rate)"
# and they matter: other weights give another MSE
expect_ok "$FES" control --controller nmpc --w-rate 1000 --model paper --period 20 --ref $R --noise 2 -o /dev/null --json d.json
[[ $(json_top d.json mse) != "$mse" ]] || fail "--w-rate 1000 changed nothing"
# usage
expect_fail 2 "--w-rate: fes tune --controller nmpc tunes the weights" -- "$FES" tune --controller nmpc --w-rate 2 --model paper --period 20 --ref $R
expect_fail 2 "--w-effort is a weight of --controller nmpc" -- "$FES" control --w-effort 2 --gains 0.1,0,0 --model paper --period 20 --ref $R
expect_fail 2 "--w-rate" -- "$FES" control --controller nmpc --w-rate -1 --model paper --period 20 --ref $R
no_file x.json
finish
