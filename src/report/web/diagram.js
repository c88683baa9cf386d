// The interactive bifurcation diagram of index.html: the points of the JSON block #diagram-data
// drawn on a canvas, zoomed with the wheel, panned by dragging, reset by a double click; hovering
// a point shows its speed, class, k, λ1 and set extent. Its probe for the page's self-test
// (selftest.js) counts the drawn pixels and hovers one point. No network, no library.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("diagram-data").textContent);
  var canvas = document.getElementById("diagram");
  var tip = document.getElementById("diagram-tip");
  var ctx = canvas.getContext("2d");
  var W = canvas.width, H = canvas.height, L = 80, R = 20, T = 20, B = 50;
  var pts = data.points;
  function extent(i) {
    var lo = Infinity, hi = -Infinity;
    for (var k = 0; k < pts.length; k++) { lo = Math.min(lo, pts[k][i]); hi = Math.max(hi, pts[k][i]); }
    if (!(hi > lo)) { lo -= 1; hi += 1; }
    var pad = 0.03 * (hi - lo);
    return [lo - pad, hi + pad];
  }
  var home = { x: extent(0), y: extent(1) };
  var view = { x: home.x.slice(), y: home.y.slice() };
  function px(x) { return L + (x - view.x[0]) / (view.x[1] - view.x[0]) * (W - L - R); }
  function py(y) { return H - B - (y - view.y[0]) / (view.y[1] - view.y[0]) * (H - T - B); }
  function vx(p) { return view.x[0] + (p - L) / (W - L - R) * (view.x[1] - view.x[0]); }
  function vy(p) { return view.y[0] + (H - B - p) / (H - T - B) * (view.y[1] - view.y[0]); }
  function ticks(lo, hi) {
    var step = Math.pow(10, Math.floor(Math.log10((hi - lo) / 5)));
    if ((hi - lo) / step > 10) step *= 2;
    if ((hi - lo) / step > 10) step *= 2.5;
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi; v += step) out.push(+v.toPrecision(10));
    return out;
  }
  function draw() {
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, W, H);
    ctx.save();
    ctx.beginPath();
    ctx.rect(L, T, W - L - R, H - T - B);
    ctx.clip();
    for (var k = 0; k < pts.length; k++) {
      var p = pts[k];
      ctx.fillStyle = data.classes[p[2]].color;
      ctx.fillRect(px(p[0]) - 1, py(p[1]) - 1, 2.5, 2.5);
    }
    ctx.restore();
    ctx.strokeStyle = "#000";
    ctx.strokeRect(L, T, W - L - R, H - T - B);
    ctx.fillStyle = "#000";
    ctx.font = "12px sans-serif";
    ctx.textAlign = "center";
    ticks(view.x[0], view.x[1]).forEach(function (v) { ctx.fillText(String(v), px(v), H - B + 16); });
    ctx.fillText(data.x_label, L + (W - L - R) / 2, H - 12);
    ctx.textAlign = "right";
    ticks(view.y[0], view.y[1]).forEach(function (v) { ctx.fillText(String(v), L - 6, py(v) + 4); });
    ctx.save();
    ctx.translate(16, T + (H - T - B) / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textAlign = "center";
    ctx.fillText(data.y_label, 0, 0);
    ctx.restore();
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
    var t = "ω = " + p[0] + " rad/s · " + data.y_label.replace(" (μm)", "") + " = " + p[1].toFixed(3) + " μm";
    if (s) {
      t += " · " + s[1] + (s[2] > 0 ? " (k = " + s[2] + ")" : "") + " · λ1 = " + fmt(s[3], 1) +
        " 1/s · x_p set extent " + fmt(s[4], 4) + " μm";
    }
    return t;
  }
  // The point nearest the canvas position (cx, cy), within 6 pixels.
  function nearest(cx, cy) {
    var best = null, bd = 36;
    for (var k = 0; k < pts.length; k++) {
      var dx = px(pts[k][0]) - cx, dy = py(pts[k][1]) - cy, d = dx * dx + dy * dy;
      if (d < bd) { bd = d; best = pts[k]; }
    }
    return best;
  }
  function canvasXY(e) {
    var r = canvas.getBoundingClientRect();
    return [(e.clientX - r.left) * W / r.width, (e.clientY - r.top) * H / r.height];
  }
  var drag = null;
  canvas.addEventListener("mousemove", function (e) {
    var c = canvasXY(e);
    if (drag) {
      var dx = vx(c[0]) - vx(drag[0]), dy = vy(c[1]) - vy(drag[1]);
      view.x = [view.x[0] - dx, view.x[1] - dx];
      view.y = [view.y[0] - dy, view.y[1] - dy];
      drag = c;
      draw();
      return;
    }
    var p = nearest(c[0], c[1]);
    tip.textContent = p ? describe(p) : "";
  });
  canvas.addEventListener("mousedown", function (e) { drag = canvasXY(e); });
  window.addEventListener("mouseup", function () { drag = null; });
  canvas.addEventListener("dblclick", function () { view = { x: home.x.slice(), y: home.y.slice() }; draw(); });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    var c = canvasXY(e), f = e.deltaY > 0 ? 1.25 : 0.8, x = vx(c[0]), y = vy(c[1]);
    view.x = [x + (view.x[0] - x) * f, x + (view.x[1] - x) * f];
    view.y = [y + (view.y[0] - y) * f, y + (view.y[1] - y) * f];
    draw();
  }, { passive: false });
  draw();
  // The self-test's probe: pixels drawn inside the frame (the frame and the ticks are drawn
  // whatever the data), and the tip shown on hovering the middle point.
  window.gpusweepProbe = function () {
    var img = ctx.getImageData(L + 2, T + 2, W - L - R - 4, H - T - B - 4).data, drawn = 0;
    for (var i = 0; i < img.length; i += 4) if (img[i] < 250 || img[i + 1] < 250 || img[i + 2] < 250) drawn++;
    var probe = pts.length ? pts[Math.floor(pts.length / 2)] : null, shown = "";
    if (probe) {
      var r = canvas.getBoundingClientRect();
      canvas.dispatchEvent(new MouseEvent("mousemove", {
        clientX: r.left + px(probe[0]) * r.width / W,
        clientY: r.top + py(probe[1]) * r.height / H
      }));
      shown = tip.textContent;
    }
    return { drawn_pixels: drawn, points: pts.length, probe: probe, tip: shown };
  };
})();
