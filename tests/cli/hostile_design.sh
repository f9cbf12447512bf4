# fes design: the catalogue of bad inputs (tests/cli/hostile.bash says what
# every row must do: exit 2, one line naming the file, line and value,
# nothing written, no output created or changed). No row starts the search.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

hostile_setup design --json=d.json --plot=d.png
base=(--model paper --budget 400 --ipi-min 60 --doublets off)
accept "${base[@]}"

# --- the model and the free parameters ---
hostile_json_files m_
reject_files json H_JSON --budget 400 --model @F
reject json "--model: 'papr' is neither a preset" --model papr --budget 400
reject json "--model is required" --budget 400
reject free "--free: offset may be negative: the information is taken in log coordinates" "${base[@]}" --free A,offset
reject free "--free: alpha_A may be negative" --model ding2003-fatigue --budget 400 --free A,alpha_A
reject free "--free: 'bogus' is not a parameter" "${base[@]}" --free A,bogus
reject free "--free: 'A' is also held by --fix" "${base[@]}" --free A,tau1 --fix A=2
printf '{"params": {"A": 2, "tau1": 40, "tau2": 0, "Km": 0.3}}' >m_tau2.json
reject free "--free: tau2 = 0: a free parameter must be > 0" --model m_tau2.json --budget 400
reject free "--free: pd0: the model has no such parameter" "${base[@]}" --free A,pd0
reject free "--free: A: listed twice" "${base[@]}" --free A,A
reject free "--free: Is may be negative" --model hmed2018 --budget 400 --free A,Is
reject free "--free: no free parameter left" "${base[@]}" --free 4 --fix A=1,tau1=50,tau2=90,Km=0.3
reject fix "--fix: 'tau1' is not NAME=VALUE" "${base[@]}" --fix tau1
reject fix "--fix: 'offset' is not a model parameter" "${base[@]}" --fix offset=3
reject fix "--fix: 'A' is given twice" "${base[@]}" --fix A=1,A=2
reject fix "--fix: tau1 = -5 ms: must be > 0" "${base[@]}" --fix tau1=-5
reject fix "--fix: 'zz' is not a number" "${base[@]}" --fix tau1=zz

# --- the search's limits ---
reject_numbers limits --budget --model paper
reject limits "--budget: 100 must be >= 200 ms" --model paper --budget 100
reject limits "--budget is required" --model paper
reject_numbers limits --noise "${base[@]}"
reject limits "--noise: 0 must be > 0 N" "${base[@]}" --noise 0
reject_numbers limits --ipi-min --model paper --budget 400
reject limits "--ipi-min: 150 ms is above the candidates' longest interval \\(100 ms\\)" --model paper --budget 400 --ipi-min 150
reject limits "--ipi-min: 0 must be > 0 ms" --model paper --budget 400 --ipi-min 0
reject_numbers limits --force-max "${base[@]}"
reject limits "--force-max: -3 must be > 0 N" "${base[@]}" --force-max -3
reject limits "no candidate train within the limits \\(the force limit 0.5 N" "${base[@]}" --force-max 0.5
reject_numbers limits --fatigue-max --model ding2003-fatigue --budget 400 --doublets off
reject limits "--fatigue-max: 1.5 must be a fraction below 1" --model ding2003-fatigue --budget 400 --fatigue-max 1.5
reject limits "--fatigue-max: the model has no fatigue block" "${base[@]}" --fatigue-max 0.1
reject_numbers limits --rest "${base[@]}"
reject limits "--rest: -1 must be >= 0 ms" "${base[@]}" --rest -1
reject limits "--doublets: 'maybe' is not on or off" --model paper --budget 400 --doublets maybe

# --- the compared protocols and the recordings given ---
reject compare "--compare 'cft0:100': .*cft0" "${base[@]}" --compare cft0:100
reject compare "--compare 'file:nope.csv': nope.csv: cannot open" "${base[@]}" --compare file:nope.csv
reject compare "--compare 'cft30:100:w200,cft30:100': .*pulse 5 .*width" --model ding2007 --budget 400 --compare cft30:100:w200,cft30:100
mkdir -p g_none g_bad g_empty
printf '{"identification": "r1.csv"}' >g_bad/manifest.json
printf '{"identification": [{"data": "missing.csv", "train": "cft30:1000"}]}' >g_empty/manifest.json
reject given "--given g_none: g_none/manifest.json: cannot open" "${base[@]}" --given g_none
reject given "--given g_bad: manifest.json: \"identification\" must be a non-empty list" "${base[@]}" --given g_bad
reject given "missing.csv" "${base[@]}" --given g_empty

# --- options ---
reject option "unknown option '--bogus'" "${base[@]}" --bogus
reject option "option '--budget' given twice" "${base[@]}" --budget 500
reject option "option '--json' needs a value" "${base[@]}" --json
reject option "unexpected argument 'extra'" "${base[@]}" extra
reject_out option "--plot: 'd.txt' must end in .png or .svg" "${base[@]}" --plot d.txt

# --- outputs ---
reject_unwritable --json "${base[@]}"
printf '{"params": {"A": 2, "tau1": 40, "tau2": 90, "Km": 0.3}}' >m_good.json
protect m_good.json
reject_out output "--json 'm_good.json' is also an input \\(--model 'm_good.json'\\)" \
  --model m_good.json --budget 400 --json m_good.json
hostile_finish
