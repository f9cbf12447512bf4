# fes control --controller nmpc on Ding 2007 width models (docs/nmpc.md):
# by current at a fixed --pulse-width and by width (--actuate width), on the
# staircase of docs/control.md, at most the MSE of the PID that fes tune
# tunes on the same reference and loop; whole-us widths within their
# limits, also with a plant unlike the model and on a tiring muscle; the
# NMPC's weights tuned by width chain to fes control; bad input exits 2.
source "$(dirname "$0")/lib.bash"

S=60@600,120@600,40@600
L=(--model ding2007 --period 25 --ref $S)
below() { awk -v a="$1" -v b="$2" 'BEGIN{exit !(a <= b)}'; }
# widths_in FILE MIN MAX: every pulse's width a whole us in [MIN, MAX]
widths_in() {
  awk -F, -v lo="$2" -v hi="$3" 'NR > 1 && !($8 >= lo && $8 <= hi && $8 == int($8)) {print "pulse " $1 ": width " $8; bad = 1}
    END {exit bad}' "$1" || fail "$1: a width outside [$2, $3] us or not whole"
}
T=(--runs "$(scaled 2)" --swarm 20 --iters "$(scaled 60 10)")

for act in current width; do
  A=(); [[ $act == width ]] && A=(--actuate width)
  expect_ok "$FES" tune "${L[@]}" "${A[@]}" "${T[@]}" --json pid_$act.json
  expect_ok "$FES" control --model ding2007 --period 25 --ref $S "${A[@]}" --gains pid_$act.json -o /dev/null --json cp_$act.json
  expect_ok "$FES" control --controller nmpc "${L[@]}" "${A[@]}" -o /dev/null --pulses p_$act.csv --json n_$act.json
  pid=$(json_top cp_$act.json mse) nmpc=$(json_top n_$act.json mse)
  echo "by $act: NMPC $nmpc N^2, tuned PID $pid"
  below "$nmpc" "$pid" || fail "by $act: NMPC $nmpc N^2 above the tuned PID's $pid"
  [[ $(json_in n_$act.json settings controller) == '"nmpc"' ]] || fail "settings.controller"
done
# by current every pulse has the pulse width; by width the widths move
awk -F, 'NR > 1 && $8 != 500 {exit 1}' p_current.csv || fail "by current: a width other than 500 us"
widths_in p_width.csv 20 500
awk -F, 'NR > 1 && !($5 >= 0 && $5 <= 0.8503) {exit 1}' p_width.csv || fail "by width: a fraction outside [0, q(500)]"
[[ $(awk -F, 'NR > 1 {print $8}' p_width.csv | sort -u | wc -l) -gt 10 ]] || fail "by width: the widths do not move"
# by current the prediction plays the given --pulse-width (another force scale)
expect_ok "$FES" control --controller nmpc "${L[@]}" --pulse-width 300 -o /dev/null --pulses p300.csv --json n300.json
awk -F, 'NR > 1 && $8 != 300 {exit 1}' p300.csv || fail "--pulse-width 300 not played"
below "$(json_top n300.json mse)" 60 || fail "--pulse-width 300: mse $(json_top n300.json mse) N^2"

# a plant unlike the model, other limits and current: the widths hold them
cat >wp.json <<'JSON'
{"params": {"tau1": 45, "tau2": 1, "Km": 0.18, "tau_c": 11, "R0": 1.22},
 "width": {"a_scale": 6.0, "pd0_us": 110, "pdt_us": 240}}
JSON
expect_ok "$FES" control --controller nmpc "${L[@]}" --plant wp.json --actuate width --width-min 50 --width-max 400 --current 60 --noise 2 -o /dev/null --pulses pq.csv --json nq.json
widths_in pq.csv 50 400
below "$(json_top nq.json mse)" 100 || fail "--plant wp.json: mse $(json_top nq.json mse) N^2"
# a tiring muscle: the filter follows a_scale, tau1, Km
expect_ok "$FES" control --controller nmpc --model ding2007-fatigue --period 25 --ref 100@20000 --actuate width -o /dev/null --pulses pf.csv --json nf.json
widths_in pf.csv 20 500
below "$(json_top nf.json mse)" 10 || fail "ding2007-fatigue by width: mse $(json_top nf.json mse) N^2"

# the NMPC's weights tuned by width chain to fes control
expect_ok "$FES" tune --controller nmpc "${L[@]}" --actuate width --swarm 4 --iters 2 --json nt.json
wr=$(json_top nt.json w_rate) we=$(json_top nt.json w_effort) mse=$(json_top nt.json mse)
expect_ok "$FES" control --controller nmpc "${L[@]}" --actuate width --w-rate "$wr" --w-effort "$we" -o /dev/null --json c.json
awk -v a="$(json_top c.json mse)" -v b="$mse" 'BEGIN {d = a - b; exit !(d < 1e-9 * b && -d < 1e-9 * b)}' ||
  fail "fes control with the tuned weights: mse $(json_top c.json mse), tuned $mse"

# bad input: no width between the limits gives force; a width model by width only
expect_fail 2 "alpha_max" -- "$FES" control --controller nmpc "${L[@]}" --actuate width --width-max 120 -o bad.csv
expect_fail 2 "width block" -- "$FES" control --controller nmpc --model paper --period 25 --ref $S --actuate width -o bad.csv
no_file bad.csv
finish
