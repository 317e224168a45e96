"""Learning a skill from one demonstration and transferring it to new objects.

One pipeline, configured by a :class:`Method`. The child and parent are fitted as "units":
their parts (PSW) or, for interaction warping, one unit ``"whole"`` per object; everything
after the fit is the same code for both. Learning finds the interaction points of every
(child unit, parent unit) pair at A's final pose and selects the relations to keep; transfer
fits new objects, turns every kept relation into a relative pose and fits the final pose.

Skill file (``partwarp.skill``, version 2): one ``.npz`` without pickled objects, holding
``pair/<child>/<parent>/{parent_indices,anchors,offsets}`` per pair with contact and ``meta``,
a JSON string (method, categories, mode, delta, k, relations, skipped pairs, relation-set
scores, approach, settle, model sizes, info). The category models are not stored; give them to
:meth:`Skill.load`.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from partwarp.category import WHOLE, CategoryModel, ObjectFit, Variant, fit_object
from partwarp.conventions import Mode, RandomLike, as_generator
from partwarp.fileformat import FormatError, read_npz, write_npz
from partwarp.geometry import invert_pose, kabsch, make_pose, transform_points, yaw_matrix
from partwarp.observation import Observation, as_observation
from partwarp.skill.demonstration import Demonstration
from partwarp.skill.interaction import (
    DELTA_M,
    K_ANCHORS,
    MAX_POINTS,
    InteractionPoints,
    find_interaction_points,
    surface_points,
)
from partwarp.skill.placement import (
    Placement,
    backed_off,
    ends_resting,
    fit_placement,
    placement_error,
    settle,
)
from partwarp.skill.selection import Pair, RelationSet, select_relations
from partwarp.warp import FitOptions, ShapeModel

FORMAT_NAME = "partwarp.skill"
FORMAT_VERSION = 2  # 2: the settle flag
BACK_OFF_M = 0.05  # pre-placement distance against the approach direction
SELF_TRIALS = 2  # re-posed copies of each demonstration that score a relation set
REPOSE_SHIFT_M = 0.1  # the re-posed copies move by up to this much along x and y
SCORE_STRIDE = 4  # every 4th seen child point measures a set's placement error (for speed)
_PAIR_ARRAYS = ("parent_indices", "anchors", "offsets")


class SkillFileError(FormatError):
    """A skill file that cannot be read or does not match the given category models."""


@dataclass(frozen=True)
class Method:
    """A configuration of the pipeline: how objects are fitted and whether relations are chosen.

    ``variant``: :func:`partwarp.category.fit_object`'s (``labels``, ``parts``, ``whole``);
    ``select``: search the salient relation set (else keep every pair with contact).
    """

    name: str
    variant: Variant
    select: bool


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("psw", "labels", True),
    Method("psw-all-pairs", "labels", False),  # ablation: no relation selection
    Method("psw-no-labels", "parts", True),  # ablation: parts fitted without relational labels
    Method("iw", "whole", False),  # interaction warping: one unit per object, one pair
)}


def get_method(method: str | Method) -> Method:
    if isinstance(method, Method):
        return method
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {sorted(METHODS)}")
    return METHODS[method]


def unit_models(model: CategoryModel, method: Method) -> dict[str, ShapeModel]:
    """The shape model of every unit: the parts, or ``{"whole": whole model}``."""
    return {WHOLE: model.whole} if method.variant == WHOLE else dict(model.parts)


def unit_clouds(clouds: Mapping[str, np.ndarray], method: Method) -> dict[str, np.ndarray]:
    """Observed clouds per unit (the parts, or all parts as one cloud)."""
    if method.variant == WHOLE:
        return {WHOLE: np.concatenate([np.asarray(c) for c in clouds.values()])}
    return {n: np.asarray(c) for n, c in clouds.items()}


@dataclass(frozen=True, eq=False)
class Skill:
    """What one demonstration taught: interaction points per pair and the relations to keep.

    ``interactions``: (child unit, parent unit) -> points, for pairs with contact;
    ``skipped``: pairs without contact (recorded, never used); ``relations``: the chosen pairs;
    ``scores``: relation set -> self-transfer pose error (m + rad) of every set tried;
    ``approach`` (3,): A's approach direction in the frame of the first relation's parent unit;
    ``settle``: the demonstration ends with A resting on what lies ahead of it, so transfers end
    with the guarded approach (:func:`partwarp.skill.placement.settle`);
    ``info``: JSON-friendly notes saved with the skill (e.g. where its category models live).
    """

    method: Method
    child_model: CategoryModel
    parent_model: CategoryModel
    interactions: Mapping[Pair, InteractionPoints]
    relations: RelationSet
    skipped: tuple[Pair, ...]
    scores: Mapping[RelationSet, float]
    approach: np.ndarray
    settle: bool = False
    mode: Mode = "upright"
    delta: float = DELTA_M
    k: int = K_ANCHORS
    info: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` skill file (format in the module docstring)."""
        path = Path(path)
        arrays = {f"pair/{c}/{p}/{key}": getattr(ip, key) for (c, p), ip in
                  self.interactions.items() for key in _PAIR_ARRAYS}
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "method": self.method.name,
                "child_category": self.child_model.category,
                "parent_category": self.parent_model.category, "mode": self.mode,
                "delta": self.delta, "k": self.k, "relations": [list(p) for p in self.relations],
                "skipped": [list(p) for p in self.skipped],
                "scores": [[[list(p) for p in s], v] for s, v in self.scores.items()],
                "approach": self.approach.tolist(), "settle": self.settle,
                "model_points": _model_points(self.child_model, self.parent_model, self.method),
                "info": dict(self.info)}
        path.parent.mkdir(parents=True, exist_ok=True)
        write_npz(path, meta, arrays)
        return path

    @classmethod
    def load(cls, path: str | Path, child_model: CategoryModel,
             parent_model: CategoryModel) -> Skill:
        """Read a skill file for the category models it was learned with."""
        meta, arrays = read_npz(path, FORMAT_NAME, FORMAT_VERSION, error=SkillFileError)
        method = get_method(meta["method"])
        if (meta["child_category"], meta["parent_category"]) != (child_model.category,
                                                                 parent_model.category):
            raise SkillFileError(f"{path}: skill for {meta['child_category']} on "
                                 f"{meta['parent_category']}, models are {child_model.category} "
                                 f"and {parent_model.category}")
        if meta["model_points"] != _model_points(child_model, parent_model, method):
            raise SkillFileError(f"{path}: learned with other category models (point counts "
                                 "differ); load the models it was learned with")
        interactions = {}
        for key in arrays:
            _, c, p, field = key.split("/")
            if field == "anchors":
                parent_indices, anchors, offsets = (arrays[f"pair/{c}/{p}/{f}"]
                                                    for f in _PAIR_ARRAYS)
                interactions[(c, p)] = InteractionPoints(c, p, parent_indices, anchors, offsets)
        return cls(method, child_model, parent_model, interactions, _pairs(meta["relations"]),
                   _pairs(meta["skipped"]), {_pairs(s): v for s, v in meta["scores"]},
                   np.asarray(meta["approach"]), meta["settle"], meta["mode"], meta["delta"],
                   meta["k"], meta.get("info", {}))


