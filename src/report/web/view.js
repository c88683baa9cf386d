// The zoomable view both interactive figures share: data coordinates inside a frame of a
// canvas, zoomed about the pointer with the wheel, panned by dragging, reset by a double click.
// gpusweepView(canvas, frame, home, draw, hover) returns the transforms; `frame` is the plot's
// margins {L, R, T, B} in canvas pixels, `home` the whole view {x: [lo, hi], y: [lo, hi]},
// `draw()` redraws, `hover(cx, cy)` is called with canvas pixels when the pointer moves.
window.gpusweepView = function (canvas, frame, home, draw, hover) {
  "use strict";
  var W = canvas.width, H = canvas.height, L = frame.L, R = frame.R, T = frame.T, B = frame.B;
  var v = { x: home.x.slice(), y: home.y.slice() };
  var t = {
    W: W, H: H, L: L, R: R, T: T, B: B, view: v,
    px: function (x) { return L + (x - v.x[0]) / (v.x[1] - v.x[0]) * (W - L - R); },
    py: function (y) { return H - B - (y - v.y[0]) / (v.y[1] - v.y[0]) * (H - T - B); },
    vx: function (p) { return v.x[0] + (p - L) / (W - L - R) * (v.x[1] - v.x[0]); },
    vy: function (p) { return v.y[0] + (H - B - p) / (H - T - B) * (v.y[1] - v.y[0]); },
    // Canvas pixels of a pointer event (the canvas may be scaled by the page).
    at: function (e) {
      var r = canvas.getBoundingClientRect();
      return [(e.clientX - r.left) * W / r.width, (e.clientY - r.top) * H / r.height];
    },
    // A pointer event at canvas pixels (cx, cy), for the self-test's hover.
    pointAt: function (cx, cy) {
      var r = canvas.getBoundingClientRect();
      canvas.dispatchEvent(new MouseEvent("mousemove", {
        clientX: r.left + cx * r.width / W, clientY: r.top + cy * r.height / H
      }));
    },
    // Clears the canvas and clips to the frame, for the figure's data.
    begin: function (ctx) {
      ctx.fillStyle = "#fff";
      ctx.fillRect(0, 0, W, H);
      ctx.save();
      ctx.beginPath();
      ctx.rect(L, T, W - L - R, H - T - B);
      ctx.clip();
    },
    // Ends the clip and draws the frame, the ticks ([data value, text] pairs) and the axis
    // titles.
    end: function (ctx, xTitle, yTitle, xTicks, yTicks) {
      ctx.restore();
      ctx.strokeStyle = "#000";
      ctx.strokeRect(L, T, W - L - R, H - T - B);
      ctx.fillStyle = "#000";
      ctx.font = "12px sans-serif";
      ctx.textAlign = "center";
      xTicks.forEach(function (k) { ctx.fillText(k[1], t.px(k[0]), H - B + 16); });
      ctx.fillText(xTitle, L + (W - L - R) / 2, H - 12);
      ctx.textAlign = "right";
      yTicks.forEach(function (k) { ctx.fillText(k[1], L - 6, t.py(k[0]) + 4); });
      ctx.save();
      ctx.translate(16, T + (H - T - B) / 2);
      ctx.rotate(-Math.PI / 2);
      ctx.textAlign = "center";
      ctx.fillText(yTitle, 0, 0);
      ctx.restore();
    },
    // The self-test of the controls: a wheel step at the frame's centre narrows the view to
    // 0.8 of its span, a double click restores it.
    zoomWorks: function () {
      var r = canvas.getBoundingClientRect(), span = v.x[1] - v.x[0];
      canvas.dispatchEvent(new WheelEvent("wheel", {
        deltaY: -100, cancelable: true,
        clientX: r.left + (L + (W - L - R) / 2) * r.width / W,
        clientY: r.top + (T + (H - T - B) / 2) * r.height / H
      }));
      var zoomed = Math.abs((v.x[1] - v.x[0]) / span - 0.8) < 1e-9;
      canvas.dispatchEvent(new MouseEvent("dblclick"));
      return zoomed && Math.abs(v.x[1] - v.x[0] - span) < 1e-9 * Math.abs(span);
    },
    // Pixels drawn inside the frame (the frame and the ticks are drawn whatever the data).
    drawnPixels: function (ctx) {
      var d = ctx.getImageData(L + 2, T + 2, W - L - R - 4, H - T - B - 4).data, n = 0;
      for (var i = 0; i < d.length; i += 4) if (d[i] < 250 || d[i + 1] < 250 || d[i + 2] < 250) n++;
      return n;
    }
  };
  var drag = null;
  canvas.addEventListener("mousemove", function (e) {
    var c = t.at(e);
    if (drag) {
      var dx = t.vx(c[0]) - t.vx(drag[0]), dy = t.vy(c[1]) - t.vy(drag[1]);
      v.x = [v.x[0] - dx, v.x[1] - dx];
      v.y = [v.y[0] - dy, v.y[1] - dy];
      drag = c;
      draw();
      return;
    }
    hover(c[0], c[1]);
  });
  canvas.addEventListener("mousedown", function (e) { drag = t.at(e); });
  window.addEventListener("mouseup", function () { drag = null; });
  canvas.addEventListener("dblclick", function () {
    v.x = home.x.slice();
    v.y = home.y.slice();
    draw();
  });
  canvas.addEventListener("wheel", function (e) {
    e.preventDefault();
    var c = t.at(e), f = e.deltaY > 0 ? 1.25 : 0.8, x = t.vx(c[0]), y = t.vy(c[1]);
    v.x = [x + (v.x[0] - x) * f, x + (v.x[1] - x) * f];
    v.y = [y + (v.y[0] - y) * f, y + (v.y[1] - y) * f];
    draw();
  }, { passive: false });
  return t;
};
