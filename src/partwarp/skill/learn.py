"""Learning a skill from one demonstration: the interaction points of every (child unit,
parent unit) pair at A's final pose, and the relations to keep."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from partwarp.category import CategoryModel
from partwarp.conventions import Mode, RandomLike, as_generator
from partwarp.geometry import invert_pose, make_pose, transform_points, yaw_matrix
from partwarp.object_fit import ObjectFit
from partwarp.observation import Observation
from partwarp.skill.demonstration import Demonstration
from partwarp.skill.interaction import (
    DELTA_M,
    K_ANCHORS,
    MAX_POINTS,
    InteractionPoints,
    find_interaction_points,
    reconstructions,
    with_gaps,
)
from partwarp.skill.learned import Skill
from partwarp.skill.method import Method, get_method, unit_clouds, unit_models
from partwarp.skill.placement import (
    ends_resting,
    placement_error,
)
from partwarp.skill.selection import Pair, RelationSet, select_relations
from partwarp.skill.transfer import fit_units, place_relations
from partwarp.warp import FitOptions, ShapeModel

SELF_TRIALS = 2  # re-posed copies of each demonstration that score the relations
DEMO_FITS = 3  # fits of the demonstration itself (draws) whose points every relation is scored with
REPOSE_SHIFT_M = 0.1  # the re-posed copies move by up to this much along x and y
SCORE_STRIDE = 4  # every 4th seen child point measures a placement error (for speed)


@dataclass(frozen=True)
class _DemoFit:
    """One fit of the demonstration's objects and the interaction points read off it."""

    interactions: dict[Pair, InteractionPoints]
    skipped: tuple[Pair, ...]
    parent_fit: ObjectFit


def learn_skill(demo: Demonstration, child_model: CategoryModel, parent_model: CategoryModel, *,
                method: str | Method = "psw", rng: RandomLike = 0,
                extra_demos: Sequence[Demonstration] = (), mode: Mode = "upright",
                parent_mode: Mode = "upright", delta: float = DELTA_M,
                max_points: int = MAX_POINTS, k: int = K_ANCHORS,
                options: FitOptions | None = None, self_trials: int = SELF_TRIALS,
                demo_fits: int = DEMO_FITS) -> Skill:
    """Learn a skill from ``demo``; ``extra_demos`` only help score the relations.

    ``mode`` / ``parent_mode``: how the child and the parent are fitted, here and in every
    transfer (``upright``, or ``any`` pose); a parent that stands on the table stays upright
    when only the child comes tilted. ``options`` replace the method's fit settings
    (``Method.fit``) in learning (:func:`transfer` takes its own).

    Relations are scored by the mean placement error (:func:`placement_error`: Chamfer, m,
    between the child's cloud at the predicted and at the demonstrated final pose) of the
    transfer of each demonstration onto its own objects, re-posed ``self_trials`` times by a
    random yaw and shift and fitted afresh: a relation that leans on a part whose pose the fit
    cannot pin down (a cup's yaw, a trunk's) then scores badly, while a bowl's own arbitrary yaw
    does not count against any. The relations that touched are weighted by their scores alone
    (:func:`select_relations`). Where there are several, the demonstration is fitted
    ``demo_fits`` times and every relation scored with the points of each fit (one fit's error
    moves every score); the skill keeps the points of the fit with which the weighted relations
    transfer best.
    """
    method = get_method(method)
    rng = as_generator(rng)
    if demo_fits < 1:
        raise ValueError(f"demo_fits must be at least 1, got {demo_fits}")
    for d in (demo, *extra_demos):
        _check_demo(d, child_model, parent_model)
    units = unit_models(child_model, method), unit_models(parent_model, method)

    def fit_demo() -> _DemoFit:
        return _fit_demo(demo, child_model, parent_model, units, method, (mode, parent_mode),
                         rng, options, delta=delta, max_points=max_points, k=k)

    draws = [fit_demo()]
    pairs = tuple(draws[0].interactions)
    fitted: list[tuple[ObjectFit, ObjectFit, dict[str, np.ndarray], np.ndarray]] = []

    def errors(relations: RelationSet, weights: Sequence[float] | None = None) -> list[float]:
        """Per fit of the demonstration, the mean placement error of its transfers onto its
        re-posed copies by ``relations``."""
        if not fitted:  # only when there is a choice: the copies, then the other fits
            copies = [_reposed(d, rng) for d in (demo, *extra_demos) for _ in range(self_trials)]
            fitted.extend((fit_units(child_model, c, method, mode, rng, options),
                           fit_units(parent_model, p, method, parent_mode, rng, options),
                           unit_clouds(c.clouds, method), T) for c, p, T in copies)
            # a fit that lost one of the first fit's pairs cannot score every relation
            draws.extend(d for d in (fit_demo() for _ in range(demo_fits - 1))
                         if set(pairs) <= set(d.interactions))
        return [float(np.mean([placement_error(
            place_relations((draw.interactions, *units), relations, cf, pf, obs, rng,
                            surface_weight=method.surface_weight,
                            clearance_weight=method.clearance_weight, weights=weights)[0].transform,
            T, np.concatenate(list(obs.values()))[::SCORE_STRIDE]) for cf, pf, obs, T in fitted]))
            for draw in draws]

    best = draws[0]
    if method.select and len(pairs) > 1:
        contacts = {p: contact for p in pairs
                    if (contact := draws[0].interactions[p].contact) is not None}
        relations, weights, scores = select_relations(
            pairs, lambda r: float(np.mean(errors(r))), contacts)
        if len(relations) > 1:  # the fit of the demonstration with which they transfer best
            weighted = errors(relations, weights)
            best = draws[int(np.argmin(weighted))]
            scores[relations] = float(np.mean(weighted))
    else:
        relations, weights, scores = pairs, (), {}
    anchor_pose = best.parent_fit.fits[relations[0][1]].pose
    approach = anchor_pose[:3, :3].T @ np.asarray(demo.approach)
    # from what was seen, not from a method's reconstruction: every method decides alike
    rests = ends_resting(transform_points(demo.transform,
                                          np.concatenate(list(demo.child.values()))),
                         np.concatenate(list(demo.parent.values())), np.asarray(demo.approach))
    return Skill(method, child_model, parent_model, best.interactions, relations, best.skipped,
                 scores, approach, rests, mode, parent_mode, delta, k, weights=weights)