def _pairs(items: Sequence[Sequence[str]]) -> tuple[Pair, ...]:
    return tuple((c, p) for c, p in items)


def _model_points(child: CategoryModel, parent: CategoryModel, method: Method) -> dict:
    return {side: {n: m.n_points for n, m in unit_models(model, method).items()}
            for side, model in (("child", child), ("parent", parent))}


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


def _fit(model: CategoryModel, seen: Observation, method: Method, mode: Mode,
         rng: np.random.Generator, options: FitOptions | None) -> ObjectFit:
    return fit_object(model, seen, mode=mode, variant=method.variant, rng=rng, options=options)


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


def _place(skill_parts: tuple[Mapping[Pair, InteractionPoints], Mapping[str, ShapeModel],
                              Mapping[str, ShapeModel]],
           relations: RelationSet, child_fit: ObjectFit, parent_fit: ObjectFit,
           observed: Mapping[str, np.ndarray], rng: np.random.Generator
           ) -> tuple[Placement, dict[Pair, np.ndarray]]:
    """The final pose fitted to ``relations`` (:func:`fit_placement`), and each relation's own
    pose (the Kabsch alignment of its points alone)."""
    child_units = skill_parts[1]
    pairs = _point_pairs(*skill_parts, relations, child_fit, parent_fit)
    if not pairs:
        raise ValueError(f"none of the relations {relations} can be used: the observation lacks "
                         f"their parts (child missing {child_fit.missing}, parent missing "
                         f"{parent_fit.missing})")
    poses = {r: kabsch(*pair) for r, pair in pairs.items()}
    targets: dict[str, list[np.ndarray]] = {}
    for (c, _), T in poses.items():
        fit = child_fit.fits[c]
        points = transform_points(fit.pose, fit.scale * surface_points(child_units[c], fit.latent))
        targets.setdefault(c, []).append(transform_points(T, points))
    placement = fit_placement(observed, {c: np.concatenate(t) for c, t in targets.items()},
                              list(pairs.values()), list(poses.values()), rng)
    return placement, poses


