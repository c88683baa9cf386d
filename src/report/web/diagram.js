// The interactive bifurcation diagram of index.html: the points of the JSON block #diagram-data
// on a canvas in the zoomable view of view.js; hovering a point shows its speed, class, k, λ1
// and set extent, and which of a set's pieces it lies on (pieces alternate light and dark). Its probe for the page's self-test (selftest.js) counts the drawn pixels and
// hovers the middle point. No network, no library.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("diagram-data").textContent);
  var canvas = document.getElementById("diagram");
  var tip = document.getElementById("diagram-tip");
  var ctx = canvas.getContext("2d");
  var pts = data.points;
  function extent(i) {
    var lo = Infinity, hi = -Infinity;
    for (var k = 0; k < pts.length; k++) { lo = Math.min(lo, pts[k][i]); hi = Math.max(hi, pts[k][i]); }
    if (!(hi > lo)) { lo = (isFinite(lo) ? lo : 0) - 1; hi = lo + 2; }
    var pad = 0.03 * (hi - lo);
    return [lo - pad, hi + pad];
  }
  var t = window.gpusweepView(canvas, { L: 80, R: 20, T: 20, B: 50 },
    { x: extent(0), y: extent(1) }, draw, function (cx, cy) {
      var p = nearest(cx, cy);
      tip.textContent = p ? describe(p) : "";
    });
  function ticks(lo, hi) {
    var step = Math.pow(10, Math.floor(Math.log10((hi - lo) / 5)));
    if ((hi - lo) / step > 10) step *= 2;
    if ((hi - lo) / step > 10) step *= 2.5;
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi; v += step) out.push(+v.toPrecision(10));
    return out;
  }
  function draw() {
    t.begin(ctx);
    for (var k = 0; k < pts.length; k++) {
      var p = pts[k];
      var c = data.classes[p[2]];
      ctx.fillStyle = p[3] % 2 ? c.dark : c.color;
      ctx.fillRect(t.px(p[0]) - 1, t.py(p[1]) - 1, 2.5, 2.5);
    }
    var labelled = function (v) { return [v, String(v)]; };
    t.end(ctx, data.x_label, data.y_label, ticks(t.view.x[0], t.view.x[1]).map(labelled),
      ticks(t.view.y[0], t.view.y[1]).map(labelled));
  }
  // The speed row nearest ω (speeds sorted by ω).
  function speedAt(w) {
    var s = data.speeds, lo = 0, hi = s.length - 1;
    if (hi < 0) return null;
    while (hi - lo > 1) { var m = (lo + hi) >> 1; if (s[m][0] < w) lo = m; else hi = m; }
    return Math.abs(s[lo][0] - w) <= Math.abs(s[hi][0] - w) ? s[lo] : s[hi];
  }
  function fmt(v, d) { return v === null ? "n/a" : v.toFixed(d); }
  function describe(p) {
    var s = speedAt(p[0]);
    var text = "ω = " + p[0] + " rad/s · " + data.y_label.replace(" (μm)", "") + " = " + p[1].toFixed(3) + " μm";
    if (p[4] > 1) text += " · piece " + (p[3] + 1) + " of " + p[4];
    if (s) {
      text += " · " + s[1] + (s[2] > 0 ? " (k = " + s[2] + ")" : "") + " · λ1 = " + fmt(s[3], 1) +
        " 1/s · x_p set extent " + fmt(s[4], 4) + " μm";
    }
    return text;
  }
  // The point nearest the canvas position (cx, cy), within 6 pixels.
  function nearest(cx, cy) {
    var best = null, bd = 36;
    for (var k = 0; k < pts.length; k++) {
      var dx = t.px(pts[k][0]) - cx, dy = t.py(pts[k][1]) - cy, d = dx * dx + dy * dy;
      if (d < bd) { bd = d; best = pts[k]; }
    }
    return best;
  }
  draw();
  window.gpusweepProbe = function () {
    var probe = pts.length ? pts[Math.floor(pts.length / 2)] : null, shown = "";
    if (probe) {
      t.pointAt(t.px(probe[0]), t.py(probe[1]));
      shown = tip.textContent;
    }
    return { drawn_pixels: t.drawnPixels(ctx), zoom_works: t.zoomWorks(), points: pts.length, probe: probe, tip: shown };
  };
})();
