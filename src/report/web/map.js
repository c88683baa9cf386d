// The interactive motion map of a regime map's index.html: the cells of the JSON block
// #map-data drawn on a canvas in their class colours, zoomed with the wheel, panned by dragging,
// reset by a double click; hovering a cell shows its speed, parameters, class, k, λ1, amplitude
// and peak ball load (the text comes with the data). Its probe for the page's self-test
// (selftest.js) counts the drawn pixels and hovers one cell. No network, no library.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("map-data").textContent);
  var canvas = document.getElementById("map");
  var tip = document.getElementById("map-tip");
  var ctx = canvas.getContext("2d");
  var W = canvas.width, H = canvas.height, L = 90, R = 20, T = 20, B = 55;
  var nx = data.nx, ny = data.ny;
  // The view in cell coordinates: cell (i, j) spans [i − ½, i + ½] × [j − ½, j + ½].
  var home = { x: [-0.5, nx - 0.5], y: [-0.5, ny - 0.5] };
  var view = { x: home.x.slice(), y: home.y.slice() };
  function px(x) { return L + (x - view.x[0]) / (view.x[1] - view.x[0]) * (W - L - R); }
  function py(y) { return H - B - (y - view.y[0]) / (view.y[1] - view.y[0]) * (H - T - B); }
  function vx(p) { return view.x[0] + (p - L) / (W - L - R) * (view.x[1] - view.x[0]); }
  function vy(p) { return view.y[0] + (H - B - p) / (H - T - B) * (view.y[1] - view.y[0]); }
  function draw() {
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, W, H);
    ctx.save();
    ctx.beginPath();
    ctx.rect(L, T, W - L - R, H - T - B);
    ctx.clip();
    for (var j = 0; j < ny; j++) {
      for (var i = 0; i < nx; i++) {
        var x0 = px(i - 0.5), x1 = px(i + 0.5), y0 = py(j + 0.5), y1 = py(j - 0.5);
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
      if (a >= view.x[0] && a <= view.x[1]) ctx.fillText(String(data.x_ticks[a]), px(a), H - B + 16);
    }
    ctx.fillText(data.x_title, L + (W - L - R) / 2, H - 14);
    ctx.textAlign = "right";
    every = Math.max(1, Math.ceil(ny / 12));
    for (var b = 0; b < ny; b += every) {
      if (b >= view.y[0] && b <= view.y[1]) ctx.fillText(String(data.y_ticks[b]), L - 6, py(b) + 4);
    }
    ctx.save();
    ctx.translate(16, T + (H - T - B) / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.textAlign = "center";
    ctx.fillText(data.y_title, 0, 0);
    ctx.restore();
  }
  function canvasXY(e) {
    var r = canvas.getBoundingClientRect();
    return [(e.clientX - r.left) * W / r.width, (e.clientY - r.top) * H / r.height];
  }
  // The cell under the canvas position (cx, cy), or null outside the grid.
  function cellAt(cx, cy) {
    if (cx < L || cx > W - R || cy < T || cy > H - B) return null;
    var i = Math.round(vx(cx)), j = Math.round(vy(cy));
    return i >= 0 && i < nx && j >= 0 && j < ny ? data.cells[j * nx + i] : null;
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
    var cell = cellAt(c[0], c[1]);
    tip.textContent = cell ? cell[1] : "";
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
  window.gpusweepProbe = function () {
    var img = ctx.getImageData(L + 2, T + 2, W - L - R - 4, H - T - B - 4).data, drawn = 0;
    for (var k = 0; k < img.length; k += 4) if (img[k] < 250 || img[k + 1] < 250 || img[k + 2] < 250) drawn++;
    var i = Math.floor(nx / 2), j = Math.floor(ny / 2), shown = "";
    if (nx > 0 && ny > 0) {
      var r = canvas.getBoundingClientRect();
      canvas.dispatchEvent(new MouseEvent("mousemove", {
        clientX: r.left + px(i) * r.width / W, clientY: r.top + py(j) * r.height / H
      }));
      shown = tip.textContent;
    }
    return { drawn_pixels: drawn, points: nx * ny, probe: [i, j], tip: shown };
  };
})();
