"""The report's 3D views: panels of clouds, reconstructions and interaction points, each
trial's or the demonstration's panels side by side in one plotly scene.

Every 3D view is one plotly scene holding several panels (objects shifted apart, titles as
scene annotations), so a page needs one WebGL context per view. Points are subsampled (at most
``MAX_POINTS`` per part cloud), coordinates stored as float32.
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
PAGE_WIDTH_PX = 1250  # views are sized to fill this width
PARENT_SIDE, CHILD_SIDE = "#000000", "#f5c400"  # interaction points (not in PALETTE)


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


@dataclass
class Panel:
    """One titled picture of a view: its layers, in world coordinates."""

    title: str
    layers: list[Layer] = field(default_factory=list)

    def add_object(self, obj: PartObject, colors: Mapping[str, str], label: str,
                   opacity: float = 1.0) -> None:
        for name, part in obj.parts.items():
            self.layers.append(Layer(f"{label}: {name}", colors[name], part.mesh.vertices,
                                      part.mesh.faces, opacity))

    def add_clouds(self, clouds: Mapping[str, np.ndarray], colors: Mapping[str, str] | None,
                   label: str, size: float = 2.0, opacity: float = 1.0,
                   k: int = MAX_POINTS) -> None:
        """One layer per part, at most ``k`` points each; grey without ``colors``."""
        for name, cloud in clouds.items():
            color = OBSERVED_GREY if colors is None else colors[name]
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


def demo_panels(bench: Bench, colors: Mapping[str, str]) -> list[list[Panel]]:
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
        panel = Panel(f"final pose, {LABELS.get(method, method)} relations: "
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


def trial_panels(bench: Bench, trial: TrialDetails,
                  colors: Mapping[str, str]) -> list[list[Panel]]:
    """Top row: the observation and each method's fit; bottom row: every row's placement."""
    scene = trial.scene
    observed = Panel("observed: partial clouds by part")
    observed.add_clouds(trial.child_seen.clouds, colors, "observed child")
    observed.add_clouds(trial.parent_seen.clouds, colors, "observed parent")
    fits = [observed]
    for method in bench.config.methods:
        fits.append(_fit_panel(bench, trial, method, colors))
    parent = scene.parent.transformed(scene.parent_pose)
    placements = []
    for name, row in expert_first(trial.rows).items():
        panel = Panel(f"{LABELS.get(name, name)}: {row_status(row)}")
        panel.add_object(parent, colors, "true parent")
        if row.placement is not None:
            panel.add_object(scene.child.transformed(row.placement @ scene.child_pose), colors,
                             "true child at the placed pose", 0.8)
        if row.transfer is not None:
            for label, points, color, symbol in _interaction_points(bench, name, row, True):
                panel.add_points(points, color, label, symbol)
        placements.append(panel)
    return [fits, placements]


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


def scene_figure(rows: list[list[Panel]]) -> Any:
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


def _bounds(panel: Panel) -> tuple[np.ndarray, np.ndarray]:
    points = np.concatenate([layer.points for layer in panel.layers])
    return points.min(axis=0), points.max(axis=0)


def _trace(layer: Layer, shift: np.ndarray) -> Any:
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
