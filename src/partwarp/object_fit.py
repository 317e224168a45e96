"""Fitting every part of one observed object with a category's models, the paper's ablation:

- ``labels``: every part with the label-aware objective over its relations (PSW);
- ``parts``: every part on its own (no relational labels, no shared frame);
- ``whole``: one model of the whole object (interaction warping's representation).

``labels`` in any pose fits the body (the category's first part: a mug's cup, a teapot's body)
first, and the other parts upright in the body's fitted frame: a part's own cloud cannot tell
its twins apart (a handle's C top for bottom), the body's frame can, and a part's upright start,
tilt prior and height label then hold as they do for an upright object.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
import trimesh

from partwarp.category import WHOLE, CategoryModel
from partwarp.conventions import Mode, RandomLike, as_generator
from partwarp.geometry import check_cloud, invert_pose
from partwarp.observation import Observation
from partwarp.relations import part_labellings, partners
from partwarp.warp import Fit, FitOptions, fit_shape

Variant = Literal["labels", "parts", "whole"]
VARIANTS: tuple[Variant, ...] = ("labels", "parts", "whole")


@dataclass(frozen=True)
class ObjectFit:
    """Fits of every observed part (or of the whole object, variant ``whole``).

    ``fits``: part name (or ``"whole"``) -> :class:`~partwarp.warp.Fit`; ``missing``: parts
    the observation did not contain (reported, not fitted).
    """

    category: str
    variant: str
    fits: Mapping[str, Fit]
    missing: tuple[str, ...]
    time_s: float

    def part_points(self, model: CategoryModel) -> dict[str, np.ndarray]:
        """Complete reconstructed points (world frame) per part."""
        if self.variant == WHOLE:
            points = self.fits[WHOLE].points(model.whole)
            return {n: points[model.whole_parts == i] for i, n in enumerate(model.part_names)}
        return {n: fit.points(model.parts[n]) for n, fit in self.fits.items()}

    def part_meshes(self, model: CategoryModel) -> dict[str, trimesh.Trimesh]:
        """Warped meshes (world frame) per fitted part, or ``{"whole": mesh}``."""
        if self.variant == WHOLE:
            return {WHOLE: self.fits[WHOLE].mesh(model.whole)}
        return {n: fit.mesh(model.parts[n]) for n, fit in self.fits.items()}


def fit_object(model: CategoryModel, seen: Observation | Mapping[str, np.ndarray | None], *,
               mode: Mode = "upright", variant: Variant = "labels", rng: RandomLike = 0,
               options: FitOptions | None = None, min_points: int = 10) -> ObjectFit:
    """Fit the parts of one observed object: ``seen``, its segmented cloud (an
    :class:`~partwarp.observation.Observation`, or bare clouds part -> (n, 3) with the cameras
    unknown).

    A part whose cloud is absent or has fewer than ``min_points`` points is reported in
    ``missing``; its relations are left out of its neighbours' objectives. The height label is
    only used upright (in any pose the world z says nothing about the object's z) and, variant
    ``labels`` in any pose, in the body's fitted frame (the module's docstring).
    Upright, the category's tilting parts (``CategoryModel.tilting``: a peg, a spout) are fitted
    with ``FitOptions.free_tilt``: their tilt varies between objects more than 5 training
    examples can warp (a rack's peg is 25-35 degrees steep in training, 10-60 degrees on
    ``wide`` racks). With the cameras' positions every part's fit gets the free-space term.
    """
    start = time.perf_counter()
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    if not isinstance(seen, Observation):
        seen = Observation({n: c for n, c in seen.items() if c is not None})
    unknown = sorted(set(seen.clouds) - set(model.part_names))
    if unknown:
        raise ValueError(f"{model.category} has no part(s) {unknown}; its parts are "
                         f"{list(model.part_names)}")
    rng = as_generator(rng)
    options = options or FitOptions()
    observed = {n: c for n, c in seen.clouds.items() if len(c) >= min_points}
    missing = tuple(n for n in model.part_names if n not in observed)
    if not observed:
        raise ValueError(f"the observation holds no part of the {model.category} with at least "
                         f"{min_points} points")
    for name, cloud in observed.items():  # every part, before any is fitted
        check_cloud(cloud, f"the {model.category}'s {name} cloud")
    if variant == WHOLE:
        cloud = np.concatenate([observed[n] for n in model.part_names if n in observed])
        whole = fit_shape(model.whole, cloud, mode=mode, rng=rng, options=options,
                          viewpoints=seen.viewpoints)
        return ObjectFit(model.category, variant, {WHOLE: whole}, missing,
                         time.perf_counter() - start)
    observation = Observation(observed, seen.viewpoints)
    names = [n for n in model.part_names if n in observed]  # the body, if seen, first
    if mode == "any" and variant == "labels" and names[0] == model.part_names[0]:
        body = _fit_part(model, observation, names[0], mode, variant, rng, options)
        frame = body.pose  # the body's object frame -> world
        local = observation.moved(invert_pose(frame))
        fits = {names[0]: body}
        for name in names[1:]:
            fit = _fit_part(model, local, name, "upright", variant, rng, options)
            fits[name] = dataclasses.replace(fit, pose=frame @ fit.pose, mode="any")
    else:
        fits = {n: _fit_part(model, observation, n, mode, variant, rng, options) for n in names}
    return ObjectFit(model.category, variant, fits, missing, time.perf_counter() - start)


def _fit_part(model: CategoryModel, seen: Observation, name: str, mode: Mode, variant: Variant,
              rng: np.random.Generator, options: FitOptions) -> Fit:
    """One part's fit, with its relational labels (variant ``labels``)."""
    observed_labels = model_labels = None
    if variant == "labels":
        present = [n for n in partners(model.adjacency, name) if n in seen.clouds]
        labellings = part_labellings(
            seen.clouds, name, present, model.rule, with_height=mode == "upright",
            thresholds=model.thresholds[name] if model.rule.calibrated else None)
        if labellings:
            observed_labels = list(labellings.values())
            model_labels = [model.labels[name][k] for k in labellings]
    if mode == "upright" and name in model.tilting:
        options = dataclasses.replace(options, free_tilt=True)
    # what else the cameras saw may hide the part (only the free-space term asks)
    others = [c for n, c in seen.clouds.items() if n != name] if len(seen.viewpoints) else []
    return fit_shape(model.parts[name], seen.clouds[name], mode=mode, rng=rng, options=options,
                     viewpoints=seen.viewpoints, observed_labels=observed_labels,
                     model_labels=model_labels,
                     occluders=np.concatenate(others) if others else None)


__all__ = ["VARIANTS", "ObjectFit", "Variant", "fit_object"]
