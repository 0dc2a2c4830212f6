// Optional: the page works without it. Shows the (row, col) under the pointer on any image.
(function () {
  "use strict";
  document.querySelectorAll(".strip").forEach(function (strip) {
    var out = strip.querySelector("output.readout");
    if (!out) { return; }
    strip.addEventListener("mousemove", function (ev) {
      var pix = ev.target.closest ? ev.target.closest(".pix[data-w]") : null;
      if (!pix) { out.textContent = ""; return; }
      var box = pix.getBoundingClientRect();
      var w = Number(pix.getAttribute("data-w")), h = Number(pix.getAttribute("data-h"));
      var col = Math.floor((ev.clientX - box.left) / box.width * w);
      var row = Math.floor((ev.clientY - box.top) / box.height * h);
      if (col >= 0 && col < w && row >= 0 && row < h) { out.textContent = "row " + row + ", col " + col; }
    });
    strip.addEventListener("mouseleave", function () { out.textContent = ""; });
  });
})();
