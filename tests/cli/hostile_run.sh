# fes run: bad devices and widths, refused before any connection (tests/cli/
# hostile.bash says what every row must do: exit 2, one line, nothing
# written). The link is a loopback port nobody listens on: a row that got as
# far as connecting would retry and fail with another message.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

printf 's3cret-token-0042\n' >tok && chmod 600 tok
hostile_setup run -o=run.csv --json=run.json
R=(--model paper --gains 0.1,0,0 --period 20 --ref 80@1000 --connect 127.0.0.1:9 --wait 1 --token-file tok)
W=(--model ding2007 --actuate width --gains 0.01,0,0 --period 20 --ref 80@1000 --connect 127.0.0.1:9 --wait 1 --token-file tok)

# --- the stimulator's line: checked before the session with the plant opens ---
: >plain.txt
mkdir -p adir
reject device "--stim: /nonexistent: cannot use the serial line: No such file or directory" "${R[@]}" --stim sm2:/nonexistent
reject device "--stim: /nonexistent/tty: cannot use the serial line" "${R[@]}" --stim sm4:/nonexistent/tty
reject device "--stim: plain.txt: not a serial line \(not a character device\)" "${R[@]}" --stim sm2:plain.txt
reject device "--stim: adir: not a serial line" "${R[@]}" --stim sm2:adir

# --- one rule for every width: the device's range, and 65 uC per phase ---
reject width "--pulse-width: 600 is not a whole number of us in 20-500 \(the stimulator's range\)" "${R[@]}" --stim sm2:/dev/null --pulse-width 600
reject width "--pulse-width: 10 is not a whole number of us in 20-500 \(the stimulator's range\)" "${R[@]}" --stim sm4:/dev/null --pulse-width 10
reject width "--pulse-width: 12000 is not a whole number of us in 1-10000 \(the line protocol's range\)" "${R[@]}" --pulse-width 12000
reject width "--pulse-width: 250.5 is not a whole number of us in 1-10000" "${R[@]}" --pulse-width 250.5
reject width "a pulse of 130 mA for 600 us is 78 uC per phase, above the 65 uC of the line protocol" "${R[@]}" --pulse-width 600
reject width "a pulse of 100 mA for 700 us is 70 uC per phase" "${R[@]}" --pulse-width 700 --i-max 100 --alpha-max 2
reject width "--width-max 600 us: widths go to the stimulator in whole us, 20 to 500" "${W[@]}" --stim sm2:/dev/null --width-max 600
reject width "--width-min 10 us: widths go to the stimulator in whole us, 20 to 500" "${W[@]}" --stim sm2:/dev/null --width-min 10
reject width "--current 100 mA for --width-max 1000 us is 100 uC a phase: above the limit of 65 uC" "${W[@]}" --current 100 --width-max 1000
reject width "for --width-max 20000 us is 1000 uC a phase: above the limit of 65 uC" "${W[@]}" --width-max 20000

# --- the force sensor's line: its spec, and checked before any connection ---
reject sensor "--speed is refused with --sensor" "${R[@]}" --sensor serial:/dev/null --speed 2
reject sensor "--sensor: 'tty0' is not serial:PATH\[@BAUD\]" "${R[@]}" --sensor tty0
reject sensor "--sensor: baud rate '12x' is not one this system can set" "${R[@]}" --sensor serial:/dev/null@12x
reject sensor "--sensor-scale needs --sensor" "${R[@]}" --sensor-scale 2
reject sensor "--sensor: /nonexistent: cannot use the serial line: No such file or directory" "${R[@]}" --sensor serial:/nonexistent
reject sensor "--sensor: /nonexistent: cannot use the serial line" "${R[@]}" --stim sm2:/dev/null --sensor serial:/nonexistent

# --- a Unix socket path longer than the system allows ---
long=unix:/tmp/$(printf 'x%.0s' $(seq 1 120))
reject link "--connect: 'unix:/tmp/x+': the socket path must have 1 to [0-9]+ characters" "${R[@]/127.0.0.1:9/$long}"
hostile_finish
