"""Open a page in headless Chromium: a screenshot and the laid-out boxes of its 3D views.

A copy of the page gets a probe script that, once the views are drawn (or after 30 s), writes
the document's scroll and client widths and every ``.plot`` element's box (and whether it holds
a canvas) into a hidden element, which ``--dump-dom`` prints; the same run takes the
screenshot (when the virtual-time budget is spent, after the probe has reported).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np

BROWSER = next(filter(None, map(shutil.which, ("chromium", "chromium-browser",
                                               "google-chrome"))), None)
NO_BROWSER = "no chromium, chromium-browser or google-chrome on PATH for the browser test"

_PROBE = """<script>var probeErrors = [], logError = console.error;
console.error = function () { probeErrors.push(Array.from(arguments).join(" ").slice(0, 200));
  logError.apply(console, arguments); };
window.addEventListener("error", function (e) { probeErrors.push(String(e.message)); });
window.addEventListener("unhandledrejection", function (e) {
  probeErrors.push("unhandled: " + String(e.reason)); });
window.addEventListener("load", function () {
  var waited = 0;
  function report() {
    var plots = Array.from(document.querySelectorAll(".plot"));
    var drawn = plots.filter(function (p) { return p.querySelector("canvas"); }).length;
    if (drawn < Math.min(plots.length, 12) && (waited += 500) < 30000) {  // still drawing
      setTimeout(report, 500); return; }
    var d = document.documentElement, out = {scrollWidth: d.scrollWidth,
      clientWidth: d.clientWidth, waited_ms: waited, errors: probeErrors, plots: []};
    plots.forEach(function (p) {
      var r = p.getBoundingClientRect();
      out.plots.push({x: r.left + scrollX, y: r.top + scrollY, w: r.width, h: r.height,
                      drawn: !!p.querySelector("canvas"),
                      text: p.innerText.slice(0, 80)}); });
    var pre = document.createElement("pre"); pre.id = "probe"; pre.hidden = true;
    pre.textContent = JSON.stringify(out); document.body.appendChild(pre);
  }
  setTimeout(report, 1000);
});</script>"""


def render(page: Path, width: int, height: int, folder: Path) -> tuple[np.ndarray, dict]:
    """Screenshot ``page`` in a ``width`` x ``height`` window: (RGB floats in [0, 1], layout)."""
    import matplotlib.image

    assert BROWSER is not None
    probed = folder / f"probed-{page.name}"
    text = page.read_text(encoding="utf-8")
    end = text.rindex("</body>")
    probed.write_text(text[:end] + _PROBE + text[end:], encoding="utf-8")
    shot = folder / f"{page.stem}-{width}.png"
    dom = subprocess.run(
        [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--enable-unsafe-swiftshader", "--hide-scrollbars",
         f"--user-data-dir={folder / 'profile'}", "--virtual-time-budget=40000",
         f"--window-size={width},{height}", f"--screenshot={shot}", "--dump-dom",
         probed.resolve().as_uri()], check=True, capture_output=True, text=True,
        timeout=180).stdout
    found = re.search(r'<pre id="probe" hidden="">(.*?)</pre>', dom, re.S)
    assert found, "the page's probe did not report (did the page load?)"
    return matplotlib.image.imread(shot)[..., :3], json.loads(found.group(1))


def coloured_fraction(rgb: np.ndarray, box: dict) -> float:
    """The share of a box's pixels that are coloured (a rendered object, not page or grey)."""
    x0, y0 = int(box["x"]), int(box["y"])
    cut = rgb[y0:y0 + int(box["h"]), x0:x0 + int(box["w"])]
    return float(((cut.max(axis=-1) - cut.min(axis=-1)) > 0.25).mean())
