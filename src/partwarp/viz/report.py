"""The demo's report: one self-contained HTML page with interactive 3D views, a PNG overview.

The 3D views (:mod:`partwarp.viz.panels`) need one WebGL context each: browsers keep about 16 per
page, so only the first ``MAX_VIEWS`` trials get 3D views (the tables list all). The plotly
library is embedded once, in the first view; nothing is fetched when the page opens.
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np

from partwarp.bench import Bench, MethodSummary, TrialDetails
from partwarp.objects.base import PartObject
from partwarp.viz.objects import draw_mesh, frame_axes, part_colors
from partwarp.viz.panels import (
    CHILD_SIDE,
    LABELS,
    OBSERVED_GREY,
    PARENT_SIDE,
    demo_panels,
    expert_first,
    row_status,
    scene_figure,
    trial_panels,
)

REPORT_MARKER = '<meta name="generator" content="partwarp demo">'
MAX_VIEWS = 12


def _table(header: Sequence[str], rows: Sequence[tuple[dict[str, str], Sequence[str]]],
           table_id: str) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr" + "".join(f' {k}="{html.escape(v)}"' for k, v in attrs.items()) + ">"
        + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>\n"
        for attrs, cells in rows)
    return f'<table id="{table_id}"><thead><tr>{head}</tr></thead><tbody>\n{body}</tbody></table>'


def _summary_cells(s: MethodSummary) -> list[str]:
    """The success table's cells of one row (method, trials, successes, rate +- s.e., rate
    where the oracle succeeds, rate by the paper's check, median transfer time, failures)."""
    return [LABELS.get(s.method, s.method), str(s.trials), str(s.successes),
            f"{s.rate:.3f} ± {s.standard_error:.3f}",
            "-" if s.rate_solvable is None else f"{s.rate_solvable:.3f}",
            "-" if s.paper_rate is None else f"{s.paper_rate:.3f}",
            "-" if s.median_transfer_s is None else f"{s.median_transfer_s:.2f}",
            ", ".join(f"{k} {v}" for k, v in s.failures.items()) or "-"]


def _trial_rows(trials: Sequence[TrialDetails]) -> list[tuple[dict[str, str], list[str]]]:
    rows = []
    for trial in trials:
        for name, row in trial.rows.items():
            r = row.result
            outcome = "success" if r.success else (
                f"error: {r.error}" if r.failure == "error" else str(r.failure))
            rows.append(({"data-trial": str(r.trial), "data-method": name}, [
                str(r.trial), LABELS.get(name, name), outcome,
                "-" if r.penetration_m is None else f"{r.penetration_m * 1e3:.2f}",
                f"{r.timings['transfer_s']:.2f}" if "transfer_s" in r.timings else "-",
                "-" if r.confidence is None else f"{r.confidence:.2f}"]))
    return rows


_CSS = """body{font-family:system-ui,sans-serif;margin:1.2em 2em;color:#222;max-width:1500px}
table{border-collapse:collapse;margin:.4em 0 1em}td,th{border:1px solid #ccc;padding:2px 8px;
text-align:left;font-size:14px}th{background:#f2f2f2}h1{font-size:22px}h2{font-size:18px;
margin-top:1.4em}.key span{display:inline-block;width:12px;height:12px;margin:0 4px 0 12px;
vertical-align:middle}.note{color:#555;font-size:13px}details{margin:.3em 0}"""