def _fit_demo(demo: Demonstration, child_model: CategoryModel, parent_model: CategoryModel,
              units: tuple[Mapping[str, ShapeModel], Mapping[str, ShapeModel]], method: Method,
              modes: tuple[Mode, Mode], rng: np.random.Generator, options: FitOptions | None, *,
              delta: float, max_points: int, k: int) -> _DemoFit:
    """Fit the demonstration's objects once and read every pair's interaction points off the
    fits at A's final pose."""
    child_units, parent_units = units
    seen_child, seen_parent = demo.observations()
    child_fit = fit_units(child_model, seen_child, method, modes[0], rng, options)
    parent_fit = fit_units(parent_model, seen_parent, method, modes[1], rng, options)
    interactions, skipped = {}, []
    finals = {c: dataclasses.replace(fit, pose=demo.transform @ fit.pose)
              for c, fit in child_fit.fits.items()}
    for c, final in finals.items():
        for p in parent_fit.fits:
            ip = find_interaction_points(c, child_units[c], final, p, parent_units[p],
                                         parent_fit.fits[p], rng, delta=delta,
                                         max_points=max_points, k=k)
            if ip is None:
                skipped.append((c, p))
            else:
                interactions[(c, p)] = ip
    if not interactions:
        raise ValueError(f"the child and parent never come within {delta} m of each other at the "
                         "demonstrated final pose: no interaction points, nothing to learn")
    child_surface = np.concatenate(list(reconstructions(finals, child_units).values()))
    return _DemoFit(with_gaps(interactions, child_surface, parent_units, parent_fit.fits),
                    tuple(skipped), parent_fit)


def _check_demo(demo: Demonstration, child_model: CategoryModel,
                parent_model: CategoryModel) -> None:
    for side, clouds, model, category in (("child", demo.child, child_model, demo.child_category),
                                          ("parent", demo.parent, parent_model,
                                           demo.parent_category)):
        if category != model.category:
            raise ValueError(f"the demonstration's {side} is a {category}, the model a "
                             f"{model.category}")
        lacking = [n for n in model.part_names if n not in clouds]
        if lacking:
            raise ValueError(f"the demonstration's {side} ({category}) lacks part(s) {lacking}; "
                             f"the category needs {list(model.part_names)}")


def _reposed(demo: Demonstration, rng: np.random.Generator
             ) -> tuple[Observation, Observation, np.ndarray]:
    """The child and the parent as seen after random upright moves (each with its cameras, which
    see it as they saw it before), and the expected transform."""
    moves = [make_pose(yaw_matrix(rng.uniform(-np.pi, np.pi)),
                       [*rng.uniform(-REPOSE_SHIFT_M, REPOSE_SHIFT_M, 2), 0.0]) for _ in range(2)]
    child, parent = (seen.moved(move)
                     for move, seen in zip(moves, demo.observations(), strict=True))
    return child, parent, moves[1] @ demo.transform @ invert_pose(moves[0])
