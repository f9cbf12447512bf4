# The options of the stimulator links, refused before anything starts (no
# timing: this one runs under valgrind too).
source "$(dirname "$0")/lib.bash"
make_tok() { printf 's3cret-token-0042\n' >tok && chmod 600 tok; }
make_tok
R=(run --model paper --gains 0.1,0,0 --period 20 --ref 80@1000 --connect 127.0.0.1:9 --token-file tok)
expect_fail 2 "speed is refused with --stim" -- "$FES" "${R[@]}" --stim sm2:/dev/null --speed 2
expect_fail 2 "not sm2:PATH" -- "$FES" "${R[@]}" --stim /dev/ttyUSB0
expect_fail 2 "not a stimulator protocol" -- "$FES" "${R[@]}" --stim sm3:/dev/ttyUSB0
expect_fail 2 "channel 1-8" -- "$FES" "${R[@]}" --stim sm2:/dev/null --channel 9
expect_fail 2 "above the stimulator's 130 mA" -- "$FES" "${R[@]}" --stim sm4:/dev/null --i-max 150 --alpha-max 3
expect_fail 2 "pulse-width: 10 is not a whole number of us in 20-500 \(the stimulator.s range\)" -- "$FES" "${R[@]}" --stim sm2:/dev/null --pulse-width 10
expect_fail 2 "pulse-width" -- "$FES" "${R[@]}" --pulse-width 250.5
P=(plant --model paper --listen 127.0.0.1:0 --token-file tok)
expect_fail 2 "needs --stim-link" -- "$FES" "${P[@]}" --stim-device sm2
expect_fail 2 "needs --stim-device" -- "$FES" "${P[@]}" --stim-link x
expect_fail 2 "not a fault of sm4" -- "$FES" "${P[@]}" --stim-device sm4 --stim-link x --stim-fault module@10
expect_fail 2 "not KIND@MS" -- "$FES" "${P[@]}" --stim-device sm2 --stim-link x --stim-fault electrode
expect_fail 2 "speed is refused" -- "$FES" "${P[@]}" --stim-device sm2 --stim-link x --speed 2
"$FES" run --help | grep -q "(default 500 us)" || fail "fes run --help lacks '(default 500 us)'"
finish
