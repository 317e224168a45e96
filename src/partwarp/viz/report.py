"""The demo's report: one self-contained HTML page with interactive 3D views, a PNG overview.

Every 3D view is one plotly scene holding several panels side by side (objects shifted apart,
titles as scene annotations), so a page needs one WebGL context per view: browsers keep about
16 per page, so only the first ``MAX_VIEWS`` trials get 3D views (the tables list all). The
plotly library is embedded once, in the first view; nothing is fetched when the page opens.
Points are subsampled (at most ``MAX_POINTS`` per part cloud), coordinates stored as float32.
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from partwarp.bench import ORACLE, Bench, MethodSummary, RowDetails, TrialDetails
from partwarp.category import WHOLE
from partwarp.geometry import transform_points
from partwarp.objects.base import PartObject
from partwarp.skill.transfer import unit_models
from partwarp.viz.objects import draw_mesh, frame_axes, part_colors

REPORT_MARKER = '<meta name="generator" content="partwarp demo">'
MAX_VIEWS = 12
MAX_POINTS = 1000  # per part cloud (a third as the fits' grey backdrop, half per reconstruction)
LABELS = {"psw": "PSW", "iw": "IW", ORACLE: "expert (oracle)"}
OBSERVED_GREY = "#9a9a9a"
PAGE_WIDTH_PX = 1250  # views are sized to fill this width
PARENT_SIDE, CHILD_SIDE = "#000000", "#f5c400"  # interaction points (not in PALETTE)


@dataclass
class _Layer:
    """A mesh (``faces`` given) or a point cloud, in world coordinates."""

    name: str
    color: str
    points: np.ndarray
    faces: np.ndarray | None = None
    opacity: float = 1.0
    size: float = 2.0
    symbol: str = "circle"


@dataclass
class _Panel:
    """One titled picture of a view: its layers, in world coordinates."""

    title: str
    layers: list[_Layer] = field(default_factory=list)

    def add_object(self, obj: PartObject, colors: Mapping[str, str], label: str,
                   opacity: float = 1.0) -> None:
        for name, part in obj.parts.items():
            self.layers.append(_Layer(f"{label}: {name}", colors[name], part.mesh.vertices,
                                      part.mesh.faces, opacity))

    def add_clouds(self, clouds: Mapping[str, np.ndarray], colors: Mapping[str, str] | None,
                   label: str, size: float = 2.0, opacity: float = 1.0,
                   k: int = MAX_POINTS) -> None:
        """One layer per part, at most ``k`` points each; grey without ``colors``."""
        for name, cloud in clouds.items():
            color = OBSERVED_GREY if colors is None else colors[name]
            self.layers.append(_Layer(f"{label}: {name}", color, _subsample(cloud, k), None,
                                      opacity, size))

    def add_points(self, points: np.ndarray, color: str, label: str, symbol: str) -> None:
        if len(points):
            self.layers.append(_Layer(label, color, points, None, 1.0, 2.5, symbol))


def _subsample(points: np.ndarray, k: int = MAX_POINTS) -> np.ndarray:
    points = np.asarray(points)
    if len(points) <= k:
        return points
    return points[np.random.default_rng(0).choice(len(points), k, replace=False)]


def _status(row: RowDetails) -> str:
    r = row.result
    if r.success:
        return "success"
    if r.failure == "clipping" and r.penetration_m is not None:
        return f"clipping ({r.penetration_m * 1e3:.1f} mm deep)"
    return r.failure or "failed"


def _near(points: np.ndarray, other: np.ndarray, delta: float) -> np.ndarray:
    """The rows of ``points`` within ``delta`` of ``other``."""
    return points[cKDTree(other).query(points, k=1)[0] < delta]


def _unit(clouds: Mapping[str, np.ndarray], unit: str) -> np.ndarray:
    return np.concatenate(list(clouds.values())) if unit == WHOLE else clouds[unit]


def _relation_names(relations: Sequence[tuple[str, str]]) -> str:
    return ", ".join(f"{c}-{p}" for c, p in relations) or "none"


def _demo_panels(bench: Bench, colors: Mapping[str, str]) -> list[list[_Panel]]:
    """The demonstration: start scene, then the final pose with each method's chosen relations
    (the parent points within the skill's contact distance of the child part, and back)."""
    lesson = bench.lessons[0]
    demo, scene = lesson.demo, lesson.scene
    parent = scene.parent.transformed(scene.parent_pose)
    start = _Panel("demonstration: start (training objects)")
    start.add_object(scene.child.transformed(scene.child_pose), colors, "child")
    start.add_object(parent, colors, "parent")
    panels = [start]
    final_child = scene.child.transformed(demo.transform @ scene.child_pose)
    child_final = {n: transform_points(demo.transform, c) for n, c in demo.child.items()}
    for method, skill in lesson.skills.items():
        panel = _Panel(f"final pose, {LABELS.get(method, method)} relations: "
                       f"{_relation_names(skill.relations)}")
        panel.add_object(parent, colors, "parent", 0.5)
        panel.add_object(final_child, colors, "child at final pose", 0.5)
        for c, p in skill.relations:
            a, b = _unit(child_final, c), _unit(demo.parent, p)
            panel.add_points(_subsample(_near(b, a, skill.delta), 300), PARENT_SIDE,
                             f"{c}-{p}: parent points within {skill.delta * 100:.0f} cm",
                             "diamond")
            panel.add_points(_subsample(_near(a, b, skill.delta), 300), CHILD_SIDE,
                             f"{c}-{p}: child points within {skill.delta * 100:.0f} cm", "cross")
        panels.append(panel)
    return [panels]


def _trial_panels(bench: Bench, trial: TrialDetails,
                  colors: Mapping[str, str]) -> list[list[_Panel]]:
    """Top row: the observation and each method's fit; bottom row: every row's placement."""
    scene = trial.scene
    observed = _Panel("observed: partial clouds by part")
    observed.add_clouds(trial.child_clouds, colors, "observed child")
    observed.add_clouds(trial.parent_clouds, colors, "observed parent")
    fits = [observed]
    for method in bench.config.methods:
        fits.append(_fit_panel(bench, trial, method, colors))
    parent = scene.parent.transformed(scene.parent_pose)
    placements = []
    for name, row in _expert_first(trial.rows).items():
        panel = _Panel(f"{LABELS.get(name, name)}: {_status(row)}")
        panel.add_object(parent, colors, "true parent")
        if row.placement is not None:
            panel.add_object(scene.child.transformed(row.placement @ scene.child_pose), colors,
                             "true child at the placed pose", 0.8)
        if row.transfer is not None:
            for label, points, color, symbol in _interaction_points(bench, name, row, True):
                panel.add_points(points, color, label, symbol)
        placements.append(panel)
    return [fits, placements]


def _expert_first(rows: Mapping[str, RowDetails]) -> dict[str, RowDetails]:
    """The oracle's row (the expert on these objects) first, under the observation."""
    return {n: rows[n] for n in sorted(rows, key=lambda n: n != ORACLE)}


def _fit_panel(bench: Bench, trial: TrialDetails, method: str,
               colors: Mapping[str, str]) -> _Panel:
    row, label = trial.rows[method], LABELS.get(method, method)
    moved = row.transfer
    if moved is None:
        panel = _Panel(f"{label} fit: {(row.result.error or 'not run')[:80]}")
        panel.add_clouds({**trial.child_clouds, **trial.parent_clouds}, None, "observed", 1.5)
        return panel
    skill = bench.lessons[row.result.demo].skills[method]
    unit = "whole object" if skill.method.variant == WHOLE else "parts"
    panel = _Panel(f"{label} fit ({unit}), relations: {_relation_names(moved.relations)}")
    panel.add_clouds({**trial.child_clouds, **trial.parent_clouds}, None, "observed", 1.2, 0.5,
                     MAX_POINTS // 3)
    panel.add_clouds(moved.child_fit.part_points(skill.child_model), colors,
                     f"{label} reconstruction (child)", 2.0, k=MAX_POINTS // 2)
    panel.add_clouds(moved.parent_fit.part_points(skill.parent_model), colors,
                     f"{label} reconstruction (parent)", 2.0, k=MAX_POINTS // 2)
    for name, points, color, symbol in _interaction_points(bench, method, row, False):
        panel.add_points(points, color, name, symbol)
    return panel


def _interaction_points(bench: Bench, method: str, row: RowDetails,
                        placed: bool) -> list[tuple[str, np.ndarray, str, str]]:
    """(label, points, colour, symbol) of every used relation's warped interaction points,
    the child's side at the start pose or (``placed``) at the placed pose."""
    skill, moved = bench.lessons[row.result.demo].skills[method], row.transfer
    assert moved is not None
    child_units = unit_models(skill.child_model, skill.method)
    parent_units = unit_models(skill.parent_model, skill.method)
    out = []
    for c, p in moved.relations:
        ip = skill.interactions[(c, p)]
        child = ip.child_points(child_units[c], moved.child_fit.fits[c])
        if placed:
            child = transform_points(moved.placement, child)
        out.append((f"{c}-{p}: interaction points on the parent",
                    ip.parent_points(parent_units[p], moved.parent_fit.fits[p]), PARENT_SIDE,
                    "diamond"))
        out.append((f"{c}-{p}: interaction points on the child", child, CHILD_SIDE, "cross"))
    return out


def _scene_figure(rows: list[list[_Panel]]) -> Any:
    """One plotly figure, one scene: the panels in a grid of equal slots, each panel's content
    shifted into its slot, seen along -x (world y runs left to right, as the child's and the
    parent's start places lie) with an orthographic camera, so panels compare at one scale."""
    import plotly.graph_objects as go

    boxes = [[_bounds(p) for p in row] for row in rows]
    slot = max(float(hi[1] - lo[1]) for row in boxes for lo, hi in row)
    step = 1.3 * slot
    columns = max(len(row) for row in rows)
    fig, annotations, extent = go.Figure(), [], []
    top = 0.0
    for row, row_boxes in zip(rows, boxes, strict=True):
        height_m = max(float(hi[2] - lo[2]) for lo, hi in row_boxes)
        base = top - height_m
        for j, (panel, (lo, hi)) in enumerate(zip(row, row_boxes, strict=True)):
            centre = (j - (columns - 1) / 2) * step
            shift = np.array([-(lo[0] + hi[0]) / 2, centre - (lo[1] + hi[1]) / 2,
                              base - lo[2]])
            for layer in panel.layers:
                fig.add_trace(_trace(layer, shift))
            extent += [lo + shift, hi + shift]
            title = np.array([0.0, centre, base + height_m + 0.12 * slot])
            annotations.append({"x": title[0], "y": title[1], "z": title[2],
                                "text": panel.title, "showarrow": False, "font": {"size": 13}})
            extent.append(title + [0.0, 0.0, 0.1 * slot])
        top = base - 0.3 * slot
    lo, hi = np.min(extent, axis=0), np.max(extent, axis=0)
    span = hi - lo
    height = int(np.clip(PAGE_WIDTH_PX * span[2] / span[1], 320, 1100))
    # plotly's orthographic camera draws one unit of the box's aspect ratio as half the view's
    # height (the eye's distance does not zoom): scale the box so the content fills the view
    scale = 1.8 * min(PAGE_WIDTH_PX / (span[1] * height), 1 / span[2])
    axes = {f"{a}axis": {"visible": False, "range": [lo[i], hi[i]]} for i, a in enumerate("xyz")}
    fig.update_layout(
        scene={**axes, "aspectmode": "manual", "annotations": annotations,
               "aspectratio": dict(zip("xyz", (scale * span).tolist(), strict=True)),
               "camera": {"eye": {"x": 2.0, "y": 0.0, "z": 0.5},
                          "up": {"x": 0.0, "y": 0.0, "z": 1.0},
                          "projection": {"type": "orthographic"}}},
        showlegend=False, margin={"l": 0, "r": 0, "t": 0, "b": 0}, paper_bgcolor="white",
        height=height)
    return fig


def _bounds(panel: _Panel) -> tuple[np.ndarray, np.ndarray]:
    points = np.concatenate([layer.points for layer in panel.layers])
    return points.min(axis=0), points.max(axis=0)


def _trace(layer: _Layer, shift: np.ndarray) -> Any:
    import plotly.graph_objects as go

    xyz = (np.asarray(layer.points) + shift).astype(np.float32)
    common = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "name": layer.name,
              "hoverinfo": "name", "opacity": layer.opacity}
    if layer.faces is not None:
        f = np.asarray(layer.faces, dtype=np.int32)
        return go.Mesh3d(**common, i=f[:, 0], j=f[:, 1], k=f[:, 2], color=layer.color,
                         flatshading=True, lighting={"ambient": 0.55, "diffuse": 0.7})
    return go.Scatter3d(**common, mode="markers",
                        marker={"size": layer.size, "color": layer.color,
                                "symbol": layer.symbol, "line": {"width": 0}})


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
    views = [(f"Demonstration ({config.task})", _scene_figure(_demo_panels(bench, colors)))]
    for trial in trials[:MAX_VIEWS]:
        status = ", ".join(f"{LABELS.get(n, n)} {_status(r)}" for n, r in trial.rows.items())
        views.append((f"Trial {trial.index}: {status}",
                      _scene_figure(_trial_panels(bench, trial, colors))))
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
        for c, (name, row) in enumerate(_expert_first(trial.rows).items()):
            ax = fig.add_subplot(len(shown) + 1, columns, r * columns + c + 1, projection="3d")
            child = None if row.placement is None else trial.scene.child.transformed(
                row.placement @ trial.scene.child_pose)
            _draw_pair(ax, child, parent, colors)
            ax.set_title(f"trial {trial.index} {LABELS.get(name, name)}: {_status(row)}",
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
