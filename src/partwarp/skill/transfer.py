"""Transferring a skill to new objects: fit them, turn every kept relation into a relative
pose, fit the final pose (and settle it, for resting placements)."""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from partwarp.category import CategoryModel
from partwarp.conventions import Mode, RandomLike, as_generator
from partwarp.geometry import kabsch, transform_points
from partwarp.object_fit import ObjectFit, fit_object
from partwarp.observation import Observation, as_observation
from partwarp.skill.interaction import (
    InteractionPoints,
    reconstructions,
)
from partwarp.skill.learned import Skill
from partwarp.skill.method import Method, unit_clouds, unit_models
from partwarp.skill.part_map import PartMap
from partwarp.skill.placement import (
    Clearance,
    Placement,
    backed_off,
    fit_placement,
    settle,
)
from partwarp.skill.selection import Pair, RelationSet
from partwarp.warp import FitOptions, ShapeModel

BACK_OFF_M = 0.05  # pre-placement distance against the approach direction


@dataclass(frozen=True, eq=False)
class Transfer:
    """The result of :func:`transfer`.

    ``placement`` (4, 4): A' start -> placed (``x_placed = placement @ x_start``);
    ``pre_placement`` (4, 4): the same, backed off ``BACK_OFF_M`` against the approach;
    ``relative_poses``: relation -> (4, 4) that relation's own placement; ``child_points`` /
    ``parent_points``: unit -> (N, 3) reconstructions, the child's at the placed pose;
    ``fit_costs``: ``"child/<unit>"`` / ``"parent/<unit>"`` -> fit cost; ``residual_m`` and
    ``confidence``: of the final pose fit (:mod:`partwarp.skill.placement`); ``settled_m``:
    how far the guarded approach stopped short of that fit (0 when its way was clear);
    ``timings`` (s).
    """

    placement: np.ndarray
    pre_placement: np.ndarray
    relations: RelationSet
    relative_poses: Mapping[Pair, np.ndarray]
    child_fit: ObjectFit
    parent_fit: ObjectFit
    child_points: Mapping[str, np.ndarray]
    parent_points: Mapping[str, np.ndarray]
    fit_costs: Mapping[str, float]
    residual_m: float
    confidence: float
    settled_m: float
    timings: Mapping[str, float]


def fit_units(model: CategoryModel, seen: Observation, method: Method, mode: Mode,
              rng: np.random.Generator, options: FitOptions | None) -> ObjectFit:
    """Fit the method's units of one object, with ``options`` or else the method's own."""
    return fit_object(model, seen, mode=mode, variant=method.variant, rng=rng,
                      options=options or method.fit)


def _point_pairs(interactions: Mapping[Pair, InteractionPoints],
                 child_units: Mapping[str, ShapeModel], parent_units: Mapping[str, ShapeModel],
                 relations: RelationSet, child_fit: ObjectFit, parent_fit: ObjectFit
                 ) -> dict[Pair, tuple[np.ndarray, np.ndarray]]:
    """Relation -> its warped child-side and parent-side interaction points, (n, 3) each, world;
    relations whose parts the observation lacks are left out."""
    pairs = {}
    for c, p in relations:
        if c in child_fit.fits and p in parent_fit.fits:
            ip = interactions[(c, p)]
            pairs[(c, p)] = (ip.child_points(child_units[c], child_fit.fits[c]),
                             ip.parent_points(parent_units[p], parent_fit.fits[p]))
    return pairs


