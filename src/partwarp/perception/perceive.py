"""One scene's RGB-D frames -> part-labelled observations of its objects, and their scores.

:func:`perceive` removes the table, separates the objects, names each (by the cluster holding
its prompts, else by which category's model fits it best) and labels its parts (by prompts on
one image, else by the models). :func:`score` compares the labels with the frames' true ones.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from partwarp.category import CategoryModel
from partwarp.conventions import Mode, RandomLike, as_generator
from partwarp.observation import Observation
from partwarp.perception.by_models import label_by_models, match_categories
from partwarp.perception.frames import Frame
from partwarp.perception.scene import ScenePoints, fuse_frames, objects_on_table

MIN_PART_POINTS = 10  # a part with fewer labelled points is missing (as the fits count it)
OVERLAP = 0.5  # a part whose points are mostly another's overlaps it
OTHER = "other"  # the true part of points of the table or of another object


@dataclass(frozen=True, eq=False)
class PerceivedObject:
    """One object found in the frames: its ``points`` (with their frames and pixels) and a
    part label per point, ``labels`` (n,) index into ``part_names``."""

    points: ScenePoints
    labels: np.ndarray
    part_names: tuple[str, ...]

    def clouds(self) -> dict[str, np.ndarray]:
        """Part -> its labelled points (parts with none left out)."""
        return {n: self.points.points[self.labels == i] for i, n in enumerate(self.part_names)
                if (self.labels == i).any()}


@dataclass(frozen=True, eq=False)
class Perception:
    """What :func:`perceive` found: object name -> :class:`PerceivedObject`, the cameras'
    positions, and the time it took."""

    objects: Mapping[str, PerceivedObject]
    viewpoints: np.ndarray
    seconds: float

    def observation(self, name: str) -> Observation:
        """Object ``name`` as the fits and skills take it."""
        return Observation(self.objects[name].clouds(), self.viewpoints)


def perceive(frames: list[Frame], models: Mapping[str, CategoryModel], *,
             modes: Mapping[str, Mode] | None = None, rng: RandomLike = 0) -> Perception:
    """Find the objects named by ``models`` (object name -> its category's model) in
    ``frames`` and label their parts by the models. ``modes``: object name -> how it may
    stand (default upright)."""
    start = time.perf_counter()
    rng = as_generator(rng)
    modes = {n: (modes or {}).get(n, "upright") for n in models}
    viewpoints = np.array([f.position for f in frames])
    found = objects_on_table(fuse_frames(frames), rng)
    match = match_categories([o.points for o in found], models, viewpoints, modes=modes,
                             rng=rng)
    objects = {}
    for name, model in models.items():
        index, whole = match[name]
        cloud = found[index]
        labels = label_by_models(model, cloud.points, viewpoints, mode=modes[name], rng=rng,
                                 whole=whole)
        objects[name] = PerceivedObject(cloud, labels.labels, labels.part_names)
    return Perception(objects, viewpoints, time.perf_counter() - start)


@dataclass(frozen=True)
class Score:
    """How a perception compares with the truth: ``accuracy`` "object/part" -> share of the
    part's true points (among the points found) that got its label; ``missing``: parts with
    fewer than ``MIN_PART_POINTS`` labelled points; ``overlapping``: parts whose labelled points
    are mostly another part's or another object's."""

    accuracy: Mapping[str, float]
    missing: tuple[str, ...]
    overlapping: tuple[str, ...]

    @property
    def needs_reprompt(self) -> bool:
        """A person would have to correct it: a part came out missing or overlapping."""
        return bool(self.missing or self.overlapping)


def score(perception: Perception, frames: list[Frame]) -> Score:
    """Compare ``perception`` of ``frames`` with their truth labels (``Frame.truth``)."""
    if any(f.truth is None for f in frames):
        raise ValueError("scoring needs frames with truth labels (the simulator's)")
    accuracy, missing, overlapping = {}, [], []
    for name, obj in perception.objects.items():
        truth = true_labels(obj.points, frames)
        for i, part in enumerate(obj.part_names):
            label = f"{name}/{part}"
            true, mine = truth == label, obj.labels == i
            if true.any():
                accuracy[label] = float(np.mean(mine[true]))
            if mine.sum() < MIN_PART_POINTS:
                missing.append(label)
            elif np.mean(truth[mine] == label) < OVERLAP:
                overlapping.append(label)
    return Score(accuracy, tuple(missing), tuple(overlapping))


def true_clouds(perception: Perception, frames: list[Frame]) -> dict[str, Observation]:
    """Object name -> the points perception found for it, grouped by their true part (points
    of anything else, the table or another object, under ``"other"``): what the labels should
    have been, for showing next to them."""
    out = {}
    for name, obj in perception.objects.items():
        truth = true_labels(obj.points, frames)
        parts = np.array([t.split("/", 1)[1] if t.startswith(name + "/") else OTHER
                          for t in truth], dtype=object)
        out[name] = Observation({p: obj.points.points[parts == p] for p in dict.fromkeys(parts)},
                                perception.viewpoints)
    return out


def true_labels(points: ScenePoints, frames: list[Frame]) -> np.ndarray:
    """(n,) the true "object/part" of every point ("" for the table or nothing)."""
    out = np.full(len(points), "", dtype=object)
    for f, frame in enumerate(frames):
        assert frame.truth is not None
        names = np.array(["", *frame.truth_names], dtype=object)
        mine = points.frame == f
        out[mine] = names[frame.truth.ravel()[points.pixel[mine]] + 1]
    return out
