# fes record --view (docs/view.md, docs/rig.md) on the simulated rig, driven
# with curl: the URL and token in --view-file (mode 600) and on stderr; 403
# without the token; /events streams one JSON object per pulse delivered
# (on one time base for the session, the currents as recorded) and the
# states running, resting, running, then done; --plot draws the session. A
# POST /stop ends the recording as SIGINT does: exit 130, the stimulator's
# zero-current command last, the partial recording kept.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
source "$(dirname "$0")/record.bash"
command -v curl >/dev/null || { echo "SKIP: curl is missing (scripts/deps.sh installs it)"; exit 77; }
py=/usr/bin/python3
[[ -x $py ]] || py=python3

# start_rec NAME [record options...]: the plant and fes record --view in
# the background; sets base and token from NAME.vf.
start_rec() {
  local name=$1; shift
  start_bg "${name}_plant" "$FES" plant --model paper --stim-device sm2 \
    --stim-link "$SCRATCH/$name.stim" --sensor-link "$SCRATCH/$name.load" --pulses "$SCRATCH/$name.pp.csv"
  wait_link "$SCRATCH/$name.stim"
  wait_link "$SCRATCH/$name.load"
  start_bg "$name" "$FES" record --out "$name" --stim "sm2:$SCRATCH/$name.stim" \
    --sensor "serial:$SCRATCH/$name.load" --view 127.0.0.1:0 --view-file "$name.vf" "$@"
  wait_file "$name.vf"
  local url
  url=$(cat "$name.vf")
  [[ $url =~ ^http://127\.0\.0\.1:([0-9]+)/\?token=([0-9a-f]{32})$ ]] || fail "$name --view-file: '$url'"
  base=http://127.0.0.1:${BASH_REMATCH[1]}
  token=${BASH_REMATCH[2]}
  [[ $(stat -c %a "$name.vf") == 600 ]] || fail "$name --view-file mode $(stat -c %a "$name.vf")"
  local i
  for ((i = 0; i < 50; i++)); do grep -qFx "view: $url" "$name.err" && break; sleep 0.02; done
  grep -qFx "view: $url" "$name.err" || fail "$name: stderr has no line 'view: $url': $(cat "$name.err")"
}
status() { local b=$1; shift; curl -s -o "$b" -w '%{http_code}' --max-time 3 "$@"; }

# --- a whole session: two trains, the stream to its end ---
start_rec v1 --train cft25:300 --train cft40:200 --pre 300 --post 200 --rest 300 --i-ident 40 \
  --plot v1.svg
for path in / /events /state /stop; do
  c=$(status body "$base$path")
  [[ $c == 403 && ! -s body ]] || fail "GET $path without the token: $c"
done
curl -sN --max-time 15 "$base/events?token=$token" >v1.sse &
sse=$!
wait_pid "$v1_pid" 15
[[ $rc -eq 0 ]] || fail "record --view: exit $rc: $(cat v1.err)"
wait "$sse"
wait_pid "$v1_plant_pid" 10
"$py" - v1.sse v1/rec01_pulses.csv v1/rec02_pulses.csv <<'PY' || fail "v1: the events: $(head -c 600 v1.sse)"
import csv, json, sys
ev = [json.loads(l[6:]) for l in open(sys.argv[1]) if l.startswith("data: ")]
pulses = [e for e in ev if e.get("event") == "pulse"]
states = [e["state"] for e in ev if "state" in e]
recs = [list(csv.DictReader(open(f))) for f in sys.argv[2:]]
want = sum(len(r) for r in recs)
assert len(pulses) == want > 10, (len(pulses), want)
assert [p["k"] for p in pulses] == list(range(want)), [p["k"] for p in pulses]
assert all(b["t_ms"] > a["t_ms"] for a, b in zip(pulses, pulses[1:])), "t_ms not on one time base"
# the second train starts after the first recording and the rest
n0 = len(recs[0])
assert pulses[n0]["t_ms"] - pulses[n0 - 1]["t_ms"] > 500, (pulses[n0 - 1], pulses[n0])
played = [float(p["current_ma"]) for r in recs for p in r]
assert [p["current_ma"] for p in pulses] == played, "currents not as recorded"
assert all("force_n" in p and "width_us" in p for p in pulses[1:]), pulses[1]
assert states == ["waiting", "running", "resting", "running", "done"], states
print("v1: %d pulse events, states %s" % (len(pulses), states))
PY
[[ -s v1.svg ]] && grep -q '<svg' v1.svg || fail "--plot v1.svg not drawn: $(cat v1.err)"

# --- Stop from the view: exit 130 as SIGINT, the zero command last, the partial kept ---
start_rec v2 --train cft25:5000 --pre 200
curl -sN --max-time 8 "$base/events?token=$token" >v2.sse &
sse=$!
sleep 1
c=$(status body -X POST "$base/stop?token=$token")
[[ $c == 202 ]] || fail "POST /stop: $c"
wait_pid "$v2_pid" 5
[[ $rc -eq 130 ]] || fail "after /stop: exit $rc, expected 130: $(cat v2.err)"
wait "$sse"
wait_pid "$v2_plant_pid" 10
# the device fired the recorded pulses and nothing after the stop
fired=$(awk -F, 'NR > 1 && $9 != "zero"' "$SCRATCH/v2.pp.csv" | wc -l)
kept=$(($(wc -l <v2/rec01_pulses.partial.csv) - 1))
((fired == kept && kept > 10 && kept < 100)) || fail "v2: the device fired $fired pulses, $kept recorded"
awk -F, 'NR > 1 && z { print "fired after the zero: " $0; bad = 1 } $9 == "zero" { z = 1 } END { exit bad }' \
  "$SCRATCH/v2.pp.csv" || fail "v2: a pulse after the zero-current command"
[[ -s v2/rec01_force.partial.csv && -s v2/rec01_pulses.partial.csv ]] || fail "v2: the partial recording is not kept"
grep -q '"incomplete"' v2/manifest.json || fail "v2: no incomplete entry: $(cat v2/manifest.json)"
"$py" - v2.sse <<'PY' || fail "v2: the final state: $(tail -c 400 v2.sse)"
import json, sys
ev = [json.loads(l[6:]) for l in open(sys.argv[1]) if l.startswith("data: ")]
st = [e for e in ev if "state" in e]
assert st[-1]["state"] == "stopped" and "Stop from the view" in st[-1]["reason"], st[-1]
PY
finish
