"""One scene's RGB-D frames -> part-labelled observations of its objects, and their scores.

:func:`perceive` removes the table, separates the objects, names each (by the cluster holding
its prompts, else by which category's model fits it best) and labels its parts (by prompts on
one image, else by the models). :func:`score` compares the labels with the frames' true ones.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from partwarp.category import CategoryModel
from partwarp.conventions import Mode, RandomLike, as_generator
from partwarp.observation import Observation
from partwarp.perception.by_models import label_by_models, match_categories
from partwarp.perception.frames import Frame
from partwarp.perception.grow import RegionGrowing
from partwarp.perception.prompts import (
    Prompts,
    PromptSegmenter,
    check_prompts,
    label_by_prompts,
    prompted_object,
)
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


def perceive(frames: list[Frame], models: Mapping[str, CategoryModel] | None = None, *,
             prompts: Prompts | None = None, segmenter: PromptSegmenter | None = None,
             boxes: Mapping[str, ArrayLike] | None = None,
             modes: Mapping[str, Mode] | None = None, rng: RandomLike = 0) -> Perception:
    """Find the objects in ``frames`` and label their parts. An object of ``prompts`` (clicks
    on its parts in one frame) is the cluster its clicks fall on, its parts labelled by
    ``segmenter`` (default :class:`~partwarp.perception.grow.RegionGrowing`) and carried to
    every point; an object of ``models`` (object name -> its category's model) is the cluster
    holding most points inside its box in ``boxes`` (object name -> (2, 3) world corners lo,
    hi), else the cluster its model fits best, its parts labelled by the models. ``modes``:
    object name -> how it may stand (default upright)."""
    start = time.perf_counter()
    rng = as_generator(rng)
    models, boxes = models or {}, boxes or {}
    names = list(dict.fromkeys([*(prompts.objects if prompts else ()), *models]))
    if not names:
        raise ValueError("perception needs prompts or models naming the objects to find")
    unmodelled = sorted(set(boxes) - set(models))
    if unmodelled:
        raise ValueError(f"objects named by a box need their category's model: {unmodelled}")
    modes = {n: (modes or {}).get(n, "upright") for n in names}
    viewpoints = np.array([f.position for f in frames])
    found = objects_on_table(fuse_frames(frames), rng)
    objects: dict[str, PerceivedObject] = {}

    def take(index: int, name: str, by: str) -> ScenePoints:
        if any(o.points is found[index] for o in objects.values()):
            raise ValueError(f"the object that the {by} of {name!r} pick was already named "
                             "otherwise")
        return found[index]

    if prompts is not None:
        prompted = check_prompts(prompts, frames)
        for name, clicks in prompts.objects.items():
            cloud = take(prompted_object(found, prompted, clicks, frames[prompted]), name,
                         "prompts")
            carried = label_by_prompts(frames, cloud, clicks, prompted,
                                       segmenter or RegionGrowing())
            objects[name] = PerceivedObject(cloud, carried, tuple(clicks))
    for name, box in boxes.items():
        cloud = take(_boxed(found, box, name), name, "box")
        labels = label_by_models(models[name], cloud.points, viewpoints, mode=modes[name],
                                 rng=rng)
        objects[name] = PerceivedObject(cloud, labels, models[name].part_names)
    rest = {n: m for n, m in models.items() if n not in objects}
    if rest:
        free = [o for o in found if not any(o is p.points for p in objects.values())]
        match = match_categories([o.points for o in free], rest, viewpoints, modes=modes,
                                 rng=rng)
        for name, (index, whole) in match.items():
            labels = label_by_models(rest[name], free[index].points, viewpoints,
                                     mode=modes[name], rng=rng, whole=whole)
            objects[name] = PerceivedObject(free[index], labels, rest[name].part_names)
    return Perception({n: objects[n] for n in names}, viewpoints, time.perf_counter() - start)


def _boxed(found: list[ScenePoints], box: ArrayLike, name: str) -> int:
    """The index of the object with most points inside ``box`` (lo, hi corners)."""
    lo, hi = np.asarray(box, dtype=np.float64).reshape(2, 3)
    if not (lo < hi).all():
        raise ValueError(f"the box of {name!r} needs lo < hi on every axis, got {lo}, {hi}")
    inside = [int(np.all((o.points >= lo) & (o.points <= hi), axis=1).sum()) for o in found]
    if not inside or max(inside) == 0:
        raise ValueError(f"no object's points lie in the box of {name!r} ({lo} to {hi})")
    return int(np.argmax(inside))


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


def score(perception: Perception, frames: list[Frame],
          parts: Mapping[str, Sequence[str]] | None = None) -> Score:
    """Compare ``perception`` of ``frames`` with their truth labels (``Frame.truth``); ``parts``:
    object name -> the parts it has (default those it was labelled with: a part nobody
    prompted is then not counted missing)."""
    if any(f.truth is None for f in frames):
        raise ValueError("scoring needs frames with truth labels (the simulator's)")
    accuracy, missing, overlapping = {}, [], []
    for name, obj in perception.objects.items():
        truth = true_labels(obj.points, frames)
        expected = (parts or {}).get(name, ())
        missing += [f"{name}/{p}" for p in expected if p not in obj.part_names]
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
