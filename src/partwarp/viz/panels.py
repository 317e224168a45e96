"""The report's 3D views: panels of clouds, reconstructions, interaction points, placements
and where the simulator's check left the child (:mod:`partwarp.viz.figure` draws them)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial import cKDTree

from partwarp.bench import ORACLE, Bench, RowDetails, TrialDetails
from partwarp.category import WHOLE
from partwarp.geometry import transform_points
from partwarp.observation import Observation
from partwarp.skill.method import unit_models
from partwarp.skill.selection import describe
from partwarp.viz.figure import MAX_POINTS, Layer, Panel, bounds, subsample

LABELS = {"psw": "PSW", "iw": "IW", ORACLE: "expert (oracle)"}
PARENT_SIDE, CHILD_SIDE = "#000000", "#f5c400"  # interaction points (not in PALETTE)
PENETRATION_RED = "#ff0000"
LIQUID_BLUE = "#1f5fff"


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
                       f"{describe(skill.relations, skill.weights) or 'none'}")
        panel.add_object(parent, colors, "parent", 0.5)
        panel.add_object(final_child, colors, "child at final pose", 0.5)
        for c, p in skill.relations:
            a, b = _unit(child_final, c), _unit(demo.parent, p)
            panel.add_points(subsample(_near(b, a, skill.delta), 300), PARENT_SIDE,
                             f"{c}-{p}: parent points within {skill.delta * 100:.0f} cm",
                             "diamond")
            panel.add_points(subsample(_near(a, b, skill.delta), 300), CHILD_SIDE,
                             f"{c}-{p}: child points within {skill.delta * 100:.0f} cm", "cross")
        panels.append(panel)
    return panels


def trial_panels(bench: Bench, trial: TrialDetails,
                 colors: Mapping[str, str]) -> list[tuple[str, list[Panel]]]:
    """Rows of panels, each with its heading, one column per row of the trial (expert first):
    the observation and each method's fit; the planned placements; where the check left them."""
    how = ("observed" if trial.truth_seen is None
           else f"perceived ({bench.config.segmentation})")
    fits = [_clouds_panel(f"{how}: partial clouds by part", colors, "observed",
                          trial.child_seen, trial.parent_seen)]
    if trial.truth_seen is not None:  # the same points by their true parts, to compare
        fits.append(_clouds_panel("the same points by their true parts", colors, "true",
                                  *trial.truth_seen))
    fits += [_fit_panel(bench, trial, m, colors) for m in bench.config.methods]
    planned, rested = [], []
    for name, row in expert_first(trial.rows).items():
        plan, rest = _placement_panels(bench, trial, name, row, colors)
        plan.frame = rest.frame = _union(bounds(plan), bounds(rest))  # one frame: comparable
        planned.append(plan)
        rested.append(rest)
    return [("What each method saw and fitted: the observed partial clouds; each method's "
             "reconstruction over them (grey) with its warped interaction points", fits),
            ("Planned placements, before physics: the true child at the placed pose; red "
             "points: where it penetrates the parent or the table", planned),
            ("After the simulator's check: where the child came to rest after 2 s of physics "
             "(same frame as the planned placement above)", rested)]


def _clouds_panel(title: str, colors: Mapping[str, str], label: str, child: Observation,
                  parent: Observation) -> Panel:
    panel = Panel(title)
    panel.add_clouds(child.clouds, colors, f"{label} child")
    panel.add_clouds(parent.clouds, colors, f"{label} parent")
    return panel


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
    panel = Panel(f"{label} fit ({unit}), relations: {describe(moved.relations) or 'none'}")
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
