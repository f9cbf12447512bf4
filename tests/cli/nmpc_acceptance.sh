# The NMPC against the tuned PID under model error (issue's acceptance, in
# docs/nmpc.md): with --model paper --plant X, the NMPC's MSE is at most
# that of the PID that fes tune --model paper tunes on the same reference,
# run with --plant X. On the staircase, for ding2003 (another muscle) and
# the paper's muscle with A, tau1, Km off by 30 % either way.
source "$(dirname "$0")/lib.bash"
S=80@1000,130@1000,180@1000
expect_ok "$FES" tune --model paper --period 20 --ref $S --json tuned.json
# A x 0.7, tau1 x 1.3, Km x 0.7 and the other way
printf '{"params": {"A": 1.2285, "tau1": 88.816, "tau2": 102.2, "Km": 0.39417, "R0": 1.6031, "tau_c": 20}}\n' >weak.json
printf '{"params": {"A": 2.2815, "tau1": 47.824, "tau2": 102.2, "Km": 0.73203, "R0": 1.6031, "tau_c": 20}}\n' >strong.json
for X in ding2003 weak.json strong.json; do
  expect_ok "$FES" control --model paper --plant $X --gains tuned.json --period 20 --ref $S -o /dev/null --json pid.json
  expect_ok "$FES" control --controller nmpc --model paper --plant $X --period 20 --ref $S -o /dev/null --json nmpc.json
  pid=$(json_top pid.json mse) nmpc=$(json_top nmpc.json mse)
  echo "plant $X: tuned PID $pid N^2, NMPC $nmpc N^2"
  awk -v a="$nmpc" -v b="$pid" 'BEGIN {exit !(a + 0 <= b + 0)}' || fail "plant $X: NMPC $nmpc above the tuned PID's $pid"
  # alpha within its limits
  awk -v a="$(json_top nmpc.json alpha_max)" -v b="$(json_top nmpc.json alpha_min)" 'BEGIN {exit !(a <= 2.6 && b >= 0)}' ||
    fail "plant $X: alpha out of [0, 2.6]"
done
finish
