// The self-test of a report page, run when it is opened as index.html#selftest (tests/browser.rs
// does, in headless Chromium): after the whole page has loaded it asks the page's figure for its
// probe (window.gpusweepProbe: pixels drawn, a hover), measures every picture (loaded, pixels
// not white) and writes all of it, with any script error, as JSON into <pre id="selftest">.
(function () {
  "use strict";
  var errors = [];
  window.addEventListener("error", function (e) { errors.push(String(e.message)); });
  if (location.hash !== "#selftest") return;
  window.addEventListener("load", function () {
    var result = {};
    try {
      result = window.gpusweepProbe ? window.gpusweepProbe() : { drawn_pixels: 0, tip: "" };
    } catch (e) { errors.push("probe: " + e.message); }
    var images = [], pending = document.images.length;
    function finish() {
      result.images = images;
      result.errors = errors;
      var out = document.createElement("pre");
      out.id = "selftest";
      out.textContent = JSON.stringify(result);
      document.body.appendChild(out);
    }
    if (pending === 0) finish();
    Array.prototype.forEach.call(document.images, function (im) {
      function measure() {
        var n = 0;
        try {
          var c = document.createElement("canvas");
          c.width = im.naturalWidth; c.height = im.naturalHeight;
          var g = c.getContext("2d");
          g.drawImage(im, 0, 0);
          var d = g.getImageData(0, 0, c.width, c.height).data;
          for (var i = 0; i < d.length; i += 4) if (d[i] < 250 || d[i + 1] < 250 || d[i + 2] < 250) n++;
        } catch (e) { errors.push("measuring " + im.getAttribute("src") + ": " + e.message); }
        images.push({ src: im.getAttribute("src"), width: im.naturalWidth, drawn_pixels: n });
        if (--pending === 0) finish();
      }
      if (im.complete) measure();
      else { im.addEventListener("load", measure); im.addEventListener("error", measure); }
    });
  });
})();
