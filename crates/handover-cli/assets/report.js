// The hand-over report: the scene drawing (HandoverScene, self-contained and reusable by any
// page that has the geometry and frames) and the report page's behaviour (slider, playback,
// events, plots, summary). No network: everything the page needs is inline.
(function () {
  'use strict';

  // ======================================================================================
  // Scene: draws one frame of a hand-over into an <svg> element.
  //
  // geometry: { bases: [[x, y] x4] m, tip_radius m, vertices: [[x, y] ...] m (the object's
  //             outline in its body frame, counter-clockwise; without it the box of width m x
  //             height m), friction: 'ideal' | 'coulomb', mu, has_receiver }
  // frame:    { t s, object: [x m, y m, theta rad], chain: [[base, joint 2, joint 3, tip] x4]
  //             ([x, y] m each), f: [N x4], lambda: [N x4], modes: [0 rolling, 1 sliding+,
  //             2 sliding-, 3 separated] x4, phases: { giver, receiver } }
  // The drawn elements carry what they show: the root data-t [s], data-bounds [x_min y_min
  // x_max y_max, m] and data-px-per-metre (a point (x, y) is drawn at ((x - x_min) k,
  // (y_max - y) k)), #object data-x, data-y, data-theta [m, m, rad] (its points: the outline at
  // that pose), #tip-1..#tip-4 data-x, data-y [m].
  // ======================================================================================
  var MODE_NAMES = ['rolling', 'sliding+', 'sliding\u2212', 'separated'];
  var MODE_COLORS = ['#2ca02c', '#ff7f0e', '#9467bd', '#9a9a9a'];
  var HAND_COLORS = ['#1f77b4', '#1f77b4', '#d62728', '#d62728'];
  var HAND_FILLS = ['#d5e6f5', '#d5e6f5', '#f7d4d4', '#f7d4d4'];

  function HandoverScene(svg, geometry, options) {
    options = options || {};
    this.svg = svg;
    this.ns = svg.namespaceURI;
    this.g = geometry;
    this.pxPerMetre = options.pxPerMetre || 4000;
    this.forceScale = options.forceScale || 0.002; // m of arrow per N
    this.setBounds(options.bounds || [-0.06, -0.02, 0.08, 0.16]);
  }

  HandoverScene.prototype.el = function (tag, attrs, parent) {
    var e = document.createElementNS(this.ns, tag);
    for (var k in attrs) {
      if (Object.prototype.hasOwnProperty.call(attrs, k)) e.setAttribute(k, attrs[k]);
    }
    (parent || this.svg).appendChild(e);
    return e;
  };

  // bounds: [x_min, y_min, x_max, y_max] in m.
  HandoverScene.prototype.setBounds = function (b) {
    this.bounds = b;
    var k = this.pxPerMetre;
    this.svg.setAttribute('data-bounds', b.join(' '));
    this.svg.setAttribute('data-px-per-metre', String(k));
    this.svg.setAttribute('viewBox', '0 0 ' + ((b[2] - b[0]) * k).toFixed(1) + ' ' +
      ((b[3] - b[1]) * k).toFixed(1));
    this.build();
  };

  HandoverScene.prototype.X = function (x) { return (x - this.bounds[0]) * this.pxPerMetre; };
  HandoverScene.prototype.Y = function (y) { return (this.bounds[3] - y) * this.pxPerMetre; };
  HandoverScene.prototype.pt = function (p) {
    return this.X(p[0]).toFixed(2) + ',' + this.Y(p[1]).toFixed(2);
  };

  HandoverScene.prototype.build = function () {
    var svg = this.svg;
    while (svg.firstChild) svg.removeChild(svg.firstChild);
    var W = (this.bounds[2] - this.bounds[0]) * this.pxPerMetre;
    this.el('rect', { x: 0, y: 0, width: W, height: (this.bounds[3] - this.bounds[1]) * this.pxPerMetre, fill: '#ffffff' });
    this.gridLayer = this.el('g', { stroke: '#f0f0f0', 'stroke-width': 1 });
    // A 10 mm grid.
    var b = this.bounds;
    for (var gx = Math.ceil(b[0] * 100) / 100; gx <= b[2]; gx += 0.01) {
      this.el('line', { x1: this.X(gx), y1: 0, x2: this.X(gx), y2: this.Y(b[1]) }, this.gridLayer);
    }
    for (var gy = Math.ceil(b[1] * 100) / 100; gy <= b[3]; gy += 0.01) {
      this.el('line', { x1: 0, y1: this.Y(gy), x2: W, y2: this.Y(gy) }, this.gridLayer);
    }
    this.coneLayer = this.el('g', {});
    this.cones = [];
    for (var i = 0; i < 4; i++) {
      this.cones.push(this.el('polygon', { fill: '#ffbf00', 'fill-opacity': 0.18, stroke: '#d9a400', 'stroke-width': 0.8, 'stroke-dasharray': '3 2' }, this.coneLayer));
    }
    this.object = this.el('polygon', { id: 'object', fill: '#c9c9c9', 'fill-opacity': 0.85, stroke: '#444', 'stroke-width': 1.5 });
    this.objectAxis = this.el('line', { stroke: '#777', 'stroke-width': 1, 'stroke-dasharray': '4 3' });
    this.fingers = [];
    for (i = 0; i < 4; i++) {
      var grp = this.el('g', { id: 'finger-' + (i + 1) });
      var f = {
        base: this.el('rect', { width: 14, height: 8, fill: '#555' }, grp),
        links: this.el('polyline', { fill: 'none', stroke: HAND_COLORS[i], 'stroke-width': 5, 'stroke-linecap': 'round', 'stroke-linejoin': 'round' }, grp),
        joints: [0, 1, 2].map(function () { return this.el('circle', { r: 3.5, fill: '#fff', stroke: '#333', 'stroke-width': 1.5 }, grp); }, this),
        tip: this.el('path', { id: 'tip-' + (i + 1), fill: HAND_FILLS[i], stroke: HAND_COLORS[i], 'stroke-width': 2 }, grp),
        centre: this.el('circle', { r: 1.8, fill: HAND_COLORS[i] }, grp),
        label: this.el('text', { 'font-size': 12, fill: '#333', 'text-anchor': 'middle' }, grp),
        contact: this.el('circle', { r: 4, stroke: '#fff', 'stroke-width': 1 }, grp),
      };
      f.label.textContent = String(i + 1);
      this.fingers.push(f);
    }
    this.arrowLayer = this.el('g', {});
    var defs = this.el('defs', {});
    var self = this;
    ['normal', 'tangential', 'resultant'].forEach(function (kind) {
      var m = self.el('marker', { id: 'arrow-' + kind, viewBox: '0 0 10 10', refX: 9, refY: 5, markerWidth: 5, markerHeight: 5, orient: 'auto-start-reverse' }, defs);
      self.el('path', { d: 'M0,0 L10,5 L0,10 z', fill: kind === 'normal' ? '#000' : kind === 'tangential' ? '#e377c2' : '#555' }, m);
    });
    this.arrows = [];
    for (i = 0; i < 4; i++) {
      this.arrows.push({
        normal: this.el('line', { stroke: '#000', 'stroke-width': 2.2, 'marker-end': 'url(#arrow-normal)' }, this.arrowLayer),
        tangential: this.el('line', { stroke: '#e377c2', 'stroke-width': 2.2, 'marker-end': 'url(#arrow-tangential)' }, this.arrowLayer),
        resultant: this.el('line', { stroke: '#555', 'stroke-width': 1, 'stroke-dasharray': '3 2', 'marker-end': 'url(#arrow-resultant)' }, this.arrowLayer),
      });
    }
    this.timeText = this.el('text', { x: 10, y: 22, 'font-size': 18, 'font-weight': 600, fill: '#222' });
    this.phaseText = [
      this.el('text', { x: 10, y: 44, 'font-size': 14, fill: HAND_COLORS[0] }),
      this.el('text', { x: 10, y: 63, 'font-size': 14, fill: HAND_COLORS[2] }),
    ];
    this.scaleBar = this.el('g', {});
  };

  function setVisible(e, on) { e.setAttribute('visibility', on ? 'visible' : 'hidden'); }

  // The object's outline in its body frame [m]: geometry.vertices, or the box of width x height.
  function outlineOf(g) {
    if (g.vertices && g.vertices.length >= 3) return g.vertices;
    var hw = g.width / 2, hh = g.height / 2;
    return [[hw, -hh], [hw, hh], [-hw, hh], [-hw, -hh]];
  }

  // The object's circumradius about its centre of mass [m].
  function circumradius(g) {
    return outlineOf(g).reduce(function (m, v) { return Math.max(m, Math.hypot(v[0], v[1])); }, 0);
  }

  // Unit inward normal n (from the tip centre into the object) and tangent t = R(pi/2) n of a
  // fingertip centred at tip (world) against the outline vs (body frame) at pose o: along the
  // line from the tip centre to the nearest point of the outline (an edge's inward normal over
  // the edge, the tip centre -> vertex line on a vertex).
  function axes(vs, o, tip) {
    var c = Math.cos(o[2]), s = Math.sin(o[2]);
    var dx = tip[0] - o[0], dy = tip[1] - o[1];
    var px = c * dx + s * dy, py = -s * dx + c * dy;
    var best = Infinity, n = [1, 0];
    for (var k = 0; k < vs.length; k++) {
      var a = vs[k], b = vs[(k + 1) % vs.length];
      var ex = b[0] - a[0], ey = b[1] - a[1], len2 = ex * ex + ey * ey;
      var u = len2 > 0 ? Math.max(0, Math.min(1, ((px - a[0]) * ex + (py - a[1]) * ey) / len2)) : 0;
      var qx = a[0] + u * ex - px, qy = a[1] + u * ey - py, d = Math.hypot(qx, qy);
      if (d < best) {
        best = d;
        // Over an edge's interior the edge's inward normal, beyond its end the line to the vertex.
        var el = Math.sqrt(len2) || 1;
        n = (u > 0 && u < 1) || d === 0 ? [-ey / el, ex / el] : [qx / d, qy / d];
      }
    }
    var w = [c * n[0] - s * n[1], s * n[0] + c * n[1]];
    return { n: w, t: [-w[1], w[0]] };
  }

  HandoverScene.prototype.draw = function (fr) {
    var g = this.g, r = g.tip_radius, self = this;
    this.svg.setAttribute('data-t', fr.t.toFixed(9));
    var o = fr.object, c = Math.cos(o[2]), s = Math.sin(o[2]);
    var vs = outlineOf(g);
    var hh = vs.reduce(function (m, v) { return Math.max(m, Math.abs(v[1])); }, 0);
    var corners = vs.map(function (p) {
      return self.pt([o[0] + c * p[0] - s * p[1], o[1] + s * p[0] + c * p[1]]);
    });
    this.object.setAttribute('points', corners.join(' '));
    this.object.setAttribute('data-x', o[0].toFixed(9));
    this.object.setAttribute('data-y', o[1].toFixed(9));
    this.object.setAttribute('data-theta', o[2].toFixed(9));
    this.objectAxis.setAttribute('x1', this.X(o[0] + s * hh * 1.15));
    this.objectAxis.setAttribute('y1', this.Y(o[1] - c * hh * 1.15));
    this.objectAxis.setAttribute('x2', this.X(o[0] - s * hh * 1.15));
    this.objectAxis.setAttribute('y2', this.Y(o[1] + c * hh * 1.15));
    var coulomb = g.friction === 'coulomb';
    var half = Math.atan(g.mu);
    for (var i = 0; i < 4; i++) {
      var f = this.fingers[i], ch = fr.chain[i], tip = ch[3];
      var receiver = i >= 2;
      var present = !receiver || g.has_receiver;
      f.base.setAttribute('x', this.X(ch[0][0]) - 7);
      f.base.setAttribute('y', receiver ? this.Y(ch[0][1]) - 8 : this.Y(ch[0][1]));
      f.links.setAttribute('points', ch.map(function (p) { return self.pt(p); }).join(' '));
      for (var j = 0; j < 3; j++) {
        f.joints[j].setAttribute('cx', this.X(ch[j][0]));
        f.joints[j].setAttribute('cy', this.Y(ch[j][1]));
      }
      // The hemispherical tip: the half disc facing along the last link.
      var dx = tip[0] - ch[2][0], dy = tip[1] - ch[2][1], len = Math.hypot(dx, dy) || 1;
      var u = [dx / len, dy / len], pu = [-u[1], u[0]];
      var pts = [];
      for (var k = 0; k <= 24; k++) {
        var a = Math.PI / 2 - Math.PI * k / 24;
        pts.push(this.pt([tip[0] + r * (Math.cos(a) * u[0] + Math.sin(a) * pu[0]),
          tip[1] + r * (Math.cos(a) * u[1] + Math.sin(a) * pu[1])]));
      }
      f.tip.setAttribute('d', 'M' + pts.join(' L') + ' Z');
      f.tip.setAttribute('data-x', tip[0].toFixed(9));
      f.tip.setAttribute('data-y', tip[1].toFixed(9));
      var mode = fr.modes[i];
      f.tip.setAttribute('stroke', MODE_COLORS[mode]);
      f.tip.setAttribute('data-mode', MODE_NAMES[mode]);
      f.centre.setAttribute('cx', this.X(tip[0]));
      f.centre.setAttribute('cy', this.Y(tip[1]));
      f.label.setAttribute('x', this.X(ch[0][0]));
      f.label.setAttribute('y', receiver ? this.Y(ch[0][1]) - 12 : this.Y(ch[0][1]) + 22);
      f.links.parentNode.setAttribute('opacity', present ? (receiver && fr.phases && fr.phases.receiver === 'approaching' ? 0.45 : 1) : 0.15);
      var ax = axes(vs, o, tip);
      var touching = mode !== 3;
      var p = [tip[0] + r * ax.n[0], tip[1] + r * ax.n[1]];
      setVisible(f.contact, touching);
      f.contact.setAttribute('cx', this.X(p[0]));
      f.contact.setAttribute('cy', this.Y(p[1]));
      f.contact.setAttribute('fill', MODE_COLORS[mode]);
      // Friction cone (Coulomb): the forces the contact can exert on the object, drawn at the
      // contact point on the finger's side.
      var cone = this.cones[i];
      setVisible(cone, coulomb && touching);
      if (coulomb && touching) {
        var L = 0.016;
        var e1 = [p[0] - L * (Math.cos(half) * ax.n[0] + Math.sin(half) * ax.t[0]), p[1] - L * (Math.cos(half) * ax.n[1] + Math.sin(half) * ax.t[1])];
        var e2 = [p[0] - L * (Math.cos(half) * ax.n[0] - Math.sin(half) * ax.t[0]), p[1] - L * (Math.cos(half) * ax.n[1] - Math.sin(half) * ax.t[1])];
        cone.setAttribute('points', [this.pt(p), this.pt(e1), this.pt(e2)].join(' '));
      }
      // Forces on the object, ending at the contact point: f n, lambda t and their sum.
      var arr = this.arrows[i], sc = this.forceScale;
      var fn = [fr.f[i] * ax.n[0], fr.f[i] * ax.n[1]], ft = [fr.lambda[i] * ax.t[0], fr.lambda[i] * ax.t[1]];
      var vectors = { normal: fn, tangential: ft, resultant: [fn[0] + ft[0], fn[1] + ft[1]] };
      for (var kind in vectors) {
        var v = vectors[kind], line = arr[kind];
        var show = touching && Math.hypot(v[0], v[1]) * sc * this.pxPerMetre > 1.5;
        setVisible(line, show);
        line.setAttribute('x1', this.X(p[0] - sc * v[0]));
        line.setAttribute('y1', this.Y(p[1] - sc * v[1]));
        line.setAttribute('x2', this.X(p[0]));
        line.setAttribute('y2', this.Y(p[1]));
      }
    }
    this.timeText.textContent = 't = ' + fr.t.toFixed(6) + ' s';
    if (fr.phases) {
      this.phaseText[0].textContent = 'giver: ' + fr.phases.giver;
      this.phaseText[1].textContent = g.has_receiver ? 'receiver: ' + fr.phases.receiver : 'no receiver';
    }
    this.drawScaleBar();
  };

  // A scale bar: 10 mm of length, and the force that arrows of that length stand for.
  HandoverScene.prototype.drawScaleBar = function () {
    var bar = this.scaleBar;
    while (bar.firstChild) bar.removeChild(bar.firstChild);
    var W = (this.bounds[2] - this.bounds[0]) * this.pxPerMetre;
    var H = (this.bounds[3] - this.bounds[1]) * this.pxPerMetre;
    var len = 0.01 * this.pxPerMetre, x0 = W - len - 14, y0 = H - 16;
    this.el('line', { x1: x0, y1: y0, x2: x0 + len, y2: y0, stroke: '#222', 'stroke-width': 2 }, bar);
    this.el('line', { x1: x0, y1: y0 - 4, x2: x0, y2: y0 + 4, stroke: '#222', 'stroke-width': 2 }, bar);
    this.el('line', { x1: x0 + len, y1: y0 - 4, x2: x0 + len, y2: y0 + 4, stroke: '#222', 'stroke-width': 2 }, bar);
    var t = this.el('text', { x: x0 + len, y: y0 - 8, 'font-size': 12, 'text-anchor': 'end', fill: '#222' }, bar);
    t.textContent = '10 mm = ' + (0.01 / this.forceScale).toPrecision(3).replace(/\.?0+$/, '') + ' N';
  };

  window.HandoverScene = HandoverScene;
  window.HandoverScene.MODE_NAMES = MODE_NAMES;
  window.HandoverScene.MODE_COLORS = MODE_COLORS;
  window.HandoverScene.outline = outlineOf;
  window.HandoverScene.circumradius = circumradius;

  // ======================================================================================
  // Sortable tables (a sweep's results): click a column's name to sort by it, again to reverse.
  // Numbers sort as numbers, empty cells last.
  // ======================================================================================
  Array.prototype.forEach.call(document.querySelectorAll('table.sortable'), function (table) {
    var heads = table.tHead ? table.tHead.rows[0].cells : [];
    Array.prototype.forEach.call(heads, function (th, col) {
      th.addEventListener('click', function () {
        var up = th.getAttribute('data-order') !== 'up';
        Array.prototype.forEach.call(heads, function (h) { h.removeAttribute('data-order'); });
        th.setAttribute('data-order', up ? 'up' : 'down');
        var body = table.tBodies[0], rows = Array.prototype.slice.call(body.rows);
        rows.sort(function (a, b) {
          var x = a.cells[col].textContent, y = b.cells[col].textContent;
          if (x === '' || y === '') return (x === '') - (y === '');
          var nx = Number(x), ny = Number(y);
          var c = (nx === nx && ny === ny) ? nx - ny : x.localeCompare(y);
          return up ? c : -c;
        });
        rows.forEach(function (r) { body.appendChild(r); });
      });
    });
  });

  // ======================================================================================
  // The report page.
  // ======================================================================================
  var dataNode = document.getElementById('run-data');
  if (!dataNode) return;
  var run = JSON.parse(dataNode.textContent);
  var cols = {};
  Object.keys(run.columns).forEach(function (name) {
    var c = run.columns[name], inv = Math.round(1 / c.step), out = new Float64Array(c.values.length);
    var n = 0;
    for (var k = 0; k < c.values.length; k++) {
      var v = c.values[k];
      if (v === null) { out[k] = NaN; continue; }
      n = c.delta ? n + v : v;
      out[k] = inv >= 1 ? n / inv : n * c.step;
    }
    cols[name] = out;
  });
  var N = run.frame_count, times = cols.t, g = run.geometry, marks = run.marks;
  if (N === 0) {
    document.getElementById('headline').textContent = 'nothing was recorded' + (run.summary.error ? ': ' + run.summary.error : '');
    document.getElementById('scenario-text').textContent = run.scenario_toml;
    return;
  }
  var phaseEvents = run.events.filter(function (e) { return e.kind === 'phase'; });

  function phasesAt(t) {
    var p = { giver: 'grasping', receiver: g.has_receiver ? 'approaching' : 'none' };
    phaseEvents.forEach(function (e) { if (e.t <= t + 1e-9) p[e.hand] = e.phase; });
    return p;
  }

  function frame(k) {
    var chain = [], f = [], lambda = [], modes = [];
    for (var i = 1; i <= 4; i++) {
      chain.push([
        g.bases[i - 1],
        [cols['joint_x_' + i + '_2'][k], cols['joint_y_' + i + '_2'][k]],
        [cols['joint_x_' + i + '_3'][k], cols['joint_y_' + i + '_3'][k]],
        [cols['tip_x_' + i][k], cols['tip_y_' + i][k]],
      ]);
      f.push(cols['f_' + i][k]);
      lambda.push(cols['lambda_' + i][k]);
      modes.push(cols['mode_' + i][k]);
    }
    return { t: times[k], object: [cols.x[k], cols.y[k], cols.theta[k]], chain: chain, f: f, lambda: lambda, modes: modes, phases: phasesAt(times[k]) };
  }

  // The last frame at or before t (the first when t is earlier).
  function frameAt(t) {
    var lo = 0, hi = N;
    while (lo < hi) { var mid = (lo + hi) >> 1; if (times[mid] <= t + 1e-9) lo = mid + 1; else hi = mid; }
    return Math.max(0, lo - 1);
  }

  // Bounds of everything drawn over the run, padded.
  var b = [Infinity, Infinity, -Infinity, -Infinity];
  function grow(x, y, pad) {
    b[0] = Math.min(b[0], x - pad); b[1] = Math.min(b[1], y - pad);
    b[2] = Math.max(b[2], x + pad); b[3] = Math.max(b[3], y + pad);
  }
  var diag = HandoverScene.circumradius(g);
  for (var k = 0; k < N; k++) {
    grow(cols.x[k], cols.y[k], diag);
    for (var i = 1; i <= 4; i++) {
      if (i > 2 && !g.has_receiver) continue;
      grow(g.bases[i - 1][0], g.bases[i - 1][1], 0.004);
      grow(cols['joint_x_' + i + '_2'][k], cols['joint_y_' + i + '_2'][k], 0.004);
      grow(cols['joint_x_' + i + '_3'][k], cols['joint_y_' + i + '_3'][k], 0.004);
      grow(cols['tip_x_' + i][k], cols['tip_y_' + i][k], g.tip_radius);
    }
  }
  b = [b[0] - 0.012, b[1] - 0.012, b[2] + 0.012, b[3] + 0.022];

  var svg = document.getElementById('scene');
  var scene = new HandoverScene(svg, g, { bounds: b, forceScale: parseFloat(document.getElementById('force-scale').value) });

  // Header and legend.
  var s = run.summary;
  function fmt(t, d) { return (t === null || t === undefined) ? '\u2014' : Number(t).toFixed(d === undefined ? 4 : d); }
  document.getElementById('headline').textContent = (s.outcome ? 'outcome: ' + s.outcome.replace(/_/g, ' ') : 'failed: ' + (s.error || '')) +
    ' \u00b7 release ' + fmt(s.giver_release_time) + ' s \u00b7 cue t_b ' + fmt(s.receiver_cue_time) + ' s \u00b7 settled ' + fmt(s.settle_time) + ' s \u00b7 ' + N + ' frames';
  var legend = document.getElementById('legend');
  var legendItems = [['#1f77b4', 'giver (fingers 1, 2)'], ['#d62728', 'receiver (fingers 3, 4)']]
    .concat(MODE_NAMES.map(function (m, i) { return [MODE_COLORS[i], m]; }))
    .concat([['#000', 'normal force f n'], ['#e377c2', 'tangential force \u03bb t'], ['#555', 'their sum (dashed)']]);
  if (g.friction === 'coulomb') legendItems.push(['#ffbf00', 'friction cone atan \u03bc = ' + (Math.atan(g.mu) * 180 / Math.PI).toFixed(1) + '\u00b0']);
  legendItems.forEach(function (it) {
    var span = document.createElement('span');
    var sw = document.createElement('span');
    sw.className = 'sw'; sw.style.background = it[0];
    span.appendChild(sw); span.appendChild(document.createTextNode(it[1]));
    legend.appendChild(span);
  });
  var note = document.createElement('span');
  note.textContent = 'arrows: the forces on the object, ending at the contact points';
  legend.appendChild(note);

  // Summary.
  var summary = document.getElementById('summary');
  function row(label, value) {
    var tr = document.createElement('tr'), a = document.createElement('td'), c = document.createElement('td');
    a.textContent = label; c.textContent = value; tr.appendChild(a); tr.appendChild(c); summary.appendChild(tr);
  }
  row('outcome', s.outcome || 'failed');
  if (s.error) row('error', s.error);
  row('termination', s.termination + ' at ' + fmt(s.end_time) + ' s');
  row('receiver contact t_0', fmt(s.receiver_contact_time) + ' s');
  row('transfer start t_start', fmt(s.transfer_start_time) + ' s');
  row('giver release', fmt(s.giver_release_time, 6) + ' s');
  row('haptic cue t_b', fmt(s.receiver_cue_time, 6) + ' s');
  row('settled', fmt(s.settle_time) + ' s');
  row('final mass estimates', 'giver ' + fmt(s.final.giver_mass_estimate, 6) + ' kg, receiver ' + fmt(s.final.receiver_mass_estimate, 6) + ' kg (object ' + g.object_mass + ' kg)');
  var fp = s.final.object_pose;
  row('final object pose', 'x ' + fmt(fp[0], 6) + ' m, y ' + fmt(fp[1], 6) + ' m, \u03b8 ' + (fp[2] * 180 / Math.PI).toFixed(3) + '\u00b0');
  row('max force angles', s.max_force_angle_deg.map(function (a, i) { return (i + 1) + ': ' + (a === null ? '\u2014' : a.toFixed(2) + '\u00b0'); }).join('  '));
  row('max constraint violation', Number(s.max_constraint_violation).toExponential(2) + ' m');
  if (s.max_unmodelled_overlap > 0) row('unmodelled overlap', Number(s.max_unmodelled_overlap).toExponential(2) + ' m');
  row('steps, evaluations', s.steps + ', ' + s.evaluations);
  document.getElementById('scenario-text').textContent = run.scenario_toml;

  // Events.
  var eventList = document.getElementById('events');
  var eventItems = run.events.map(function (e) {
    var li = document.createElement('li');
    [['t', e.t.toFixed(6) + ' s'], ['k', e.kind], ['d', e.detail]].forEach(function (p) {
      var sp = document.createElement('span'); sp.className = p[0]; sp.textContent = p[1]; li.appendChild(sp);
    });
    li.title = 'show ' + e.t + ' s';
    li.addEventListener('click', function () { pause(); show(frameAt(e.t)); });
    eventList.appendChild(li);
    return li;
  });

  // Plots.
  function series(name, scale) {
    var c = cols[name], out = new Float64Array(N);
    for (var k = 0; k < N; k++) out[k] = c[k] * scale;
    return out;
  }
  function angle(i) {
    var out = new Float64Array(N), f = cols['f_' + i], l = cols['lambda_' + i], m = cols['mode_' + i];
    for (var k = 0; k < N; k++) out[k] = m[k] === 3 ? NaN : Math.atan2(l[k], f[k]) * 180 / Math.PI;
    return out;
  }
  function touchingOnly(name, i) {
    var out = new Float64Array(N), c = cols[name], m = cols['mode_' + i];
    for (var k = 0; k < N; k++) out[k] = m[k] === 3 ? NaN : c[k];
    return out;
  }
  function afterContact(name, scale) {
    var out = series(name, scale), t0 = marks.t_0;
    for (var k = 0; k < N; k++) if (t0 === null || times[k] < t0) out[k] = NaN;
    return out;
  }
  var fc = ['#1f77b4', '#d62728', '#2ca02c', '#ff7f0e'];
  var plotSpecs = [
    { title: 'Load terms and mass estimates', unit: 'kg', series: [
      { label: 'giver load term', color: '#1f77b4', v: series('giver_load', 1) },
      { label: 'giver estimate m\u0302', color: '#1f77b4', dash: '4 3', v: series('giver_estimate', 1) },
      { label: 'receiver load term', color: '#d62728', v: series('receiver_load', 1) },
      { label: 'receiver estimate m\u0302', color: '#d62728', dash: '4 3', v: series('receiver_estimate', 1) }],
      guides: [[g.object_mass, 'm_o']] },
    { title: 'Normal forces f_i', unit: 'N', series: [1, 2, 3, 4].map(function (i) { return { label: 'f_' + i, color: fc[i - 1], v: touchingOnly('f_' + i, i) }; }), guides: [] },
    { title: 'Tangential forces \u03bb_i', unit: 'N', series: [1, 2, 3, 4].map(function (i) { return { label: '\u03bb_' + i, color: fc[i - 1], v: touchingOnly('lambda_' + i, i) }; }), guides: [] },
    { title: 'Force angles atan(\u03bb_i / f_i)', unit: 'deg', series: [1, 2, 3, 4].map(function (i) { return { label: 'finger ' + i, color: fc[i - 1], v: angle(i) }; }),
      guides: g.friction === 'coulomb' ? [[Math.atan(g.mu) * 180 / Math.PI, 'cone'], [-Math.atan(g.mu) * 180 / Math.PI, '']] : [] },
    { title: 'Object angle \u03b8_o', unit: 'deg', series: [{ label: '\u03b8_o', color: '#1f77b4', v: series('theta', 180 / Math.PI) }], guides: [] },
    { title: 'Receiver fingertip velocities (vertical)', unit: 'mm/s', series: [
      { label: 'fingertip 3', color: fc[2], v: afterContact('tip_vy_3', 1000) },
      { label: 'fingertip 4', color: fc[3], v: afterContact('tip_vy_4', 1000) }],
      guides: g.has_receiver ? [[g.cue_threshold * 1000, 'cue threshold']] : [] },
  ];
  var markList = [['t_0', marks.t_0], ['t_start', marks.t_start], ['release', marks.release], ['t_b', marks.t_b]]
    .filter(function (m) { return m[1] !== null && m[1] !== undefined; });

  function niceTicks(lo, hi, count) {
    var span = hi - lo;
    if (!(span > 0)) return [lo];
    var step = Math.pow(10, Math.floor(Math.log10(span / count)));
    var err = span / count / step;
    if (err >= 7.5) step *= 10; else if (err >= 3.5) step *= 5; else if (err >= 1.5) step *= 2;
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    return out;
  }
  function tickText(v, step) {
    var d = Math.max(0, Math.min(8, -Math.floor(Math.log10(step) + 1e-9)));
    return v.toFixed(d);
  }

  var plots = [];
  var plotsNode = document.getElementById('plots');
  var NS = svg.namespaceURI;
  function mk(tag, attrs, parent) {
    var e = document.createElementNS(NS, tag);
    for (var a in attrs) if (Object.prototype.hasOwnProperty.call(attrs, a)) e.setAttribute(a, attrs[a]);
    parent.appendChild(e);
    return e;
  }
  var t0 = times[0], t1 = times[N - 1] > t0 ? times[N - 1] : t0 + 1;
  plotSpecs.forEach(function (spec) {
    var div = document.createElement('div'); div.className = 'plot';
    var h = document.createElement('h3'); h.textContent = spec.title + ' [' + spec.unit + ']'; div.appendChild(h);
    var W = 640, H = 210, L = 62, R = 12, T = 38, B = 24;
    var p = document.createElementNS(NS, 'svg');
    p.setAttribute('viewBox', '0 0 ' + W + ' ' + H);
    div.appendChild(p);
    var lo = Infinity, hi = -Infinity;
    spec.series.forEach(function (sr) { for (var k = 0; k < N; k++) { var v = sr.v[k]; if (v === v) { lo = Math.min(lo, v); hi = Math.max(hi, v); } } });
    spec.guides.forEach(function (gd) { lo = Math.min(lo, gd[0]); hi = Math.max(hi, gd[0]); });
    if (!(lo <= hi)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) { lo -= 0.5 * (Math.abs(lo) || 1); hi += 0.5 * (Math.abs(hi) || 1); }
    var pad = 0.06 * (hi - lo); lo -= pad; hi += pad;
    var px = function (t) { return L + (t - t0) / (t1 - t0) * (W - L - R); };
    var py = function (v) { return T + (hi - v) / (hi - lo) * (H - T - B); };
    mk('rect', { x: L, y: T, width: W - L - R, height: H - T - B, fill: '#fff', stroke: '#ccc' }, p);
    var yt = niceTicks(lo, hi, 5), ys = yt.length > 1 ? yt[1] - yt[0] : 1;
    yt.forEach(function (v) {
      mk('line', { x1: L, x2: W - R, y1: py(v), y2: py(v), stroke: '#eee' }, p);
      mk('text', { x: L - 4, y: py(v) + 4, 'font-size': 11, 'text-anchor': 'end', fill: '#555' }, p).textContent = tickText(v, ys);
    });
    var xt = niceTicks(t0, t1, 10), xs = xt.length > 1 ? xt[1] - xt[0] : 1;
    xt.forEach(function (v) {
      mk('line', { x1: px(v), x2: px(v), y1: T, y2: H - B, stroke: '#f2f2f2' }, p);
      mk('text', { x: px(v), y: H - B + 14, 'font-size': 11, 'text-anchor': 'middle', fill: '#555' }, p).textContent = tickText(v, xs);
    });
    mk('text', { x: W - R, y: H - 2, 'font-size': 11, 'text-anchor': 'end', fill: '#555' }, p).textContent = 't [s]';
    spec.guides.forEach(function (gd) {
      mk('line', { x1: L, x2: W - R, y1: py(gd[0]), y2: py(gd[0]), stroke: '#888', 'stroke-dasharray': '3 3' }, p);
      if (gd[1]) mk('text', { x: L + 4, y: py(gd[0]) - 3, 'font-size': 10.5, fill: '#666' }, p).textContent = gd[1];
    });
    // Marks: dashed lines, labels in up to three rows above the chart, each label in the first
    // row where it clears the labels already there.
    var rowsEnd = [-Infinity, -Infinity, -Infinity];
    markList.forEach(function (m) {
      var x = px(m[1]), w = 6 * m[0].length + 4, r = 0;
      while (r < rowsEnd.length - 1 && rowsEnd[r] > x - w / 2) r++;
      rowsEnd[r] = x + w / 2;
      mk('line', { x1: x, x2: x, y1: T, y2: H - B, stroke: '#777', 'stroke-dasharray': '5 3' }, p);
      mk('text', { x: x, y: T - 3 - 11 * r, 'font-size': 10.5, fill: '#555', 'text-anchor': 'middle' }, p).textContent = m[0];
    });
    spec.series.forEach(function (sr) {
      var d = '', pen = false;
      for (var k = 0; k < N; k++) {
        var v = sr.v[k];
        if (v !== v) { pen = false; continue; }
        d += (pen ? 'L' : 'M') + px(times[k]).toFixed(1) + ',' + py(v).toFixed(1);
        pen = true;
      }
      if (d) mk('path', { d: d, fill: 'none', stroke: sr.color, 'stroke-width': 1.6, 'stroke-dasharray': sr.dash || 'none' }, p);
    });
    var cursor = mk('line', { y1: T, y2: H - B, stroke: '#000', 'stroke-width': 1.2 }, p);
    var dots = spec.series.map(function (sr) { return mk('circle', { r: 3, fill: sr.color }, p); });
    var keys = document.createElement('div'); keys.className = 'keys';
    var values = spec.series.map(function (sr) {
      var sp = document.createElement('span'); sp.style.color = sr.color; keys.appendChild(sp); return sp;
    });
    div.appendChild(keys);
    p.addEventListener('click', function (ev) {
      var box = p.getBoundingClientRect();
      var x = (ev.clientX - box.left) / box.width * W;
      pause();
      show(frameAt(t0 + (x - L) / (W - L - R) * (t1 - t0)));
    });
    plotsNode.appendChild(div);
    plots.push({ spec: spec, px: px, py: py, cursor: cursor, dots: dots, values: values });
  });

  // State and controls.
  var slider = document.getElementById('slider');
  slider.max = String(N - 1);
  var current = 0, playing = false, playTime = 0, lastWall = 0;
  var playButton = document.getElementById('play');
  var readout = document.getElementById('time-readout');

  function show(k) {
    current = Math.max(0, Math.min(N - 1, k));
    var fr = frame(current);
    scene.draw(fr);
    slider.value = String(current);
    readout.textContent = 't = ' + times[current].toFixed(6) + ' s' + ' (frame ' + (current + 1) + ' of ' + N + ')';
    var t = times[current], last = -1;
    run.events.forEach(function (e, j) { if (e.t <= t + 1e-9) last = j; });
    eventItems.forEach(function (li, j) {
      li.className = j === last ? 'current' : (j < last ? 'past' : 'future');
    });
    plots.forEach(function (pl) {
      var x = pl.px(t);
      pl.cursor.setAttribute('x1', x); pl.cursor.setAttribute('x2', x);
      pl.spec.series.forEach(function (sr, j) {
        var v = sr.v[current], ok = v === v;
        pl.dots[j].setAttribute('visibility', ok ? 'visible' : 'hidden');
        if (ok) { pl.dots[j].setAttribute('cx', x); pl.dots[j].setAttribute('cy', pl.py(v)); }
        pl.values[j].textContent = sr.label + ' ' + (ok ? Number(v).toPrecision(5) : '\u2014');
      });
    });
    if (!playing) {
      try { history.replaceState(null, '', '#t=' + t.toFixed(9).replace(/0+$/, '').replace(/\.$/, '')); } catch (e) { /* a page without history */ }
    }
  }

  function pause() {
    playing = false;
    playButton.textContent = '\u25B6 play';
  }
  function tick(now) {
    if (!playing) return;
    var speed = parseFloat(document.getElementById('speed').value);
    playTime += (now - lastWall) / 1000 * speed;
    lastWall = now;
    if (playTime >= times[N - 1]) { playTime = times[N - 1]; show(N - 1); pause(); show(N - 1); return; }
    var k = frameAt(playTime);
    if (k !== current) show(k);
    requestAnimationFrame(tick);
  }
  playButton.addEventListener('click', function () {
    if (playing) { pause(); show(current); return; }
    if (current >= N - 1) current = 0;
    playing = true;
    playButton.textContent = '|| pause';
    playTime = times[current];
    lastWall = performance.now();
    requestAnimationFrame(tick);
  });
  slider.addEventListener('input', function () { pause(); show(parseInt(slider.value, 10)); });
  function stepEvent(dir) {
    pause();
    var t = times[current], target = null;
    if (dir > 0) {
      for (var j = 0; j < run.events.length; j++) if (run.events[j].t > t + 1e-9) { target = run.events[j].t; break; }
    } else {
      for (j = run.events.length - 1; j >= 0; j--) if (run.events[j].t < t - 1e-9) { target = run.events[j].t; break; }
    }
    if (target !== null) show(frameAt(target));
  }
  document.getElementById('prev-event').addEventListener('click', function () { stepEvent(-1); });
  document.getElementById('next-event').addEventListener('click', function () { stepEvent(1); });
  document.getElementById('prev-frame').addEventListener('click', function () { pause(); show(current - 1); });
  document.getElementById('next-frame').addEventListener('click', function () { pause(); show(current + 1); });
  document.getElementById('force-scale').addEventListener('change', function (ev) {
    scene.forceScale = parseFloat(ev.target.value);
    show(current);
  });
  document.addEventListener('keydown', function (ev) {
    if (ev.target && (ev.target.tagName === 'SELECT' || ev.target.tagName === 'INPUT')) return;
    if (ev.key === ' ') { ev.preventDefault(); playButton.click(); }
    else if (ev.key === 'ArrowLeft') { pause(); show(current - 1); }
    else if (ev.key === 'ArrowRight') { pause(); show(current + 1); }
    else if (ev.key === 'PageUp') { ev.preventDefault(); stepEvent(-1); }
    else if (ev.key === 'PageDown') { ev.preventDefault(); stepEvent(1); }
  });

  // The instant from the address: report.html#t=7.05.
  function fromHash() {
    var m = /(?:^#|[#&])t=([-+0-9.eE]+)/.exec(location.hash);
    var t = m ? parseFloat(m[1]) : NaN;
    return t === t ? frameAt(t) : 0;
  }
  window.addEventListener('hashchange', function () { pause(); show(fromHash()); });
  show(fromHash());
})();
