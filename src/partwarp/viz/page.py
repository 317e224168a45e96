"""Offline HTML pages of 3D views: plotly's library embedded once, one figure per view, laid
out in a CSS grid that follows the window's width.

Every 3D view is its own plotly figure (its own scene and camera: dragging one turns only it)
and needs a WebGL context while it is drawn; browsers keep about 16 per page and silently blank
the oldest beyond that. So a view is drawn when it comes near the window and, once more than
``MAX_LIVE`` are drawn, the one farthest from the window is released (its context freed, its
camera kept for when it is drawn again). A view's figure waits as JSON inside its element.
"""

from __future__ import annotations

import html
import json
from collections.abc import Mapping, Sequence
from typing import Any

MAX_LIVE = 14  # views drawn at once: under the browsers' 16 WebGL contexts per page
CONFIG = {"displaylogo": False, "responsive": True}

CSS = """*{box-sizing:border-box}body{font-family:system-ui,sans-serif;margin:1em 2vw;color:#222}
table{border-collapse:collapse;margin:.4em 0 1em;max-width:100%}td,th{border:1px solid #ccc;
padding:2px 8px;text-align:left;font-size:14px}td{overflow-wrap:anywhere}th{background:#f2f2f2}
h1{font-size:22px}h2{font-size:18px;margin-top:1.4em}.note{color:#555;font-size:13px}
.key span{white-space:nowrap;margin-right:12px}.key i{display:inline-block;width:12px;
height:12px;margin-right:4px;vertical-align:middle}
.grid{display:grid;grid-template-columns:repeat(var(--columns),minmax(0,1fr));gap:8px}
.grid.fill{grid-template-columns:repeat(auto-fill,minmax(min(100%,280px),1fr))}
@media (max-width:560px){.grid{grid-template-columns:minmax(0,1fr)}}
.row-head{grid-column:1/-1;margin:.6em 0 0;font-size:14px;font-weight:600}
.view{margin:0;border:1px solid #ddd;border-radius:4px;min-width:0;display:flex;
flex-direction:column}
.view figcaption{font-size:13px;padding:3px 6px;background:#f7f7f7;overflow-wrap:anywhere}
.view figcaption small{display:block;color:#555;font-size:12px}
.plot{width:100%;aspect-ratio:4/3;margin-top:auto}
dl{font-size:14px}dt{font-weight:600;margin-top:.4em}dd{margin-left:1.5em}"""

_LOADER = """(function () {
  const MAX_LIVE = %d, CONFIG = %s, MARGIN = 200, live = new Set();
  function far(el) {
    const r = el.getBoundingClientRect();
    return r.bottom < 0 ? -r.bottom : Math.max(0, r.top - window.innerHeight);
  }
  function release(el) {
    if (el.layout && el.layout.scene) el.dataset.camera = JSON.stringify(el.layout.scene.camera);
    el.querySelectorAll("canvas").forEach(function (c) {
      const gl = c.getContext("webgl") || c.getContext("webgl2");
      const lose = gl && gl.getExtension("WEBGL_lose_context");
      if (lose) lose.loseContext();
    });
    Plotly.purge(el);
    live.delete(el);
  }
  function draw(el) {
    if (live.has(el)) return;
    const fig = JSON.parse(el.querySelector("script").textContent);
    if (el.dataset.camera) fig.layout.scene.camera = JSON.parse(el.dataset.camera);
    try {
      Plotly.newPlot(el, fig.data, fig.layout, CONFIG);
    } catch (err) {  // one view that cannot be drawn must not stop the others
      console.error(err);
      return;
    }
    live.add(el);
    while (live.size > MAX_LIVE) {
      let farthest = null;
      live.forEach(function (o) { if (!farthest || far(o) > far(farthest)) farthest = o; });
      release(farthest);
    }
  }
  const seen = new IntersectionObserver(function (entries) {
    entries.forEach(function (e) { if (e.isIntersecting) draw(e.target); });
  }, {rootMargin: MARGIN + "px"});
  const plots = document.querySelectorAll(".plot");
  plots.forEach(function (el) { seen.observe(el); });
  // the observer reports only with a rendered frame, which a busy machine (or a headless
  // browser's virtual clock) can hold back: the views in sight at load are drawn at once
  window.addEventListener("load", function () {
    plots.forEach(function (el) { if (far(el) <= MARGIN) draw(el); });
  });
})();"""


def view_html(figure: Any, caption: str, detail: str = "") -> str:
    """One view: a cell captioned (``detail`` in small print below) whose plotly ``figure`` is
    drawn when it comes into sight."""
    from plotly.io import to_json

    data = to_json(figure).replace("</", "<\\/")  # cannot end the script element early
    small = f"<small>{html.escape(detail)}</small>" if detail else ""
    return (f'<figure class="view"><figcaption>{html.escape(caption)}{small}</figcaption>'
            f'<div class="plot"><script type="application/json">{data}</script></div></figure>')


def grid_html(cells: Sequence[str], columns: int | None = None) -> str:
    """Cells (views, or ``row_head`` lines) in ``columns`` columns that share the window's
    width, or (None) as many columns as fit; one column in a narrow window."""
    if columns is None:
        return f'<div class="grid fill">{"".join(cells)}</div>'
    return f'<div class="grid" style="--columns:{columns}">{"".join(cells)}</div>'


def key_html(colors: Mapping[str, str]) -> str:
    """A colour key: a swatch before each name."""
    return '<p class="key">' + "".join(
        f'<span><i style="background:{c}"></i>{html.escape(n)}</span>'
        for n, c in colors.items()) + "</p>"


def row_head(text: str) -> str:
    """A line across a grid, over the row of views that follows."""
    return f'<p class="row-head">{html.escape(text)}</p>'


def page_html(title: str, body: Sequence[str], head: str = "") -> str:
    """A whole self-contained page: ``body``'s HTML, plotly's library and the view loader."""
    from plotly.offline import get_plotlyjs

    return "\n".join([
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">', head,
        f"<title>{html.escape(title)}</title><style>{CSS}</style>",
        # as plotly's own pages: MathJax, if the page has it, is not configured by plotly
        "<script>window.PlotlyConfig = {MathJaxConfig: 'local'};</script>",
        f"<script>{get_plotlyjs()}</script></head><body>", *body,
        f"<script>{_LOADER % (MAX_LIVE, json.dumps(CONFIG))}</script>", "</body></html>"])
