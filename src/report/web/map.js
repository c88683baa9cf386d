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
  // Tick labels of every n-th cell (at most about 12 an axis) that lies in the view.
  function cellTicks(n, labels, range) {
    var every = Math.max(1, Math.ceil(n / 12)), out = [];
    for (var a = 0; a < n; a += every) if (a >= range[0] && a <= range[1]) out.push([a, String(labels[a])]);
    return out;
  }
  function draw() {
    t.begin(ctx);
    for (var j = 0; j < ny; j++) {
      for (var i = 0; i < nx; i++) {
        var x0 = t.px(i - 0.5), x1 = t.px(i + 0.5), y0 = t.py(j + 0.5), y1 = t.py(j - 0.5);
        ctx.fillStyle = data.cells[j * nx + i][0];
        ctx.fillRect(x0, y0, x1 - x0 + 0.5, y1 - y0 + 0.5);
      }
    }
    t.end(ctx, data.x_title, data.y_title, cellTicks(nx, data.x_ticks, t.view.x),
      cellTicks(ny, data.y_ticks, t.view.y));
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
