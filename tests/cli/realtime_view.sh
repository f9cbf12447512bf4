# fes run --view (docs/view.md), driven with curl against fes plant in real
# time: the URL and token on stderr and in --view-file (mode 600); 403 with
# an empty body without the token, with a wrong one, with a foreign Origin
# or Host, on every path; /events streams one JSON object per pulse (the
# run's own log, pulse for pulse) and the states; /state parses; a late
# client gets the history; POST /stop ends the session as SIGINT does:
# exit 130 within 2 s, the zero-current command last (in the run's log and
# the plant's), the final state `stopped` sent before the server closes;
# --plot draws the session; a non-loopback --view is refused.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
command -v curl >/dev/null || { echo "SKIP: curl is missing (scripts/deps.sh installs it)"; exit 77; }
py=/usr/bin/python3
[[ -x $py ]] || py=python3
make_token tok
run_cmd=("$FES" run --model paper --gains $G --period 20 --ref 80@30000,130@30000 --token-file tok "${wd[@]}")

# --- a non-loopback address is refused before anything starts ---
for a in 0.0.0.0:0 192.168.1.1:8080 '[::]:0' example.com:80; do
  expect_fail 2 "^fes run: --view: .*(not a loopback address|loopback ADDR)" -- \
    "${run_cmd[@]}" --connect 127.0.0.1:9 --view "$a" -o never.csv
done
no_file never.csv

# --- a session with the view ---
start_plant plant --model paper --token-file tok --pulses pp.csv
start_bg run "${run_cmd[@]}" --connect "$ADDR" -o run.csv --json run.json --view 127.0.0.1:0 \
  --view-file vf --plot run.svg
