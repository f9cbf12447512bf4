# Who may talk to a plant or a controller: a connection with a wrong token
# (or role, or version, or no hello) is refused, told why, and changes
# nothing: the plant stays at rest and waits, nothing is stimulated, and the
# session that follows is exactly the one that would have run anyway. A
# second controller (or plant) during a session is refused as busy. Token
# files must be the user's own and closed to group and others.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
make_token tok
TOKEN=$(cat tok)
fast=(--speed 4)
run_cmd=("$FES" run --model paper --gains $G --period 20 --ref 80@1000 --token-file tok "${fast[@]}" "${wd[@]}")

# intrude ADDR FIRST_LINES EXPECTED_REPLY: connect, send lines, expect one
# reply line and then the end of the connection.
intrude() {
  local l
  peer_open "$1" || { fail "intruder cannot connect to $1"; return; }
  printf "$2" >&3
  peer_read l 8 || l="(nothing)"
  [[ $l == "$3" ]] || fail "intruder sending '$2': got '$l', expected '$3'"
  peer_read l 8 && fail "intruder: the connection stayed open ('$l')"
  peer_close
}

# --- a plant refuses intruders and stays as it was ---
start_plant plant --model paper --token-file tok "${fast[@]}" --rate 250 -o trace.csv --pulses pp.csv --json plant.json
intrude "$ADDR" 'hello 1 controller wrong-token-0042\nconfig 20 130 - 4\nstart\npulse 0 0 130 - 1\n' \
  "error refused wrong token"
intrude "$ADDR" "hello 1 controller -\\nstart\\n" "error refused wrong token"
intrude "$ADDR" "hello 1 plant $TOKEN\\n" "error refused expected a controller"
intrude "$ADDR" "hello 2 controller $TOKEN\\n" "error refused unsupported protocol version 2 (this side speaks 1)"
intrude "$ADDR" 'GET / HTTP/1.1\r\nHost: x\r\n\r\n' "error refused malformed hello: unknown message 'GET'"
intrude "$ADDR" "pulse 0 0 130 - 1\\n" "error refused the first line must be hello"
kill -0 "$plant_pid" 2>/dev/null || fail "the plant died of intruders"
[[ $(grep -c 'refused a connection from 127.0.0.1:[0-9]*: ' plant.err) -eq 6 ]] || fail "plant.err: $(cat plant.err)"
[[ -e trace.csv || -e pp.csv ]] && fail "the plant wrote outputs before any session"

# the real controller; during its session, another one (with the right token)
start_bg run "${run_cmd[@]}" --connect "$ADDR" -o run.csv --json run.json
wait_grep "$SCRATCH/plant.err" "controller connected"
intrude "$ADDR" "hello 1 controller $TOKEN\\n" "error busy a session is running"
wait_pid "$run_pid" 10
[[ $rc -eq 0 ]] || fail "run beside intruders: exit $rc: $(cat run.err)"
wait_pid "$plant_pid" 10
[[ $rc -eq 0 ]] || fail "plant: exit $rc: $(cat plant.err)"
[[ $(json_top plant.json refused) == 7 ]] || fail "plant refused $(json_top plant.json refused)"
# nothing but the controller's commands reached the muscle, from rest
[[ $(sed -n 2p trace.csv) == "0,0,0,0,1" ]] || fail "the plant did not start at rest: $(sed -n 2p trace.csv)"
paste -d, <(tail -n +2 run.csv | cut -d, -f1,2,6) <(tail -n +2 pp.csv | cut -d, -f1,2,4) |
  awk -F, '$1 != $4 || $2 != $5 || $3 != $6 {bad = 1} END {exit bad || NR != 50}' ||
  fail "the plant's commands are not the run's 50"
check_physics trace.csv pp.csv paper
check_samples run.csv trace.csv

