# fes run --view in a real browser: headless Chromium driven by Debian's
# python3-selenium against fes run and fes plant in real time. The page
# loads with no request to another host (every resource same-origin, seen
# both by the browser's network log and its resource timing), the state
# becomes `running` and the pulse count grows by about one per period, the
# chart draws (its canvas is not blank), the screenshot is not blank (it is
# kept as $SCRATCH/view.png; VIEW_SCREENSHOT=FILE copies it there, as
# docs/figures/view.png was made); Stop ends the session as SIGINT does:
# exit 130 within 2 s, the zero-current command last, the page `stopped`.
# Where Chromium or Selenium cannot start, the test says so and is skipped
# (exit 77, ctest's SKIP_RETURN_CODE): it never passes without a browser.
source "$(dirname "$0")/lib.bash"
source "$(dirname "$0")/realtime.bash"
py=/usr/bin/python3
skip() { echo "SKIP: $*" >&2; cleanup_procs; exit 77; }
[[ -x $py ]] && $py -c 'import selenium' 2>/dev/null || skip "python3-selenium is missing (scripts/deps.sh installs it)"
command -v chromium >/dev/null && command -v chromedriver >/dev/null ||
  skip "chromium or chromium-driver is missing (scripts/deps.sh installs them)"
# A browser's pace against a loop under valgrind (20-50 times slower) tests
# neither: the plain and sanitizer passes run this test.
timing_checked || skip "under valgrind the loop cannot keep its deadlines (the plain and sanitizer passes run this test)"
make_token tok

cat >browser.py <<'EOF'
import json, os, sys, time
from selenium import webdriver
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By

o = Options()
for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
          "--no-first-run", "--disable-extensions", "--disable-background-networking",
          "--disable-component-update", "--disable-sync", "--window-size=1280,900",
          "--user-data-dir=" + os.path.abspath("chrome-profile")):
    o.add_argument(a)
o.binary_location = "/usr/bin/chromium"
o.set_capability("goog:loggingPrefs", {"performance": "ALL"})
try:
    d = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=o)
except Exception as e:  # no display, a sandbox, a broken install: say so, skip
    print("SKIP: Chromium did not start: %s" % str(e).splitlines()[0], file=sys.stderr)
    sys.exit(77)
fails = []
def check(ok, what):
    if not ok:
        fails.append(what)
        print("FAIL: " + what, file=sys.stderr)
try:
    # The browser starts before the session (its start-up takes the CPU a
    # real-time loop on two cores needs): then the session, then the page.
    d.get("about:blank")
    open("browser.ready", "w").write("1\n")
    t0 = time.time()
    while not (os.path.exists("vf") and os.path.getsize("vf") > 0) and time.time() - t0 < 30:
        time.sleep(0.05)
    url = open("vf").read().strip()
    origin = url.split("/?")[0]
    d.set_page_load_timeout(20)
    d.get(url)
    ds = lambda k: d.execute_script("return document.body.dataset[arguments[0]]", k)
    t0 = time.time()
    while ds("state") != "running" and time.time() - t0 < 15:
        time.sleep(0.05)
    check(ds("state") == "running", "state %r, not running" % ds("state"))
    time.sleep(0.5)
    p1, a = int(ds("pulses")), time.time()
    time.sleep(2.0)
    p2, b = int(ds("pulses")), time.time()
    rate = (p2 - p1) / ((b - a) / 0.020)
    print("pulses %d -> %d in %.2f s: %.2f per period" % (p1, p2, b - a, rate))
    check(0.75 < rate < 1.25, "pulse count grew %.2f per period" % rate)
    # the chart drew: uPlot's canvases hold more than one colour
    colours = d.execute_script("""
        var n = 0;
        document.querySelectorAll('canvas').forEach(function (c) {
          var x = c.getContext('2d').getImageData(0, 0, c.width, c.height).data, seen = {};
          for (var i = 0; i < x.length; i += 4 * 7) seen[x[i] + ',' + x[i+1] + ',' + x[i+2] + ',' + x[i+3]] = 1;
          n += Object.keys(seen).length;
        });
        return n;""")
    check(colours > 10, "the chart's canvases are blank (%d colours)" % colours)
    check(d.find_element(By.ID, "nochart").get_attribute("hidden") is not None, "the page says the chart is unavailable")
    shot = "view.png"
    d.save_screenshot(shot)
    from PIL import Image
    im = Image.open(shot).convert("RGB")
    extrema = im.getextrema()
    ncol = len(im.getcolors(1 << 20) or [])
    print("screenshot %dx%d, %d colours" % (im.size[0], im.size[1], ncol))
    check(ncol > 50, "the screenshot is blank (%d colours)" % ncol)
    # every resource same-origin: resource timing, then the network log
    names = d.execute_script("return performance.getEntriesByType('resource').map(function (e) { return e.name; })")
    names.append(d.current_url)
    urls = []
    for entry in d.get_log("performance"):  # since the start: about:blank, then the page
        m = json.loads(entry["message"])["message"]
        if m.get("method") == "Network.requestWillBeSent":
            urls.append(m["params"]["request"]["url"])
    # (chrome:// and the like are the browser's own pages, not the network)
    net = [u for u in names + urls if u.split(":")[0] in ("http", "https", "ws", "wss", "ftp")]
    bad = [u for u in net if not u.startswith(origin + "/")]
    print("%d requests, all to %s" % (len(set(net)), origin))
    check(len(set(net)) >= 5 and not bad, "requests to another host: %s" % bad)
    check(all("token=" in u for u in net if u.startswith(origin)), "a request without the token: %s" % net)
    # Stop
    # (the time of the click in the page: WebDriver's click itself may
    # return seconds later on a loaded machine)
    d.execute_script("document.getElementById('stop').addEventListener('click', function () { window.clickedAt = Date.now(); });")
    d.find_element(By.ID, "stop").click()
    t0 = time.time()
    open("stop_at", "w").write("%.6f\n" % (d.execute_script("return window.clickedAt") / 1e3))
    while ds("state") != "stopped" and time.time() - t0 < 10:
        time.sleep(0.02)
    print("page stopped %.0f ms after the click" % ((time.time() - t0) * 1e3))
    check(ds("state") == "stopped", "after Stop the page shows %r" % ds("state"))
    check("signal" in d.find_element(By.ID, "reason").text, "the reason: %r" % d.find_element(By.ID, "reason").text)
    d.save_screenshot("view_stopped.png")