def place_relations(skill_parts: tuple[Mapping[Pair, InteractionPoints], Mapping[str, ShapeModel],
                              Mapping[str, ShapeModel]],
           relations: RelationSet, child_fit: ObjectFit, parent_fit: ObjectFit,
           observed: Mapping[str, np.ndarray], rng: np.random.Generator, *,
           surface_weight: float, clearance_weight: float = 0.0,
           weights: Sequence[float] | None = None) -> tuple[Placement, dict[Pair, np.ndarray]]:
    """The final pose fitted to ``relations`` (:func:`fit_placement`, the surfaces weighing
    ``surface_weight``, the parent points kept clear of the child with ``clearance_weight``
    where their gaps are known), and each relation's own pose (the Kabsch alignment of its
    points alone). ``weights``: the relations' (aligned with ``relations``; each child part's
    surface then weighs as its relations), or None: the same for each, the surfaces by their
    points (skill files before version 5)."""
    interactions, child_units = skill_parts[0], skill_parts[1]
    pairs = _point_pairs(*skill_parts, relations, child_fit, parent_fit)
    if not pairs:
        raise ValueError(f"none of the relations {relations} can be used: the observation lacks "
                         f"their parts (child missing {child_fit.missing}, parent missing "
                         f"{parent_fit.missing})")
    poses = {r: kabsch(*pair) for r, pair in pairs.items()}
    surfaces = reconstructions(child_fit.fits, child_units)
    targets: dict[str, list[np.ndarray]] = {}
    for (c, _), T in poses.items():
        targets.setdefault(c, []).append(transform_points(T, surfaces[c]))
    gapped = [r for r in pairs if interactions[r].gaps is not None]
    clearance = Clearance(np.concatenate(list(surfaces.values())),
                          np.concatenate([pairs[r][1] for r in gapped]),
                          np.concatenate([interactions[r].gaps for r in gapped]),
                          clearance_weight) if clearance_weight > 0 and gapped else None
    weight = dict(zip(relations, weights, strict=True)) if weights is not None else None
    shares = None if weight is None else {
        c: sum(weight[r] for r in pairs if r[0] == c) for c in targets}
    placement = fit_placement(observed, {c: np.concatenate(t) for c, t in targets.items()},
                              list(pairs.values()), list(poses.values()), rng,
                              weights=None if weight is None else [weight[r] for r in pairs],
                              part_shares=shares, surface_weight=surface_weight,
                              clearance=clearance)
    return placement, poses


def transfer(skill: Skill, child: Observation | Mapping[str, np.ndarray],
             parent: Observation | Mapping[str, np.ndarray], *, rng: RandomLike = 0,
             options: FitOptions | None = None, part_map: PartMap | None = None) -> Transfer:
    """Place a new child A' relative to a new parent B', each given by its observation (or
    just its segmented start clouds, world frame); ``options`` replace the method's fit
    settings (``skill.method.fit``); ``part_map``: the child is of another category than the
    skill's, its parts given as the skill's (:mod:`partwarp.skill.part_map`)."""
    start = time.perf_counter()
    rng = as_generator(rng)
    method = skill.method
    child, parent = as_observation(child), as_observation(parent)
    if part_map is not None:
        child = part_map.apply(child, skill.child_model.part_names, category="child")
    child_fit = fit_units(skill.child_model, child, method, skill.mode, rng, options)
    parent_fit = fit_units(skill.parent_model, parent, method, skill.parent_mode, rng, options)
    fitted = time.perf_counter()
    child_units = unit_models(skill.child_model, method)
    parent_units = unit_models(skill.parent_model, method)
    placement, poses = place_relations((skill.interactions, child_units, parent_units),
                                       skill.relations, child_fit, parent_fit,
                                       unit_clouds(child.clouds, method), rng,
                                       surface_weight=method.surface_weight,
                                       clearance_weight=method.clearance_weight,
                                       weights=skill.weights or None)
    anchor = next((p for _, p in poses), skill.relations[0][1])
    approach = parent_fit.fits[anchor].pose[:3, :3] @ skill.approach
    child_points = {n: f.points(child_units[n]) for n, f in child_fit.fits.items()}
    parent_points = {n: f.points(parent_units[n]) for n, f in parent_fit.fits.items()}
    T, stop = placement.transform, 0.0
    if skill.settle:
        # what is known of both surfaces: the reconstructions and the observed points
        T, stop = settle(T, transform_points(T, np.concatenate([*child_points.values(),
                                                                *child.clouds.values()])),
                         np.concatenate([*parent_points.values(), *parent.clouds.values()]),
                         approach)
    end = time.perf_counter()
    return Transfer(
        placement=T, pre_placement=backed_off(T, approach, BACK_OFF_M),
        relations=tuple(poses), relative_poses=poses, child_fit=child_fit,
        parent_fit=parent_fit,
        child_points={n: transform_points(T, p) for n, p in child_points.items()},
        parent_points=parent_points,
        fit_costs={**{f"child/{n}": f.cost for n, f in child_fit.fits.items()},
                   **{f"parent/{n}": f.cost for n, f in parent_fit.fits.items()}},
        residual_m=placement.residual_m, confidence=placement.confidence, settled_m=stop,
        timings={"fit_child_s": child_fit.time_s, "fit_parent_s": parent_fit.time_s,
                 "place_s": end - fitted, "total_s": end - start})