wait_file vf
url=$(cat vf)
[[ $url =~ ^http://127\.0\.0\.1:([0-9]+)/\?token=([0-9a-f]{32})$ ]] || fail "--view-file: '$url'"
port=${BASH_REMATCH[1]}
token=${BASH_REMATCH[2]}
[[ $(stat -c %a vf) == 600 ]] || fail "--view-file mode $(stat -c %a vf)"
grep -qFx "view: $url" run.err || fail "stderr has no line 'view: $url': $(cat run.err)"
base=http://127.0.0.1:$port

# status BODYFILE ARGS...: the HTTP status of one request
status() { local b=$1; shift; curl -s -o "$b" -w '%{http_code}' --max-time 3 "$@"; }
# every path without the token; the page and the stream with every bad form
qs=("" "?token=" "?token=${token%?}0" "?token=${token}0" "?token=$token&token=$token" "?x=$token")
for path in / /view.js /uplot.min.js /events /state /stop /nothing; do
  forms=("${qs[@]}")
  [[ $path == / || $path == /events ]] || forms=("")
  for q in "${forms[@]}"; do
    [[ $q == "?token=${token%?}0" && ${token: -1} == 0 ]] && q="?token=${token%?}1"
    c=$(status body "$base$path$q")
    [[ $c == 403 && ! -s body ]] || fail "GET $path$q: $c, body '$(head -c 80 body)'"
  done
  c=$(status body -H 'Origin: http://evil.example' "$base$path?token=$token")
  [[ $c == 403 && ! -s body ]] || fail "GET $path from a foreign Origin: $c"
  c=$(status body -H "Host: evil.example:$port" "$base$path?token=$token")
  [[ $c == 403 && ! -s body ]] || fail "GET $path with a foreign Host: $c"
done
c=$(status body -X POST -H 'Origin: http://evil.example' "$base/stop?token=$token")
[[ $c == 403 ]] || fail "POST /stop from a foreign Origin: $c"
c=$(status body -X POST "$base/stop")
[[ $c == 403 ]] || fail "POST /stop without the token: $c"
c=$(status body "$base/stop?token=$token")
[[ $c == 405 ]] || fail "GET /stop: $c (expected 405: a stop is a POST)"
c=$(status page.html "$base/?token=$token")
[[ $c == 200 ]] && grep -q 'id="stop"' page.html && grep -q "view.js?token=$token" page.html ||
  fail "the page: $c"
grep -Eq 'src="(https?:)?//' page.html && fail "the page loads from another host"
c=$(status uplot.js "$base/uplot.min.js?token=$token")
[[ $c == 200 && $(wc -c <uplot.js) -gt 10000 ]] || fail "uPlot: $c, $(wc -c <uplot.js) bytes"
c=$(status state.json "$base/state?token=$token")
[[ $c == 200 ]] || fail "/state: $c"
$py -c 'import json,sys; s=json.load(open(sys.argv[1])); assert s["settings"]["period_ms"] == 20 and s["state"] in ("waiting","running"), s' state.json ||
  fail "/state: $(cat state.json)"

# one stream from now on (it gets the history first), one opened later
curl -sN --max-time 8 "$base/events?token=$token" >early.sse &
early=$!
sleep 1.5
curl -sN --max-time 8 "$base/events?token=$token" >late.sse &
late=$!
sleep 0.5
t0=${EPOCHREALTIME/./}
c=$(status body -X POST -H "Origin: $base" "$base/stop?token=$token")
[[ $c == 202 ]] || fail "POST /stop: $c"
wait_pid "$run_pid" 5
t1=${EPOCHREALTIME/./}
[[ $rc -eq 130 ]] || fail "after /stop: exit $rc, expected 130: $(cat run.err)"
# (under valgrind the process runs 20-50 times slower: no timing there)
! timing_checked || (( (t1 - t0) / 1000 < 2000 )) || fail "exit $(( (t1 - t0) / 1000 )) ms after /stop"
echo "/stop to exit: $(( (t1 - t0) / 1000 )) ms"
grep -q "stop from the view" run.err || fail "no message of the stop: $(cat run.err)"
tail -1 run.csv | awk -F, '{exit !($16 == "zero" && $6 == 0)}' || fail "the log's last row is not the zero command: $(tail -1 run.csv)"
wait_pid "$plant_pid" 5
tail -1 pp.csv | awk -F, '{exit !($9 == "zero" && $4 == 0)}' || fail "the plant's last command: $(tail -1 pp.csv)"
wait "$early" "$late" 2>/dev/null
[[ $(json_top run.json late_pulses) =~ ^[0-9]+$ ]] || fail "run.json: late_pulses '$(json_top run.json late_pulses)'"
[[ -s run.svg && -s run.gp ]] || fail "--plot: no figure"

# The streams: every pulse of the log, once, in order, with its values;
# the states waiting, running, stopped, the last one stopped.
for f in early.sse late.sse; do
  $py - "$f" run.csv <<'EOF' || fail "$f: the stream is not the session"
import csv, json, sys
data = [l[6:] for l in open(sys.argv[1]) if l.startswith("data: ")]
ev = [json.loads(d) for d in data]
pulses = [e for e in ev if e.get("event") == "pulse"]
states = [e["state"] for e in ev if "state" in e]
rows = [r for r in csv.DictReader(open(sys.argv[2])) if r["event"] == "pulse"]
assert states == ["waiting", "running", "stopped"], states
assert ev[-1]["state"] == "stopped" and ev[-1]["reason"].startswith("signal"), ev[-1]
assert len(pulses) == len(rows) > 30, (len(pulses), len(rows))
for p, r in zip(pulses, rows):
    assert p["k"] == int(r["k"]) and p["t_ms"] == float(r["t_ms"]), (p, r)
    assert p["current_ma"] == float(r["current_ma"]) and p["force_n"] == float(r["force_n"]), (p, r)
    assert p["ref_n"] == float(r["error_n"]) + float(r["force_n"]) or abs(p["ref_n"] - float(r["error_n"]) - float(r["force_n"])) < 1e-9, (p, r)
    assert p["width_us"] == float(r["width_us"]) and set(p) >= {"k", "t_ms", "force_n", "ref_n", "current_ma", "width_us", "event"}
zero = [e for e in ev if e.get("event") == "zero"]
assert len(zero) == 1 and zero[0]["current_ma"] == 0, zero
print(f"{sys.argv[1]}: {len(pulses)} pulses, states {states}")
EOF
done
# the server is gone with the session
c=$(curl -s -o /dev/null -w '%{http_code}' --max-time 2 "$base/state?token=$token")
[[ $c == 000 ]] || fail "the view still answers after the session: $c"

check_no_strays
finish