# --- a controller refuses intruding plants ---
start_run_listening run "${run_cmd[@]:2}" -o run.csv --json run.json
intrude "$ADDR" 'hello 1 plant wrong-token-0042\nready 1000 130\n' "error refused wrong token"
intrude "$ADDR" "hello 1 controller $TOKEN\\n" "error refused expected a plant"
# a fes plant with the wrong token gives up: exit 2, and the run waits on
make_token bad wrong-token-0042
"$FES" plant --model paper --connect "$ADDR" --token-file bad "${fast[@]}" 2>bad.err
rc=$?
[[ $rc -eq 2 ]] || fail "plant with a wrong token: exit $rc: $(cat bad.err)"
grep -q "did not open: refused wrong token" bad.err || fail "plant with a wrong token: $(cat bad.err)"
start_bg plant "$FES" plant --model paper --connect "$ADDR" --token-file tok "${fast[@]}" --rate 250
wait_grep "$SCRATCH/run.err" "plant connected"
intrude "$ADDR" "hello 1 plant $TOKEN\\n" "error busy a session is running"
wait_pid "$run_pid" 10
[[ $rc -eq 0 ]] || fail "listening run: exit $rc: $(cat run.err)"
wait_pid "$plant_pid" 10
[[ $rc -eq 0 ]] || fail "connecting plant: exit $rc: $(cat plant.err)"
[[ $(json_top run.json refused) == 4 ]] || fail "run refused $(json_top run.json refused)"
[[ $(awk -F, 'NR > 1 && $16 == "pulse"' run.csv | wc -l) -eq 50 ]] || fail "listening run: not 50 pulses"

# --- token files ---
plant_args=(plant --model paper --listen 127.0.0.1:0)
for mode in 644 640 604 660 606; do
  make_token t$mode && chmod $mode t$mode
  expect_fail 2 "'t$mode' is open to group or others \\(mode 0$mode\\): chmod 600 it" -- "$FES" "${plant_args[@]}" --token-file t$mode
done
chmod 400 t644
expect_ok "$FES" plant --help    # (a read-only own file is fine: checked below by a session)
expect_fail 2 "cannot open 'nope': No such file" -- "$FES" "${plant_args[@]}" --token-file nope
ln -sf tok tlink
expect_fail 2 "cannot open 'tlink'" -- "$FES" "${plant_args[@]}" --token-file tlink
mkdir -p tdir && chmod 700 tdir
expect_fail 2 "cannot read 'tdir'|'tdir' is not a regular file" -- "$FES" "${plant_args[@]}" --token-file tdir
printf 'short\n' >tshort && chmod 600 tshort
expect_fail 2 "must hold one token of 8 to 128 characters" -- "$FES" "${plant_args[@]}" --token-file tshort
printf 'line-one-token\nline-two-token\n' >ttwo && chmod 600 ttwo
expect_fail 2 "must hold one token" -- "$FES" "${plant_args[@]}" --token-file ttwo
printf 'has space token\n' >tsp && chmod 600 tsp
expect_fail 2 "must hold one token" -- "$FES" "${plant_args[@]}" --token-file tsp
expect_fail 2 "--token: it must have 8 to 128 characters" -- "$FES" "${plant_args[@]}" --token 'bad token!'
expect_fail 2 "give --token or --token-file, not both" -- "$FES" "${plant_args[@]}" --token abcdefgh12 --token-file tok
expect_fail 2 "a socket needs a session token" -- "$FES" "${plant_args[@]}"
expect_fail 2 "a socket needs a session token" -- "$FES" run --model paper --gains $G --period 20 --ref 80@100 --connect 127.0.0.1:9
# a CRLF token file and a read-only one work: a whole session with each
printf '%s\r\n' "$TOKEN" >tcrlf && chmod 400 tcrlf
start_plant plant --model paper --token-file tcrlf "${fast[@]}" --rate 250
"${run_cmd[@]}" --connect "$ADDR" -o run.csv 2>run.err || fail "a CRLF token file: $(cat run.err)"
wait_pid "$plant_pid" 10

check_no_strays
finish
