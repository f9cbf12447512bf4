# fes study, part 5: the NMPC against the tuned PID (a scaled-down run):
# its files, its table, and what the library says of it (the NMPC below the
# PID on the nominal staircase; the hold under fatigue for all three).
source "$(dirname "$0")/lib.bash"
expect_ok "$FES" study --out d --scale 0.05 --seed 3
grep -qF "## 5. Predictive control against the tuned PID" d/study.md || fail "study.md lacks part 5"
grep -q '^  "nmpc": ' d/study.json || fail "study.json lacks nmpc"
[[ $(head -1 d/nmpc.csv) == "ref,condition,mse_pid,mse_nmpc,nmpc_over_pid" ]] || fail "nmpc.csv header"
[[ $(wc -l <d/nmpc.csv) -eq 16 ]] || fail "nmpc.csv rows: $(wc -l <d/nmpc.csv)"
for r in staircase sine ramp; do
  [[ $(grep -c "^$r," d/nmpc.csv) -eq 5 ]] || fail "nmpc.csv: not 5 conditions for $r"
done
# the nominal staircase: the NMPC with the true model is the open-loop optimum (74.59 N^2)
awk -F, '$1 == "staircase" && $2 == "\"nominal\"" {ok = ($4 < $3 && $4 > 74.5 && $4 < 74.7)} END {exit !ok}' d/nmpc.csv ||
  fail "nominal staircase: $(grep '^staircase,"nominal"' d/nmpc.csv)"
[[ $(head -1 d/nmpc_fatigue.csv) == "controller,held_s,held_to_end,current_mean_ma,current_max_ma,mse" ]] || fail "nmpc_fatigue.csv header"
for c in pso_pid nmpc_fatigue_unknown nmpc_fatigue_model; do
  grep -q "^$c," d/nmpc_fatigue.csv || fail "nmpc_fatigue.csv lacks $c"
done
awk -F, 'NR > 1 && $5 > 130 + 1e-9 {exit 1}' d/nmpc_fatigue.csv || fail "above 130 mA under fatigue"
finish
