// The interactive motion map of a regime map's index.html: the cells of the JSON block
// #map-data on a canvas in their class colours, in the zoomable view of view.js; hovering a
// cell shows its speed, parameters, class, k, λ1, amplitude and peak ball load (the text comes
// with the data). Its probe for the page's self-test (selftest.js) counts the drawn pixels and
// hovers the middle cell. No network, no library.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("map-data").textContent);
  var canvas = document.getElementById("map");
  var tip = document.getElementById("map-tip");
  var ctx = canvas.getContext("2d");
  var nx = data.nx, ny = data.ny;
  // Cell coordinates: cell (i, j) spans [i − ½, i + ½] × [j − ½, j + ½].
  var t = window.gpusweepView(canvas, { L: 90, R: 20, T: 20, B: 55 },
    { x: [-0.5, nx - 0.5], y: [-0.5, ny - 0.5] }, draw, function (cx, cy) {
      var cell = cellAt(cx, cy);
      tip.textContent = cell ? cell[1] : "";
    });
  var W = t.W, H = t.H, L = t.L, R = t.R, T = t.T, B = t.B;
  function draw() {
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, W, H);
    ctx.save();
    ctx.beginPath();
    ctx.rect(L, T, W - L - R, H - T - B);
    ctx.clip();
    for (var j = 0; j < ny; j++) {
      for (var i = 0; i < nx; i++) {
        var x0 = t.px(i - 0.5), x1 = t.px(i + 0.5), y0 = t.py(j + 0.5), y1 = t.py(j - 0.5);
        ctx.fillStyle = data.cells[j * nx + i][0];
        ctx.fillRect(x0, y0, x1 - x0 + 0.5, y1 - y0 + 0.5);
      }
    }
    ctx.restore();
    ctx.strokeStyle = "#000";
    ctx.strokeRect(L, T, W - L - R, H - T - B);
    ctx.fillStyle = "#000";
    ctx.font = "12px sans-serif";
    ctx.textAlign = "center";
    var every = Math.max(1, Math.ceil(nx / 12));
    for (var a = 0; a < nx; a += every) {
      if (a >= t.view.x[0] && a <= t.view.x[1]) ctx.fillText(String(data.x_ticks[a]), t.px(a), H - B + 16);
    }
    ctx.fillText(data.x_title, L + (W - L - R) / 2, H - 14);
    ctx.textAlign = "right";
    every = Math.max(1, Math.ceil(ny / 12));
    for (var b = 0; b < ny; b += every) {
      if (b >= t.view.y[0] && b <= t.view.y[1]) ctx.fillText(String(data.y_ticks[b]), L - 6, t.py(b) + 4);
    }
    ctx.save();
    ctx.translate(16, T + (H - T - B) / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textAlign = "center";
    ctx.fillText(data.y_title, 0, 0);
    ctx.restore();
  }
  // The cell under the canvas position (cx, cy), or null outside the grid.
  function cellAt(cx, cy) {
    if (cx < L || cx > W - R || cy < T || cy > H - B) return null;
    var i = Math.round(t.vx(cx)), j = Math.round(t.vy(cy));
    return i >= 0 && i < nx && j >= 0 && j < ny ? data.cells[j * nx + i] : null;
  }
  draw();
  window.gpusweepProbe = function () {
    var i = Math.floor(nx / 2), j = Math.floor(ny / 2), shown = "";
    if (nx > 0 && ny > 0) {
      t.pointAt(t.px(i), t.py(j));
      shown = tip.textContent;
    }
    return { drawn_pixels: t.drawnPixels(ctx), zoom_works: t.zoomWorks(), points: nx * ny, probe: [i, j], tip: shown };
  };
})();