def learn_skill(demo: Demonstration, child_model: CategoryModel, parent_model: CategoryModel, *,
                method: str | Method = "psw", rng: RandomLike = 0,
                extra_demos: Sequence[Demonstration] = (), mode: Mode = "upright",
                delta: float = DELTA_M, max_points: int = MAX_POINTS, k: int = K_ANCHORS,
                options: FitOptions | None = None, self_trials: int = SELF_TRIALS) -> Skill:
    """Learn a skill from ``demo``; ``extra_demos`` only help score the relation sets.

    Relation sets are scored by the mean placement error (:func:`placement_error`: Chamfer, m,
    between the child's cloud at the predicted and at the demonstrated final pose) of the
    transfer of each demonstration onto its own objects, re-posed ``self_trials`` times by a
    random yaw and shift and fitted afresh: a set that leans on a part whose pose the fit cannot
    pin down (a cup's yaw, a trunk's) then scores badly, while a bowl's own arbitrary yaw does not
    count against any set.
    """
    method = get_method(method)
    rng = as_generator(rng)
    for d in (demo, *extra_demos):
        _check_demo(d, child_model, parent_model)
    child_units, parent_units = unit_models(child_model, method), unit_models(parent_model, method)
    seen_child, seen_parent = demo.observations()
    child_fit = _fit(child_model, seen_child, method, mode, rng, options)
    parent_fit = _fit(parent_model, seen_parent, method, mode, rng, options)
    interactions, skipped = {}, []
    for c in child_fit.fits:
        final = dataclasses.replace(child_fit.fits[c], pose=demo.transform @ child_fit.fits[c].pose)
        for p in parent_fit.fits:
            ip = find_interaction_points(c, child_units[c], final, p, parent_units[p],
                                         parent_fit.fits[p], rng, delta, max_points, k)
            if ip is None:
                skipped.append((c, p))
            else:
                interactions[(c, p)] = ip
    if not interactions:
        raise ValueError(f"the child and parent never come within {delta} m of each other at the "
                         "demonstrated final pose: no interaction points, nothing to learn")
    pairs = tuple(interactions)
    parts = (interactions, child_units, parent_units)
    if method.select and len(pairs) > 1:
        trials = [_reposed(d, rng) for d in (demo, *extra_demos) for _ in range(self_trials)]
        fitted = [(_fit(child_model, c, method, mode, rng, options),
                   _fit(parent_model, p, method, mode, rng, options),
                   unit_clouds(c.clouds, method), T) for c, p, T in trials]

        def score(relations: RelationSet) -> float:
            return float(np.mean([placement_error(
                _place(parts, relations, cf, pf, obs, rng)[0].transform, T,
                np.concatenate(list(obs.values()))[::SCORE_STRIDE]) for cf, pf, obs, T in fitted]))

        contacts = {p: contact for p in pairs
                    if (contact := interactions[p].contact) is not None}
        relations, scores = select_relations(pairs, score, contacts)
    else:
        relations, scores = pairs, {}
    anchor_pose = parent_fit.fits[relations[0][1]].pose
    approach = anchor_pose[:3, :3].T @ np.asarray(demo.approach)
    # from what was seen, not from a method's reconstruction: every method decides alike
    rests = ends_resting(transform_points(demo.transform,
                                          np.concatenate(list(demo.child.values()))),
                         np.concatenate(list(demo.parent.values())), np.asarray(demo.approach))
    return Skill(method, child_model, parent_model, interactions, relations, tuple(skipped),
                 scores, approach, rests, mode, delta, k)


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


def transfer(skill: Skill, child: Observation | Mapping[str, np.ndarray],
             parent: Observation | Mapping[str, np.ndarray], *, rng: RandomLike = 0,
             options: FitOptions | None = None) -> Transfer:
    """Place a new child A' relative to a new parent B', each given by its observation (or
    just its segmented start clouds, world frame)."""
    start = time.perf_counter()
    rng = as_generator(rng)
    method = skill.method
    child, parent = as_observation(child), as_observation(parent)
    child_fit = _fit(skill.child_model, child, method, skill.mode, rng, options)
    parent_fit = _fit(skill.parent_model, parent, method, skill.mode, rng, options)
    fitted = time.perf_counter()
    child_units = unit_models(skill.child_model, method)
    parent_units = unit_models(skill.parent_model, method)
    placement, poses = _place((skill.interactions, child_units, parent_units), skill.relations,
                              child_fit, parent_fit, unit_clouds(child.clouds, method), rng)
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
