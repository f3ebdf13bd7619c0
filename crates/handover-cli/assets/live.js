// The live page of `handover live`: you are the receiver. The scene is drawn by HandoverScene
// (report.js); the simulation runs on the server, paced at the chosen fraction of real time, and
// streams its states here over a WebSocket (the protocol: docs/live.md). Your hand's load and
// grip go back as `command` messages, at most 30 a second.
(function () {
  'use strict';
  function $(id) { return document.getElementById(id); }

  var ws = null, scene = null, setup = null, paused = false, finished = false;
  var limits = { max_load: 0.25, max_grip_force: 10 };
  var hand = { load: 0, grip: 0.5 }, sent = { load: null, grip: null };
  var history = [], states = 0, firstTime = null;
  var COMMAND_INTERVAL_MS = 34;

  function status(text, state) {
    $('status').textContent = text;
    $('status').setAttribute('data-state', state || 'ok');
  }

  function log(text) {
    var li = document.createElement('li');
    li.textContent = text;
    $('log').appendChild(li);
    $('log').scrollTop = $('log').scrollHeight;
  }

  function send(message) {
    if (ws && ws.readyState === 1) ws.send(JSON.stringify(message));
  }

  function settings() {
    return {
      type: 'start',
      preset: $('preset').value || undefined,
      giver: $('giver').value,
      friction: $('friction').value,
      mu: parseFloat($('mu').value),
      speed: parseFloat($('speed').value),
    };
  }

  function start() { send(settings()); }

  function fmt(v, digits, unit) {
    return (v === null || v === undefined) ? '\u2014' : Number(v).toFixed(digits) + ' ' + unit;
  }

  function showHand() {
    $('load-bar').style.height = (100 * hand.load / limits.max_load).toFixed(1) + '%';
    $('grip-bar').style.height = (100 * hand.grip / limits.max_grip_force).toFixed(1) + '%';
  }

  function setHand(load, grip) {
    hand.load = Math.min(limits.max_load, Math.max(0, load));
    hand.grip = Math.min(limits.max_grip_force, Math.max(0, grip));
    showHand();
  }

  // Commands go out at most every COMMAND_INTERVAL_MS, and only when they changed.
  setInterval(function () {
    if (!setup) return;
    if (hand.load !== sent.load || hand.grip !== sent.grip) {
      send({ type: 'command', load: hand.load, grip_force: hand.grip });
      sent.load = hand.load;
      sent.grip = hand.grip;
    }
  }, COMMAND_INTERVAL_MS);

  // The load estimates over time: the giver's m-hat, its load term, and your load.
  function plot() {
    var c = $('plot'), ctx = c.getContext('2d'), W = c.width, H = c.height;
    ctx.clearRect(0, 0, W, H);
    if (!setup) return;
    var t0 = setup.timeline.receiver_contact - 0.5, t1 = setup.timeline.end;
    var top = Math.max(0.12, setup.geometry.object_mass * 1.5);
    function X(t) { return 36 + (W - 44) * (t - t0) / (t1 - t0); }
    function Y(m) { return H - 18 - (H - 28) * m / top; }
    ctx.strokeStyle = '#ccc'; ctx.fillStyle = '#666'; ctx.font = '11px sans-serif';
    ctx.beginPath(); ctx.moveTo(X(t0), Y(0)); ctx.lineTo(X(t1), Y(0)); ctx.stroke();
    ctx.setLineDash([4, 3]);
    ctx.beginPath(); ctx.moveTo(X(t0), Y(setup.geometry.object_mass)); ctx.lineTo(X(t1), Y(setup.geometry.object_mass)); ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillText('m_o', 4, Y(setup.geometry.object_mass) + 4);
    ctx.fillText('0 kg', 4, Y(0) + 4);
    ctx.fillText(t0.toFixed(1) + ' s', X(t0), H - 4);
    ctx.fillText(t1.toFixed(1) + ' s', X(t1) - 30, H - 4);
    var series = [[1, '#1f77b4', 'giver m\u0302'], [2, '#7fb3d9', 'giver m'], [3, '#d62728', 'your m']];
    series.forEach(function (s, k) {
      ctx.strokeStyle = s[1]; ctx.lineWidth = 1.5; ctx.beginPath();
      var drawing = false;
      history.forEach(function (h) {
        var v = h[s[0]];
        if (v === null || h[0] < t0) { drawing = false; return; }
        if (drawing) ctx.lineTo(X(h[0]), Y(v)); else ctx.moveTo(X(h[0]), Y(v));
        drawing = true;
      });
      ctx.stroke();
      ctx.fillStyle = s[1];
      ctx.fillText(s[2], W - 70, 14 + 13 * k);
    });
  }

  var handlers = {
    hello: function (m) {
      var first = !setup;
      limits = m.limits;
      var select = $('preset');
      select.innerHTML = '';
      m.presets.forEach(function (p) {
        var o = document.createElement('option');
        o.value = p.name; o.textContent = p.name; o.title = p.description;
        if (p.name === m.default_preset) o.selected = true;
        select.appendChild(o);
      });
      status('connected', 'ok');
      if (first) send({ type: 'start', preset: m.default_preset });
    },
    scene: function (m) {
      setup = m;
      history = []; states = 0; firstTime = null; finished = false; paused = false;
      $('pause').textContent = 'pause';
      $('preset').value = m.settings.preset;
      $('giver').value = m.settings.giver;
      $('friction').value = m.settings.friction;
      $('mu').value = m.settings.mu;
      var svg = $('scene');
      scene = new window.HandoverScene(svg, m.geometry, { bounds: m.bounds });
      scene.draw(m.frame);
      setHand(0, m.initial_grip);
      sent.load = hand.load; sent.grip = hand.grip;
      $('pace').textContent = m.settings.speed + '\u00d7 real time';
      $('outcome').textContent = 'the giver holds the object; your hand reaches it at t_0 = ' + m.timeline.receiver_contact + ' s';
      $('outcome').setAttribute('data-outcome', '');
      $('log').innerHTML = '';
      log(m.settings.preset + ', ' + m.settings.giver + ' giver, ' + m.settings.friction + ' friction');
      plot();
    },
    state: function (m) {
      if (!scene) return;
      scene.draw(m.frame);
      states += 1;
      if (firstTime === null) firstTime = m.t;
      svg().setAttribute('data-states', states);
      svg().setAttribute('data-first-t', firstTime.toFixed(6));
      $('sim-time').textContent = 't = ' + m.t.toFixed(3) + ' s';
      $('giver-load').textContent = fmt(m.giver.load, 4, 'kg');
      $('giver-grip').textContent = fmt(m.giver.grip_force, 3, 'N');
      $('giver-phase').textContent = m.frame.phases.giver;
      $('giver-estimate').textContent = fmt(m.giver.mass_estimate, 4, 'kg');
      $('receiver-load').textContent = fmt(m.receiver.load, 4, 'kg');
      $('receiver-grip').textContent = fmt(m.receiver.grip_force, 3, 'N');
      $('receiver-phase').textContent = m.frame.phases.receiver;
      history.push([m.t, m.giver.mass_estimate, m.giver.load, m.receiver.load]);
      if (states % 3 === 0) plot();
    },
    event: function (m) { log('t = ' + m.t.toFixed(4) + ' s: ' + m.detail); },
    outcome: function (m) {
      finished = true;
      var words = { handed_over: 'handed over: you have the object', giver_kept: 'kept: the giver still holds the object', dropped: 'dropped', unsettled: 'unsettled: the giver let go, but the object is not held at rest' };
      var text = m.outcome ? (words[m.outcome] || m.outcome) : 'failed: ' + m.error;
      if (m.giver_release_time !== null) text += ' (giver released at ' + m.giver_release_time.toFixed(3) + ' s)';
      $('outcome').textContent = text;
      $('outcome').setAttribute('data-outcome', m.outcome || 'failed');
      log('outcome at t = ' + m.t.toFixed(3) + ' s: ' + (m.outcome || m.error));
      plot();
    },
    paused: function (m) {
      paused = m.paused;
      $('pause').textContent = paused ? 'resume' : 'pause';
    },
    recording: function (m) {
      download(m.file, m.csv, 'text/csv');
      download(m.scenario_file, m.scenario, 'application/toml');
      log('saved ' + m.file + ' (' + m.rows + ' rows) and ' + m.scenario_file);
    },
    error: function (m) { log('error: ' + m.message); status('connected; the last message was refused: ' + m.message, 'error'); },
  };

  function svg() { return $('scene'); }

  function download(name, text, type) {
    var a = document.createElement('a');
    a.href = URL.createObjectURL(new Blob([text], { type: type }));
    a.download = name;
    document.body.appendChild(a);
    a.click();
    a.remove();
  }

  function connect() {
    var scheme = location.protocol === 'https:' ? 'wss://' : 'ws://';
    ws = new WebSocket(scheme + location.host + '/ws');
    ws.onmessage = function (ev) {
      var m;
      try { m = JSON.parse(ev.data); } catch (e) { return; }
      if (handlers[m.type]) handlers[m.type](m);
    };
    ws.onclose = function () { status('disconnected (reload the page to reconnect)', 'closed'); };
  }

  // Your hand: a vertical drag changes the load from where it was when you pressed.
  var pad = $('hand-pad'), drag = null;
  pad.addEventListener('pointerdown', function (e) {
    drag = { y: e.clientY, load: hand.load };
    pad.setPointerCapture(e.pointerId);
    pad.focus();
  });
  pad.addEventListener('pointermove', function (e) {
    if (!drag) return;
    var span = pad.clientHeight || 400;
    setHand(drag.load + (drag.y - e.clientY) / span * limits.max_load, hand.grip);
  });
  function endDrag() { drag = null; }
  pad.addEventListener('pointerup', endDrag);
  pad.addEventListener('pointercancel', endDrag);
  pad.addEventListener('wheel', function (e) {
    e.preventDefault();
    setHand(hand.load, hand.grip + (e.deltaY < 0 ? 0.1 : -0.1));
  }, { passive: false });
  document.addEventListener('keydown', function (e) {
    if (e.target && (e.target.tagName === 'INPUT' || e.target.tagName === 'SELECT')) return;
    var step = e.shiftKey ? 0.02 : 0.005;
    switch (e.key) {
      case 'ArrowUp': setHand(hand.load + step, hand.grip); break;
      case 'ArrowDown': setHand(hand.load - step, hand.grip); break;
      case 'ArrowRight': case '+': setHand(hand.load, hand.grip + 0.25); break;
      case 'ArrowLeft': case '-': setHand(hand.load, hand.grip - 0.25); break;
      case ' ': togglePause(); break;
      case 'r': case 'R': start(); break;
      case 'c': case 'C': send({ type: 'skip' }); break;
      default: return;
    }
    e.preventDefault();
  });

  function togglePause() { if (!finished) send({ type: paused ? 'resume' : 'pause' }); }
  $('restart').addEventListener('click', start);
  $('pause').addEventListener('click', togglePause);
  $('skip').addEventListener('click', function () { send({ type: 'skip' }); });
  $('save').addEventListener('click', function () { send({ type: 'save' }); });
  // A new preset comes with its own giver and friction; the other choices apply to it.
  $('preset').addEventListener('change', function () {
    send({ type: 'start', preset: $('preset').value, speed: parseFloat($('speed').value) });
  });
  ['giver', 'friction', 'mu', 'speed'].forEach(function (id) { $(id).addEventListener('change', start); });

  connect();
})();
