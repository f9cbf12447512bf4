# fes study population --joint knee --ref-angle: every subject drives the
# knee and the scenarios control its angle; the table, the CSV's columns and
# the JSON's metrics named in degrees, the JSON's medians those of the CSV,
# the same bytes for one thread or two, a joint file as the preset, and the
# refusals (no knee, two kinds of reference, a bad joint or --angle-min)
# with no output file.
source "$(dirname "$0")/lib.bash"

common=(--model ding2003 --spread A=0.2,tau1=0.2 --subjects 3 --seed 4
  --ref-angle 60@400,45@400 --gains 0.0126,0.0011,0.24 --nmpc)

expect_ok "$FES" study population "${common[@]}" --joint knee --threads 1 \
  --subjects-csv k1.csv --json k1.json
grep -Eq '^pid +mse_deg2 ' out.txt || fail "no mse_deg2 line in the table: $(cat out.txt)"
grep -Eq '^nmpc +iae_deg_ms ' out.txt || fail "no nmpc iae_deg_ms line: $(cat out.txt)"
[[ $(head -1 k1.csv) == subject,A,tau1,pid_mse_deg2,pid_rmse_deg,pid_iae_deg_ms,nmpc_mse_deg2,nmpc_rmse_deg,nmpc_iae_deg_ms ]] ||
  fail "columns: $(head -1 k1.csv)"
[[ $(json_top k1.json ref_angle) == true && $(json_top k1.json angle_min_deg) == 0.0 ]] ||
  fail "ref_angle/angle_min_deg: $(json_top k1.json ref_angle) $(json_top k1.json angle_min_deg)"
grep -q '"mse_deg2": {' k1.json || fail "no mse_deg2 in the JSON"
grep -q '"mse": {' k1.json && fail "a force's mse in the knee's JSON"
grep -q '"joint": {' k1.json || fail "the JSON's model has no joint"
# the pid median of mse_deg2: the middle of the CSV's three (column 4)
want=$(tail -n +2 k1.csv | cut -d, -f4 | sort -g | sed -n 2p)
got=$(awk '$1 == "\"pid\":" {p = 1} p && $1 == "\"mse_deg2\":" {q = 1}
  q && $1 == "\"median\":" {v = $2; sub(/,$/, "", v); print v; exit}' k1.json)
awk -v a="$want" -v b="$got" 'BEGIN {d = a - b; if (d < 0) d = -d; exit !(d <= 1e-12 * a && a > 1 && a < 1e4)}' ||
  fail "pid mse_deg2 median: JSON $got, CSV $want (degrees squared expected)"

# two threads, and the preset written out as a joint file: the same bytes
printf '{"joint": {"mass_kg": 4.161, "com_m": 0.2513, "inertia_kgm2": 0.3481}}\n' >j.json
expect_ok "$FES" study population "${common[@]}" --joint j.json --threads 2 --subjects-csv k2.csv
cmp -s k1.csv k2.csv || fail "the knee's subjects depend on --threads or on the joint's spelling"

# the force loop on the same subjects: other numbers, the force's names
expect_ok "$FES" study population --model ding2003 --spread A=0.2,tau1=0.2 --subjects 3 --seed 4 \
  --ref 60@400,45@400 --gains 0.0126,0.0011,0.24 --joint knee --subjects-csv f.csv
[[ $(head -1 f.csv) == subject,A,tau1,pid_mse,pid_rmse,pid_iae ]] || fail "force columns: $(head -1 f.csv)"
cmp -s <(cut -d, -f1-3 f.csv | tail -n +2) <(cut -d, -f1-3 k1.csv | tail -n +2) ||
  fail "the draws differ between the force and the angle"

# refusals, no output
expect_fail 2 'needs a knee' -- "$FES" study population "${common[@]}" --json no1.json
no_file no1.json
expect_fail 2 'one kind of reference' -- "$FES" study population "${common[@]}" --joint knee \
  --ref 80@100 --json no2.json
no_file no2.json
expect_fail 2 'nosuch.json' -- "$FES" study population "${common[@]}" --joint nosuch.json \
  --json no3.json
no_file no3.json
expect_fail 2 'angle-min' -- "$FES" study population "${common[@]}" --joint knee \
  --angle-min x --json no4.json
no_file no4.json
"$FES" study population --help | grep -q -- '--ref-angle REF' || fail "--help lacks --ref-angle"

finish
