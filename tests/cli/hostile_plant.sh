# fes plant: bad devices and links, refused before any session (tests/cli/
# hostile.bash says what every row must do: exit 2, one line, nothing
# written). --stim-link never takes over what exists at its path.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/hostile.bash"

printf 's3cret-token-0042\n' >tok && chmod 600 tok
hostile_setup plant -o=trace.csv --pulses=pulses.csv --json=plant.json
P=(--model paper --listen 127.0.0.1:0 --token-file tok)

# --- the simulated stimulator's link: whatever is at the path stays ---
: >plain.txt
ln -sf /nonexistent/pts stale.tty
ln -sf plain.txt other.tty
mkdir -p adir
protect plain.txt
reject link "plain.txt: exists and is not a symbolic link: not replaced" "${P[@]}" --stim-device sm2 --stim-link plain.txt
reject link "stale.tty: exists \(another simulated device's link, or a stale one" "${P[@]}" --stim-device sm2 --stim-link stale.tty
reject link "other.tty: exists \(another simulated device's link" "${P[@]}" --stim-device sm4 --stim-link other.tty
reject link "adir: exists and is not a symbolic link" "${P[@]}" --stim-device sm2 --stim-link adir
[[ $(readlink stale.tty) == /nonexistent/pts && $(readlink other.tty) == plain.txt ]] ||
  fail "a refused --stim-link changed the links there"

# --- the device's options, through the library's one check ---
reject option "--width-min 300 us is above --width-max 200 us" "${P[@]}" --width-min 300 --width-max 200
reject option "--width-max: 400.5 is not a whole number of us in 1-10000" "${P[@]}" --width-max 400.5
reject option "--loss: 1 must be below 1" "${P[@]}" --loss 1
reject option "--rate is above the protocol's 1e\+06" "${P[@]}" --rate 2e6
reject option "--delay: 2e\+06 ms is more than a million samples" "${P[@]}" --delay 2e6

# --- a Unix socket path longer than the system allows ---
long=unix:$SCRATCH/$(printf 'x%.0s' $(seq 1 120))
reject link "--listen: 'unix:.*x': the socket path must have 1 to [0-9]+ characters" "${P[@]/127.0.0.1:0/$long}"
hostile_finish
