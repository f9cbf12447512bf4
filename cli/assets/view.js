/* view.js - the live view's page: the session's events (Server-Sent
 * Events from /events) drawn with uPlot, its settings from /state, and the
 * Stop button (POST /stop). Every request carries the page's token. For
 * automated checks document.body.dataset.pulses is the number of pulses
 * shown and document.body.dataset.state the session's state.
 * SPDX-License-Identifier: MIT */
(function () {
  'use strict';
  var token = new URLSearchParams(location.search).get('token') || '';
  var q = '?token=' + encodeURIComponent(token);
  var body = document.body;
  var FINAL = { done: 1, stopped: 1, fault: 1 };
  var $ = function (id) { return document.getElementById(id); };
  var t = [], force = [], ref = [], tk = [], cur = [], wid = [];
  var pulses = 0, late = 0, endMs = NaN, lastT = 0, dirty = false;
  var fplot = null, cplot = null;

  function num(v, d, unit) { return (typeof v === 'number' && isFinite(v)) ? v.toFixed(d) + ' ' + unit : '–'; }

  function setState(s, reason) {
    body.dataset.state = s;
    var el = $('state');
    el.textContent = s;
    el.className = 'state ' + s;
    if (reason) $('reason').textContent = reason;
    if (FINAL[s]) { $('stop').disabled = true; $('conn').textContent = 'session over'; }
  }

  function charts() {
    if (typeof uPlot === 'undefined') { $('nochart').hidden = false; return; }
    var w = Math.max(480, Math.min(1400, document.documentElement.clientWidth - 60));
    fplot = new uPlot({
      title: 'Force and reference', width: w, height: 320,
      scales: { x: { time: false } },
      axes: [{ label: 'time [s]' }, { label: 'force [N]' }],
      series: [{ label: 't [s]' },
               { label: 'force [N]', stroke: '#1f77b4', width: 2, spanGaps: false },
               { label: 'reference [N]', stroke: '#d62728', width: 1.5, dash: [6, 4] }]
    }, [t, force, ref], $('force-chart'));
    cplot = new uPlot({
      title: 'Current and width of each pulse', width: w, height: 220,
      scales: { x: { time: false }, mA: {}, us: {} },
      axes: [{ label: 'time [s]' }, { scale: 'mA', label: 'current [mA]' },
             { scale: 'us', side: 1, label: 'width [µs]', grid: { show: false } }],
      series: [{ label: 't [s]' },
               { label: 'current [mA]', scale: 'mA', stroke: '#2ca02c', width: 1.5,
                 points: { show: true, size: 4 } },
               { label: 'width [µs]', scale: 'us', stroke: '#9467bd', width: 1 }]
    }, [tk, cur, wid], $('current-chart'));
  }

  function render() {
    if (dirty) {
      dirty = false;
      if (fplot) fplot.setData([t, force, ref]);
      if (cplot) cplot.setData([tk, cur, wid]);
      body.dataset.pulses = String(pulses);
      $('pulses').textContent = pulses;
      $('late').textContent = late;
      $('elapsed').textContent = num(lastT / 1000, 1, 's');
      $('remaining').textContent = isFinite(endMs) ? num(Math.max(0, endMs - lastT) / 1000, 1, 's') : '–';
    }
  }

  function onEvent(o) {
    if (typeof o.state === 'string') { setState(o.state, o.reason); return; }
    var ts = o.t_ms / 1000;
    if (o.event === 'pulse') {
      pulses++;
      if (o.late) late++;
      t.push(ts); force.push(o.force_n); ref.push(typeof o.ref_n === 'number' ? o.ref_n : null);
      $('force').textContent = num(o.force_n, 1, 'N');
      $('ref').textContent = num(o.ref_n, 1, 'N');
      $('sensor').textContent = typeof o.age_ms === 'number' ? 'sample ' + o.age_ms.toFixed(1) + ' ms old' : '–';
    }
    tk.push(ts); cur.push(o.current_ma); wid.push(typeof o.width_us === 'number' ? o.width_us : null);
    $('current').textContent = num(o.current_ma, 1, 'mA');
    $('width').textContent = num(o.width_us, 0, 'µs');
    lastT = o.t_ms;
    dirty = true;
  }

  function settings() {
    fetch('/state' + q, { cache: 'no-store' }).then(function (r) { return r.json(); }).then(function (s) {
      var st = s.settings || {};
      endMs = st.end_ms;
      $('title').textContent = 'fes ' + s.command + ': live view';
      $('device').textContent = st.stimulator || 'none (pulses go to the plant)';
      if (st.force_from && !pulses) $('sensor').textContent = 'from ' + st.force_from;
      dirty = true;
    }).catch(function () {});
  }

  $('stop').addEventListener('click', function () {
    var b = $('stop');
    b.disabled = true;
    fetch('/stop' + q, { method: 'POST' }).then(function (r) {
      if (FINAL[body.dataset.state]) return; /* the final state came first */
      $('reason').textContent = r.ok ? 'stopping: zero current, then stop' : 'the stop was refused (HTTP ' + r.status + ')';
      if (!r.ok) b.disabled = false;
    }).catch(function () { if (FINAL[body.dataset.state]) return; $('reason').textContent = 'the stop did not reach fes: press Ctrl-C'; b.disabled = false; });
  });

  charts();
  settings();
  var es = new EventSource('/events' + q);
  es.onopen = function () { if (!FINAL[body.dataset.state]) $('conn').textContent = 'live'; };
  es.onmessage = function (m) {
    var o;
    try { o = JSON.parse(m.data); } catch (e) { return; }
    onEvent(o);
    if (FINAL[body.dataset.state]) { es.close(); render(); }
  };
  es.onerror = function () { if (!FINAL[body.dataset.state]) $('conn').textContent = 'connection lost: retrying'; };
  setInterval(render, 100);
}());
