# fes record: bad plans, options, folders and lines, refused before any
# line is opened or pulse sent (tests/cli/hostile.bash says what every row
# must do: exit 2, one line, nothing written). No device is needed: every
# row fails before the session.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

hostile_setup record
out=$SCRATCH/rows/fresh/rec
: >plain.txt
P=(--out "$out" --stim sm2:/dev/null --sensor serial:/dev/null)
T=(--train cft25:200)

# --- the options ---
reject option "--train \(or --plan\) is required" "${P[@]}"
reject option "--out is required" --train cft25:200 --stim sm2:/dev/null --sensor serial:/dev/null
reject option "--stim is required" --train cft25:200 --out "$out" --sensor serial:/dev/null
reject option "--sensor is required" --train cft25:200 --out "$out" --stim sm2:/dev/null
reject option "--stim: " "${T[@]}" --out "$out" --stim sm9:/dev/null --sensor serial:/dev/null
reject option "--sensor: 'tcp:1' is not serial:PATH\[@BAUD\]" "${T[@]}" --out "$out" --stim sm2:/dev/null --sensor tcp:1
reject option "--sensor: baud rate '123' is not one this system can set" "${T[@]}" --out "$out" --stim sm2:/dev/null --sensor serial:/dev/null@123
reject option "2 --label for 1 trains" "${P[@]}" "${T[@]}" --label a --label b
reject option "--fit 3: only 2 recordings" "${P[@]}" "${T[@]}" --train cft30:200 --fit 3
reject option "--sensor-tare 600 ms is longer than --pre 500 ms" "${P[@]}" "${T[@]}" --sensor-tare 600
reject option "--i-ident 80 mA is above --i-max 60 mA" "${P[@]}" "${T[@]}" --i-ident 80 --i-max 60
reject option "--ref: give 2 to 7" "${P[@]}" "${T[@]}" --ref 50@1000
reject option "--ref 'file:r.csv': not a REF the manifest can hold \(no file: references\)" "${P[@]}" "${T[@]}" --ref 50@1000 --ref file:r.csv
reject option "--ref '50@': not a REF the manifest can hold" "${P[@]}" "${T[@]}" --ref 50@1000 --ref 50@
reject option "--sensor-scale 0: must be finite and not 0" "${P[@]}" "${T[@]}" --sensor-scale 0
reject option "--channel" "${P[@]}" "${T[@]}" --channel 9
# the live view: loopback only, refused before anything opens
reject option "--view: '0.0.0.0' is not a loopback address" "${P[@]}" "${T[@]}" --view 0.0.0.0:0
reject option "--view: '192.168.1.1' is not a loopback address" "${P[@]}" "${T[@]}" --view 192.168.1.1:8080
reject option "--view: " "${P[@]}" "${T[@]}" --view 127.0.0.1
reject option "--view-file needs --view" "${P[@]}" "${T[@]}" --view-file vf
reject option "--plot x.pdf: the name must end in .png or .svg" "${P[@]}" "${T[@]}" --plot x.pdf
reject option "--watchdog" "${P[@]}" "${T[@]}" --watchdog 0
reject option "--rest" "${P[@]}" "${T[@]}" --rest -1
reject option "--pre" "${P[@]}" "${T[@]}" --pre nan
reject option "unexpected argument 'extra'" "${P[@]}" "${T[@]}" extra

# --- the plan: what the stimulator cannot play, refused whole ---
reject plan "train 2, pulse 2 \(at 5 ms\): .*the stimulator cannot play it" "${P[@]}" "${T[@]}" --train vft50:300
reject plan "train 1, pulse 1 .*cannot play it" "${P[@]}" --train cft25:200:w600
reject plan "train 1, pulse 1 .*cannot play it" "${P[@]}" "${T[@]}" --i-ident 140 --i-max 140
reject plan "train 1, pulse 4 \(at 55 ms\): pulse at 55.000 ms only 5.000 ms after .*cannot play it" "${P[@]}" --train cft25:50,cft5:50
reject spec "train 1" "${P[@]}" --train cft0:100
reject spec "nope.csv: cannot open" "${P[@]}" --train file:nope.csv

# --- plan files ---
printf '{"trains": ["cft25:200"], "colour": 1}\n' >p_key.json
printf '{"trains": [1]}\n' >p_type.json
printf '{"trains": []}\n' >p_empty.json
printf '{"trains": ["cft25:200"], "labels": ["a", "b"]}\n' >p_labels.json
printf '{"trains": ["cft25:200"], "fit": 0}\n' >p_fit.json
printf '{"trains": ["cft25:200"], "rest_ms": -5}\n' >p_rest.json
printf '{"trains": ' >p_cut.json
reject plan "p_key.json: unknown key 'colour'" "${P[@]}" --plan p_key.json
reject plan "p_type.json: trains\[0\] is not a string" "${P[@]}" --plan p_type.json
reject plan "p_empty.json: \"trains\" must be an array of 1 to" "${P[@]}" --plan p_empty.json
reject plan "p_labels.json: \"labels\" must be an array of one string per train" "${P[@]}" --plan p_labels.json
reject plan "p_fit.json: \"fit\" must be an integer >= 1" "${P[@]}" --plan p_fit.json
reject plan "p_rest.json: \"rest_ms\" must be a number >= 0" "${P[@]}" --plan p_rest.json
reject plan "p_cut.json:1: " "${P[@]}" --plan p_cut.json
reject plan "--plan gives the trains, labels and fit: not with --train" "${P[@]}" "${T[@]}" --plan p_key.json
reject plan "--plan gives the trains, labels and fit: not with --fit" "${P[@]}" --fit 1 --plan p_key.json

# --- the lines and the folder ---
reject link "plain.txt: not a serial line \(not a character device\)" --out "$out" "${T[@]}" --stim sm2:plain.txt --sensor serial:/dev/null
reject link "nope.tty: cannot use the serial line" --out "$out" "${T[@]}" --stim sm4:/dev/null --sensor serial:nope.tty
mkdir -p full && : >full/rec01_force.csv
reject out "--out 'full' exists and is not empty" --out full "${T[@]}" --stim sm2:/dev/null --sensor serial:/dev/null
reject out "--out 'plain.txt' exists and is not a folder" --out plain.txt "${T[@]}" --stim sm2:/dev/null --sensor serial:/dev/null
[[ $(ls full) == rec01_force.csv ]] || fail "a refused --out changed the folder"
hostile_finish
