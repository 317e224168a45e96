"""The demo's report: one self-contained HTML page with interactive 3D views, a PNG overview.

Every panel is its own 3D view (:mod:`partwarp.viz.page` draws them as they come into sight,
plotly's library embedded once, nothing fetched when the page opens). The first ``MAX_VIEWS``
trials get views, which keeps the page small; the tables list all.
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np

from partwarp.bench import Bench, MethodSummary, TrialDetails
from partwarp.bench.pour import IN_MUG_SHARE
from partwarp.bench.pour import TURN_DEG as POUR_TURN_DEG
from partwarp.bench.success import (
    FLIP_RAISE_M,
    HOLD_STEPS,
    MAX_NORMAL_FORCE_N,
    MAX_PENETRATION_M,
)
from partwarp.objects.base import PartObject
from partwarp.sim.world import TIME_STEP
from partwarp.viz.figure import OBSERVED_GREY, panel_figure
from partwarp.viz.objects import draw_mesh, frame_axes, part_colors
from partwarp.viz.page import grid_html, key_html, page_html, row_head, view_html
from partwarp.viz.panels import (
    CHILD_SIDE,
    LABELS,
    PARENT_SIDE,
    PENETRATION_RED,
    demo_panels,
    expert_first,
    row_status,
    trial_panels,
)

REPORT_MARKER = '<meta name="generator" content="partwarp demo">'
MAX_VIEWS = 12

_HOLD_S = HOLD_STEPS * TIME_STEP
GLOSSARY = {
    "success": "the placement passes all three stages of the simulator's check below.",
    "clipping": f"at the planned pose the child goes more than {MAX_PENETRATION_M * 1e3:g} mm "
                "into the parent (or the table), or one simulation step later the contact force "
                f"on it exceeds {MAX_NORMAL_FORCE_N:g} N: a real object could not be put there. "
                "The penetration column gives the deepest contact; the red points in the "
                "planned views show where.",
    "fell_off": f"released and simulated for {_HOLD_S:g} s, the child no longer touches the "
                "parent.",
    "touches_table / touches_floor": f"after the {_HOLD_S:g} s the child still touches the "
                                     "parent but also the table (or the floor).",
    "stuck_upside_down": "with the parent turned upside down (raised "
                         f"{FLIP_RAISE_M * 100:g} cm, no friction), the child does not come off: "
                         "it is locked into or through the parent (R-NDF's test).",
    "no_pour / spilled / mug_tipped": "pouring tasks: the vessel, held at the placed pose, is "
                                      f"turned {POUR_TURN_DEG:g} degrees about its spout's tip; "
                                      "no liquid left it, or less than "
                                      f"{IN_MUG_SHARE:.0%} of what left landed in the mug, or "
                                      "the mug was knocked over. The blue points are the drops.",
    "error": "the method raised an exception; the trial table gives the message.",
    "confidence": "how well the transferred interaction points agree at the final pose: "
                  "exp(-residual / 5 mm), from 0 to 1 (1: they meet exactly).",
    "oracle (expert)": "the expert's own placement on the test objects, computed from their "
                       "true shapes and task frames, as the demonstration was: a reference for "
                       "what is possible. \"Success where the oracle succeeds\" counts only "
                       "the trials the expert itself passes.",
    "the paper's check": "the same check with clipping judged by the contact force alone, as "
                         "in the paper (Thompson, Biza & Konidaris); it lets a light child pass "
                         "that overlaps the parent deeply. Given for comparison with its "
                         "numbers.",
    "train / wide": "parameter distributions of the built-in objects: models and the "
                    "demonstration use train objects; test objects are drawn from wide, whose "
                    "ranges go well outside train (partwarp objects families lists them).",
    "PSW / IW": "parts-based shape warping (a shape model per part: cup, handle; peg, trunk) "
                "and interaction warping (one model of the whole object).",
    "relations": "the child part - parent part pairs a skill uses (e.g. handle-peg), chosen "
                 "from the demonstration; their interaction points are the parts' points "
                 "close to each other at the demonstrated pose.",
}


def _table(header: Sequence[str], rows: Sequence[tuple[dict[str, str], Sequence[str]]],
           table_id: str) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr" + "".join(f' {k}="{html.escape(v)}"' for k, v in attrs.items()) + ">"
        + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>\n"
        for attrs, cells in rows)
    return f'<table id="{table_id}"><thead><tr>{head}</tr></thead><tbody>\n{body}</tbody></table>'


def setting_text(value: Any) -> str:
    """A configuration value as a person reads it: lists joined, no objects given as
    "built-in", yes/no."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, Mapping):
        return ", ".join(f"{k}: {v}" for k, v in value.items()) or "built-in"
    if isinstance(value, list | tuple):
        return ", ".join(LABELS.get(str(v), str(v)) for v in value) or "none"
    return str(value)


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


