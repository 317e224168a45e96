"""The report's 3D views: panels of clouds, reconstructions, interaction points, placements
and where the simulator's check left the child, one plotly figure (one scene) per panel.

Points are subsampled (at most ``MAX_POINTS`` per part cloud), coordinates stored as float32.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from partwarp.bench import ORACLE, Bench, RowDetails, TrialDetails
from partwarp.category import WHOLE
from partwarp.geometry import transform_points
from partwarp.objects.base import PartObject
from partwarp.skill.method import unit_models

MAX_POINTS = 1000  # per part cloud (a third as the fits' grey backdrop, half per reconstruction)
LABELS = {"psw": "PSW", "iw": "IW", ORACLE: "expert (oracle)"}
OBSERVED_GREY = "#9a9a9a"
PARENT_SIDE, CHILD_SIDE = "#000000", "#f5c400"  # interaction points (not in PALETTE)
PENETRATION_RED = "#ff0000"
LIQUID_BLUE = "#1f5fff"


@dataclass
class Layer:
    """A mesh (``faces`` given) or a point cloud, in world coordinates."""

    name: str
    color: str
    points: np.ndarray
    faces: np.ndarray | None = None
    opacity: float = 1.0
    size: float = 2.0
    symbol: str = "circle"
    hover: list[str] | None = None  # one line per point (default: the name)


@dataclass
class Panel:
    """One titled picture: its layers, in world coordinates; ``frame``: the (lo, hi) box to
    show (default: the layers' bounds), shared by panels to be compared."""

    title: str
    layers: list[Layer] = field(default_factory=list)
    frame: tuple[np.ndarray, np.ndarray] | None = None

    def add_object(self, obj: PartObject, colors: Mapping[str, str], label: str,
                   opacity: float = 1.0) -> None:
        for name, part in obj.parts.items():
            self.layers.append(Layer(f"{label}: {name}", colors[name], part.mesh.vertices,
                                      part.mesh.faces, opacity))

    def add_clouds(self, clouds: Mapping[str, np.ndarray], colors: Mapping[str, str] | None,
                   label: str, size: float = 2.0, opacity: float = 1.0,
                   k: int = MAX_POINTS) -> None:
        """One layer per part, at most ``k`` points each; grey without ``colors`` or for a part
        they lack (perception's ``other``)."""
        for name, cloud in clouds.items():
            color = OBSERVED_GREY if colors is None else colors.get(name, OBSERVED_GREY)
            self.layers.append(Layer(f"{label}: {name}", color, _subsample(cloud, k), None,
                                      opacity, size))

    def add_points(self, points: np.ndarray, color: str, label: str, symbol: str) -> None:
        if len(points):
            self.layers.append(Layer(label, color, points, None, 1.0, 2.5, symbol))


def _subsample(points: np.ndarray, k: int = MAX_POINTS) -> np.ndarray:
    points = np.asarray(points)
    if len(points) <= k:
        return points
    return points[np.random.default_rng(0).choice(len(points), k, replace=False)]


def row_status(row: RowDetails) -> str:
    r = row.result
    if r.success:
        return "success"
    if r.failure == "clipping" and r.penetration_m is not None:
        return f"clipping ({r.penetration_m * 1e3:.1f} mm deep)"
    return r.failure or "failed"


def _near(points: np.ndarray, other: np.ndarray, delta: float) -> np.ndarray:
    """The rows of ``points`` within ``delta`` of ``other``."""
    return points[cKDTree(other).query(points, k=1)[0] < delta]


def _seen(trial: TrialDetails) -> dict[str, np.ndarray]:
    """Every observed cloud of a trial, child's and parent's (names prefixed apart)."""
    return {**{f"child {n}": c for n, c in trial.child_seen.clouds.items()},
            **{f"parent {n}": c for n, c in trial.parent_seen.clouds.items()}}


def _unit(clouds: Mapping[str, np.ndarray], unit: str) -> np.ndarray:
    return np.concatenate(list(clouds.values())) if unit == WHOLE else clouds[unit]


def _relation_names(relations: Sequence[tuple[str, str]]) -> str:
    return ", ".join(f"{c}-{p}" for c, p in relations) or "none"


def demo_panels(bench: Bench, colors: Mapping[str, str]) -> list[Panel]:
    """The demonstration: start scene, then the final pose with each method's chosen relations
    (the parent points within the skill's contact distance of the child part, and back)."""
    lesson = bench.lessons[0]
    demo, scene = lesson.demo, lesson.scene
    parent = scene.parent.transformed(scene.parent_pose)
    start = Panel("demonstration: start (training objects)")
    start.add_object(scene.child.transformed(scene.child_pose), colors, "child")
    start.add_object(parent, colors, "parent")
    panels = [start]
    final_child = scene.child.transformed(demo.transform @ scene.child_pose)
    child_final = {n: transform_points(demo.transform, c) for n, c in demo.child.items()}
    for method, skill in lesson.skills.items():
        panel = Panel(f"expert's placement, {LABELS.get(method, method)} relations: "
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
    return panels


def trial_panels(bench: Bench, trial: TrialDetails,
                 colors: Mapping[str, str]) -> list[tuple[str, list[Panel]]]:
    """Rows of panels, each with its heading, one column per row of the trial (expert first):
    the observation and each method's fit; the planned placements; where the check left them."""
    segmentation = bench.config.segmentation
    observed = Panel("observed: partial clouds by part" if trial.truth_seen is None
                     else f"perceived ({segmentation}): partial clouds by part")
    observed.add_clouds(trial.child_seen.clouds, colors, "observed child")
    observed.add_clouds(trial.parent_seen.clouds, colors, "observed parent")
    truth = []
    if trial.truth_seen is not None:  # the same points by their true parts, to compare
        truth = [Panel("the same points by their true parts")]
        for side, seen in zip(("child", "parent"), trial.truth_seen, strict=True):
            truth[0].add_clouds(seen.clouds, colors, f"true {side}")
    fits = [observed, *truth] + [_fit_panel(bench, trial, m, colors)
                                 for m in bench.config.methods]
    planned, rested = [], []
    for name, row in expert_first(trial.rows).items():
        plan, rest = _placement_panels(bench, trial, name, row, colors)
        plan.frame = rest.frame = _union(_bounds(plan), _bounds(rest))  # one frame: comparable
        planned.append(plan)
        rested.append(rest)
    return [("What each method saw and fitted: the observed partial clouds; each method's "
             "reconstruction over them (grey) with its warped interaction points", fits),
            ("Planned placements, before physics: the true child at the placed pose; red "
             "points: where it penetrates the parent or the table", planned),
            ("After the simulator's check: where the child came to rest after 2 s of physics "
             "(same frame as the planned placement above)", rested)]


def _placement_panels(bench: Bench, trial: TrialDetails, name: str, row: RowDetails,
                      colors: Mapping[str, str]) -> tuple[Panel, Panel]:
    """The row's planned placement (with its penetrating contacts) and the child at rest."""
    scene, label, outcome = trial.scene, LABELS.get(name, name), row.outcome
    parent = scene.parent.transformed(scene.parent_pose)
    plan = Panel(f"{label}, planned: {row_status(row)}")
    plan.add_object(parent, colors, "true parent")
    if row.placement is not None:
        plan.add_object(scene.child.transformed(row.placement @ scene.child_pose), colors,
                        "true child at the placed pose", 0.8)
    if row.transfer is not None:
        for text, points, color, symbol in _interaction_points(bench, name, row, True):
            plan.add_points(points, color, text, symbol)
    if outcome is None or outcome.rest_pose is None or row.placement is None:
        rest = Panel(f"{label}, after physics: not checked ({row_status(row)})")
        rest.add_object(parent, colors, "true parent")
        return plan, rest
    if len(outcome.penetrations):
        plan.layers.append(Layer("penetrating contacts", PENETRATION_RED,
                                 outcome.penetrations[:, :3], size=8.0, symbol="circle",
                                 hover=[f"penetration {d * 1e3:.1f} mm"
                                        for d in outcome.penetrations[:, 3]]))
    moved = float(np.linalg.norm(outcome.rest_pose[:3, 3]
                                 - (row.placement @ scene.child_pose)[:3, 3]))
    # the physics' verdict: paper_failure is the hold and upside-down stages' (or the force's)
    if outcome.poured is not None:
        physics = (f"{outcome.failure or 'pours into the mug'}, {outcome.poured:.0%} poured, "
                   f"{outcome.spilled:.0%} of it spilled")
    elif outcome.paper_failure == "contact_force":
        physics = f"pushed out ({outcome.normal_force_n:.0f} N), the check stopped after one step"
    else:
        physics = f"{outcome.paper_failure or 'stays on'}, moved {moved * 1e3:.0f} mm"
    rest = Panel(f"{label}, after physics: {physics}")
    rest.add_object(parent if outcome.parent_rest_pose is None else
                    scene.parent.transformed(outcome.parent_rest_pose), colors, "parent at rest")
    rest.add_object(scene.child.transformed(outcome.rest_pose), colors, "child at rest")
    if outcome.drops is not None and len(outcome.drops):
        rest.layers.append(Layer("the liquid's drops where they came to rest", LIQUID_BLUE,
                                 outcome.drops, size=4.0))
    return plan, rest


def _union(*boxes: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    return (np.min([lo for lo, _ in boxes], axis=0), np.max([hi for _, hi in boxes], axis=0))


def expert_first(rows: Mapping[str, RowDetails]) -> dict[str, RowDetails]:
    """The oracle's row (the expert on these objects) first, under the observation."""
    return {n: rows[n] for n in sorted(rows, key=lambda n: n != ORACLE)}


def _fit_panel(bench: Bench, trial: TrialDetails, method: str,
               colors: Mapping[str, str]) -> Panel:
    row, label = trial.rows[method], LABELS.get(method, method)
    moved = row.transfer
    if moved is None:
        panel = Panel(f"{label} fit: {(row.result.error or 'not run')[:80]}")
        panel.add_clouds(_seen(trial), None, "observed", 1.5)
        return panel
    skill = bench.lessons[row.result.demo].skills[method]
    unit = "whole object" if skill.method.variant == WHOLE else "parts"
    panel = Panel(f"{label} fit ({unit}), relations: {_relation_names(moved.relations)}")
    panel.add_clouds(_seen(trial), None, "observed", 1.2, 0.5, MAX_POINTS // 3)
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


def panel_figure(panel: Panel) -> Any:
    """One plotly figure, one scene: the panel framed on ``panel.frame`` (else its content),
    axes hidden, seen along -x (world y runs left to right, as the child's and the parent's
    start places lie) with an orthographic camera; the figure takes its element's size."""
    import plotly.graph_objects as go

    lo, hi = panel.frame if panel.frame is not None else _bounds(panel)
    pad = 0.05 * float((hi - lo).max())
    lo, hi = lo - pad, hi + pad
    span = hi - lo
    axes = {f"{a}axis": {"visible": False, "range": [lo[i], hi[i]]} for i, a in enumerate("xyz")}
    fig = go.Figure([_trace(layer) for layer in panel.layers])
    # plotly's orthographic camera draws one unit of the box's aspect ratio as half the view's
    # height (the eye's distance does not zoom): the largest side 1.6 fits a 4:3 view
    fig.update_layout(
        scene={**axes, "aspectmode": "manual",
               "aspectratio": dict(zip("xyz", (1.6 * span / span.max()).tolist(), strict=True)),
               "camera": {"eye": {"x": 2.0, "y": 0.0, "z": 0.5},
                          "up": {"x": 0.0, "y": 0.0, "z": 1.0},
                          "projection": {"type": "orthographic"}}},
        showlegend=False, margin={"l": 0, "r": 0, "t": 0, "b": 0}, paper_bgcolor="white",
        autosize=True)
    return fig


def _bounds(panel: Panel) -> tuple[np.ndarray, np.ndarray]:
    points = np.concatenate([layer.points for layer in panel.layers])
    return points.min(axis=0), points.max(axis=0)


def _trace(layer: Layer) -> Any:
    import plotly.graph_objects as go

    xyz = np.asarray(layer.points).astype(np.float32)
    common = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "name": layer.name,
              "opacity": layer.opacity}
    common.update({"hoverinfo": "name"} if layer.hover is None else
                  {"hovertext": layer.hover, "hoverinfo": "text"})
    if layer.faces is not None:
        f = np.asarray(layer.faces, dtype=np.int32)
        return go.Mesh3d(**common, i=f[:, 0], j=f[:, 1], k=f[:, 2], color=layer.color,
                         flatshading=True, lighting={"ambient": 0.55, "diffuse": 0.7})
    return go.Scatter3d(**common, mode="markers",
                        marker={"size": layer.size, "color": layer.color,
                                "symbol": layer.symbol, "line": {"width": 0}})