def write_report_html(path: str | Path, bench: Bench, trials: Sequence[TrialDetails],
                      summaries: Sequence[MethodSummary], info: Mapping[str, str],
                      cached: Mapping[str, bool], timings: Mapping[str, float]) -> Path:
    """Write the demo report (task, configuration, versions, date, success and per-trial
    tables, 3D views of the demonstration and of the first ``MAX_VIEWS`` trials)."""
    from partwarp.bench.report import environment

    config = bench.config
    objects = [bench.lessons[0].scene.child, bench.lessons[0].scene.parent]
    colors = part_colors(objects + [o for t in trials for o in (t.scene.child, t.scene.parent)])
    env = {**info, **environment(),
           **{name: version(name) for name in ("trimesh", "plotly", "matplotlib")}}
    views = [(f"Demonstration ({config.task})", scene_figure(demo_panels(bench, colors)))]
    for trial in trials[:MAX_VIEWS]:
        status = ", ".join(f"{LABELS.get(n, n)} {row_status(r)}" for n, r in trial.rows.items())
        views.append((f"Trial {trial.index}: {status}",
                      scene_figure(trial_panels(bench, trial, colors))))
    settings = {**config.to_dict(), **{f"{c} models": "cached" if hit else "trained"
                                       for c, hit in cached.items()},
                **{k: f"{v:.1f} s" for k, v in timings.items()}}
    key = "".join(f'<span style="background:{c}"></span>{html.escape(n)}'
                  for n, c in colors.items())
    key += (f'<span style="background:{PARENT_SIDE}"></span>interaction points on the parent'
            f'<span style="background:{CHILD_SIDE}"></span>on the child'
            f'<span style="background:{OBSERVED_GREY}"></span>observed points')
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">', REPORT_MARKER,
        f"<title>partwarp demo: {html.escape(config.task)}</title><style>{_CSS}</style>",
        "</head><body>",
        f"<h1>partwarp demo: {html.escape(config.task)}, one demonstration, "
        f"{len(trials)} new object{'s' if len(trials) > 1 else ''} "
        f"(<code>{html.escape(config.test_dist)}</code>)</h1>",
        f'<p class="note">{html.escape(env["date"])}. PSW (parts-based shape warping) and IW '
        "(interaction warping, whole objects) learn from the same single demonstration and are "
        "checked in PyBullet on identical trials; trial <i>i</i> is <code>partwarp bench"
        "</code>'s trial <i>i</i>. Drag to rotate, scroll to zoom, hover for names.</p>",
        "<h2>Success</h2>",
        _table(["method", "trials", "successes", "success rate ± s.e.",
                "success where the oracle succeeds", "success by the paper's check",
                "median transfer (s)", "failures"],
               [({"data-method": s.method}, _summary_cells(s)) for s in summaries], "summary"),
    ]
    first = True
    for i, (title, fig) in enumerate(views):
        if i == 1:
            parts += ["<h2>Trials</h2>",
                      _table(["trial", "method", "result", "penetration (mm)", "transfer (s)",
                              "confidence"], _trial_rows(trials), "trials")]
            if len(trials) > MAX_VIEWS:
                parts.append(f'<p class="note">3D views of the first {MAX_VIEWS} trials only '
                             "(browsers keep about 16 3D views per page).</p>")
        parts += [f"<h{2 if i == 0 else 3}>{html.escape(title)}</h{2 if i == 0 else 3}>",
                  f'<p class="key">{key}</p>',
                  fig.to_html(full_html=False, include_plotlyjs=first,
                              config={"displaylogo": False, "responsive": True})]
        first = False
    parts += ["<h2>Configuration</h2>",
              _table(["setting", "value"], [({}, [k, str(v)]) for k, v in settings.items()],
                     "config"),
              "<h2>Versions</h2>",
              _table(["", ""], [({}, [k, str(v)]) for k, v in env.items()], "versions"),
              "</body></html>"]
    path = Path(path)
    path.write_text("\n".join(parts), encoding="utf-8")
    return path


def save_overview_png(path: str | Path, bench: Bench, trials: Sequence[TrialDetails]) -> Path:
    """A PNG: the demonstration, then per trial (the first ``MAX_VIEWS``) the expert's, PSW's
    and IW's placements of the true child next to the true parent, titled with the outcome."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = trials[:MAX_VIEWS]
    scene, demo = bench.lessons[0].scene, bench.lessons[0].demo
    colors = part_colors([o for t in shown for o in (t.scene.child, t.scene.parent)]
                         + [scene.child, scene.parent])
    columns = max(len(t.rows) for t in shown)
    fig = plt.figure(figsize=(3.2 * columns, 3.2 * (len(shown) + 1)))
    ax = fig.add_subplot(len(shown) + 1, columns, 1, projection="3d")
    _draw_pair(ax, scene.child.transformed(demo.transform @ scene.child_pose),
               scene.parent.transformed(scene.parent_pose), colors)
    ax.set_title("demonstration (training objects)", fontsize=9)
    fig.text(0.5 + 0.5 / columns, 1 - 0.5 / (len(shown) + 1),
             f"{bench.config.task}: one demonstration,\nthen one row per new object",
             ha="center", va="center", fontsize=11)
    for r, trial in enumerate(shown, start=1):
        parent = trial.scene.parent.transformed(trial.scene.parent_pose)
        for c, (name, row) in enumerate(expert_first(trial.rows).items()):
            ax = fig.add_subplot(len(shown) + 1, columns, r * columns + c + 1, projection="3d")
            child = None if row.placement is None else trial.scene.child.transformed(
                row.placement @ trial.scene.child_pose)
            _draw_pair(ax, child, parent, colors)
            ax.set_title(f"trial {trial.index} {LABELS.get(name, name)}: {row_status(row)}",
                         fontsize=9, color="#1a7f37" if row.result.success else "#b42318")
    path = Path(path)
    fig.savefig(path, dpi=80, bbox_inches="tight")
    plt.close(fig)
    return path


def _draw_pair(ax: Any, child: PartObject | None, parent: PartObject,
               colors: Mapping[str, str]) -> None:
    """Parent and placed child, framed on both."""
    objects = [o for o in (parent, child) if o is not None]
    for obj in objects:
        for name, part in obj.parts.items():
            draw_mesh(ax, part.mesh, colors[name])
    bounds = np.array([o.mesh().bounds for o in objects])
    frame_axes(ax, bounds[:, 0].min(axis=0), bounds[:, 1].max(axis=0), zoom=1.3)