finally:
    d.quit()
sys.exit(1 if fails else 0)
EOF
$py browser.py &
browser=$!
pids+=("$browser")
for _ in $(seq 600); do [[ -s browser.ready ]] || ! kill -0 $browser 2>/dev/null && break; sleep 0.05; done
if [[ -s browser.ready ]]; then
  sleep 1 # the browser's start-up settles
  start_plant plant --model paper --token-file tok --pulses pp.csv
  start_bg run "$FES" run --model paper --gains $G --period 20 --ref 80@2000,130@2000,180@56000 --token-file tok \
    "${wd[@]}" --connect "$ADDR" -o run.csv --json run.json --view 127.0.0.1:0 --view-file vf
  # when the session's process ends (a zombie, until this shell waits for it)
  (while [[ -e /proc/$run_pid && $(cut -d' ' -f3 /proc/$run_pid/stat 2>/dev/null) != Z ]]; do
     sleep 0.02; done; echo "$EPOCHREALTIME" >exit_at) &
  pids+=($!)
fi
wait "$browser"
prc=$?
[[ $prc -eq 77 ]] && skip "Chromium cannot start here (see above)"
[[ $prc -eq 0 ]] || fail "the browser's checks failed"
wait_pid "$run_pid" 5
[[ $rc -eq 130 ]] || fail "after Stop: exit $rc, expected 130: $(cat run.err)"
for _ in $(seq 100); do [[ -s exit_at ]] && break; sleep 0.05; done
if [[ -s stop_at && -s exit_at ]]; then
  awk -v a="$(cat stop_at)" -v b="$(cat exit_at)" 'BEGIN {printf "Stop clicked to exit: %.0f ms\n", (b - a) * 1e3; exit !(b - a < 2)}' ||
    fail "the session ended more than 2 s after Stop"
else
  fail "no time of the Stop or of the exit"
fi
tail -1 run.csv | awk -F, '{exit !($16 == "zero" && $6 == 0)}' || fail "the log's last row is not the zero command: $(tail -1 run.csv)"
wait_pid "$plant_pid" 5
tail -1 pp.csv | awk -F, '{exit !($9 == "zero" && $4 == 0)}' || fail "the plant's last command: $(tail -1 pp.csv)"
[[ -n ${VIEW_SCREENSHOT:-} && -s view.png ]] && cp view.png "$VIEW_SCREENSHOT"
check_no_strays
finish