def _views(bench: Bench, trials: Sequence[TrialDetails], colors: Mapping[str, str],
           key: str) -> list[str]:
    """The demonstration's views, then each shown trial's, a grid each."""
    demo = demo_panels(bench, colors)
    parts = [f"<h2>Demonstration ({html.escape(bench.config.task)})</h2>", key,
             grid_html([view_html(panel_figure(p), p.title) for p in demo], len(demo))]
    for trial in trials[:MAX_VIEWS]:
        status = ", ".join(f"{LABELS.get(n, n)} {row_status(r)}"
                           for n, r in expert_first(trial.rows).items())
        rows = trial_panels(bench, trial, colors)
        cells = [c for head, panels in rows
                 for c in [row_head(head)] + [view_html(panel_figure(p), p.title)
                                               for p in panels]]
        parts += [f'<h3 id="trial-{trial.index}">Trial {trial.index}: {html.escape(status)}</h3>',
                  grid_html(cells, max(len(panels) for _, panels in rows))]
    if len(trials) > MAX_VIEWS:
        parts.append(f'<p class="note">3D views of the first {MAX_VIEWS} trials only (the '
                     "page stays small); the trial table lists every trial.</p>")
    return parts


def write_report_html(path: str | Path, bench: Bench, trials: Sequence[TrialDetails],
                      summaries: Sequence[MethodSummary], info: Mapping[str, str],
                      cached: Mapping[str, bool], timings: Mapping[str, float]) -> Path:
    """Write the demo report (task, success and per-trial tables, a glossary, 3D views of the
    demonstration and of the first ``MAX_VIEWS`` trials, configuration, versions, date)."""
    from partwarp.bench.report import environment

    config = bench.config
    objects = [bench.lessons[0].scene.child, bench.lessons[0].scene.parent]
    colors = part_colors(objects + [o for t in trials for o in (t.scene.child, t.scene.parent)])
    env = {**info, **environment(),
           **{name: version(name) for name in ("trimesh", "plotly", "matplotlib")}}
    settings = {**{k: setting_text(v) for k, v in config.to_dict().items()},
                **{f"{c} models": "read from the cache" if hit else "trained"
                   for c, hit in cached.items()},
                **{k: f"{v:.1f} s" for k, v in timings.items()}}
    key = key_html({**colors, "interaction points on the parent": PARENT_SIDE,
                    "on the child": CHILD_SIDE, "observed points": OBSERVED_GREY,
                    "penetration": PENETRATION_RED})
    glossary = "".join(f"<dt>{html.escape(term)}</dt><dd>{html.escape(text)}</dd>"
                       for term, text in GLOSSARY.items())
    body = [
        f"<h1>partwarp demo: {html.escape(config.task)}, one demonstration, "
        f"{len(trials)} new object{'s' if len(trials) > 1 else ''} "
        f"(<code>{html.escape(config.test_dist)}</code>)</h1>",
        f'<p class="note">{html.escape(env["date"])}. PSW (parts-based shape warping) and IW '
        "(interaction warping, whole objects) learn from the same single demonstration and are "
        "checked in PyBullet on identical trials; trial <i>i</i> is <code>partwarp bench"
        "</code>'s trial <i>i</i>. Each 3D view turns on its own: drag to rotate, scroll to "
        "zoom, double-click to reset, hover for names. Terms are explained under "
        '<a href="#glossary">Glossary</a>.</p>',
        "<h2>Success</h2>",
        _table(["method", "trials", "successes", "success rate ± s.e.",
                "success where the oracle succeeds", "success by the paper's check",
                "median transfer (s)", "failures"],
               [({"data-method": s.method}, _summary_cells(s)) for s in summaries], "summary"),
        "<h2>Trials</h2>",
        _table(["trial", "method", "result", "penetration (mm)", "transfer (s)", "confidence"],
               _trial_rows(trials), "trials"),
        *_views(bench, trials, colors, key),
        '<h2 id="glossary">Glossary</h2>', f'<dl id="terms">{glossary}</dl>',
        "<h2>Configuration</h2>",
        _table(["setting", "value"], [({}, [k, v]) for k, v in settings.items()], "config"),
        "<h2>Versions</h2>",
        _table(["item", "version or value"], [({}, [k, str(v)]) for k, v in env.items()],
               "versions")]
    path = Path(path)
    path.write_text(page_html(f"partwarp demo: {config.task}", body, REPORT_MARKER),
                    encoding="utf-8")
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
