"""An object category as a set of part models with the relations between the parts.

A :class:`CategoryModel` holds one :class:`~partwarp.warp.ShapeModel` per part, the adjacency
between parts found at training time, the relational labels of every part model's canonical
points (:mod:`partwarp.relations`) and a whole-object model for comparison;
:func:`partwarp.object_fit.fit_object` fits one to an observed object.

Saved as a folder: ``category.json`` (format ``partwarp.category``, version 2, parts, adjacency,
label rule, thresholds, tilting parts), ``<part>.npz`` and ``whole.npz`` shape models,
``labels.npz`` (``<part>/<key>``: (N,) int8 labels of that model's points, key a partner part or
``height``; ``whole/part``: index of the part each whole-model point belongs to).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from partwarp.conventions import OutputExistsError, RandomLike, as_generator
from partwarp.fileformat import load_arrays, parse_header, write_arrays
from partwarp.geometry import nearest_distances, principal_axis
from partwarp.objects.base import PartObject
from partwarp.relations import (
    LabelRule,
    find_adjacency,
    part_labellings,
    part_thresholds,
    partners,
)
from partwarp.warp import ModelFileError, ShapeModel, train_shape_model
from partwarp.warp.model import CPD_POINTS

FORMAT_NAME = "partwarp.category"
FORMAT_VERSION = 2  # 2: tilting parts
WHOLE = "whole"
_DENSE = 5000  # surface samples per part for adjacency and labels at training time
ELONGATED = 0.5  # second / first singular value of a part's points below this: it has an axis
TILT_SPREAD_DEG = 5.0  # axes of a part this far apart across training objects: it tilts


@dataclass(frozen=True, eq=False)
class CategoryModel:
    """Part models of one category with their relations (build with :func:`train_category`).

    ``labels[part][key]``: (N_part,) int8 labels of the part model's points, key = a partner
    part (near it or not) or ``"height"``; ``thresholds[part][key]``: the calibrated near
    distance / height above the base (metres, :func:`partwarp.relations.part_thresholds`)
    that label observations when ``rule.calibrated``; ``whole_parts``: (N_whole,) index into
    ``part_names`` of the part each whole-model point came from; ``tilting``: the parts whose
    tilt varies between objects, fitted with ``FitOptions.free_tilt`` upright.
    """

    category: str
    part_names: tuple[str, ...]
    parts: Mapping[str, ShapeModel]
    adjacency: tuple[tuple[str, str], ...]
    labels: Mapping[str, Mapping[str, np.ndarray]]
    whole: ShapeModel
    whole_parts: np.ndarray
    thresholds: Mapping[str, Mapping[str, float]]
    rule: LabelRule = field(default_factory=LabelRule)
    tilting: tuple[str, ...] = ()

    def save(self, folder: str | Path, overwrite: bool = False) -> Path:
        """Write the category folder; refuses to replace existing model files unless asked."""
        folder = Path(folder)
        files = [folder / f"{n}.npz" for n in (*self.part_names, WHOLE)]
        files += [folder / "labels.npz", folder / "category.json"]
        taken = [str(f) for f in files if f.exists()]
        if taken and not overwrite:
            raise OutputExistsError(f"{', '.join(taken)} already exist(s)")
        folder.mkdir(parents=True, exist_ok=True)
        for name in self.part_names:
            self.parts[name].save(folder / f"{name}.npz")
        self.whole.save(folder / f"{WHOLE}.npz")
        arrays = {f"{p}/{k}": v for p, keyed in self.labels.items() for k, v in keyed.items()}
        write_arrays(folder / "labels.npz", {**arrays, f"{WHOLE}/part": self.whole_parts})
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "category": self.category,
                "parts": list(self.part_names), "adjacency": [list(p) for p in self.adjacency],
                "label_rule": dataclasses.asdict(self.rule), "thresholds": self.thresholds,
                "tilting_parts": list(self.tilting)}
        (folder / "category.json").write_text(json.dumps(meta, indent=2) + "\n")  # last: complete
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> CategoryModel:
        """Read a folder written by :meth:`save`; ModelFileError names the file and problem."""
        folder = Path(folder)
        meta_path = folder / "category.json"
        if not meta_path.is_file():
            raise ModelFileError(f"{folder}: not a category model folder (no category.json)")
        meta = parse_header(meta_path.read_text(), FORMAT_NAME, FORMAT_VERSION, where=meta_path,
                            error=ModelFileError)
        names = tuple(meta["parts"])
        parts = {n: ShapeModel.load(folder / f"{n}.npz") for n in names}
        stored = load_arrays(folder / "labels.npz", what="category labels", error=ModelFileError)
        labels: dict[str, dict[str, np.ndarray]] = {n: {} for n in names}
        for key, value in stored.items():
            part, label = key.split("/", 1)
            if part in labels:
                labels[part][label] = value
        for part, keyed in labels.items():
            for key, value in keyed.items():
                if value.shape != (parts[part].n_points,):
                    raise ModelFileError(f"{folder}: labels {part}/{key} do not match the model")
        return cls(meta["category"], names, parts, tuple(tuple(p) for p in meta["adjacency"]),
                   labels, ShapeModel.load(folder / f"{WHOLE}.npz"), stored[f"{WHOLE}/part"],
                   meta["thresholds"], LabelRule(**meta["label_rule"]),
                   tuple(meta["tilting_parts"]))


def train_category(objects: Sequence[PartObject], rng: RandomLike = 0, *,
                   rule: LabelRule | None = None, progress: bool = False,
                   metadata: Mapping | None = None, dense_whole: bool = False,
                   **train_options) -> CategoryModel:
    """Train part models, a whole-object model and the parts' relations from K objects.

    The objects share a category and pose (upright, origin at the base). A pair of parts is
    adjacent when it is (:func:`partwarp.relations.find_adjacency`) on most training objects.
    ``rule`` decides "near" (default: the paper's, r = 0.4); ``progress`` shows a progress
    bar; ``metadata`` is stored in every model file; ``train_options`` go to
    :func:`partwarp.warp.train_shape_model`; ``dense_whole``: the whole-object model's CPD
    registers as many points per part as a part model's does (``cpd_points`` times the parts;
    interaction warping registers dense clouds), else as many as one part model's.
    """
    rng = as_generator(rng)
    rule = rule or LabelRule()
    if len(objects) < 2:
        raise ValueError(f"a category model needs at least 2 training objects, got {len(objects)}")
    names = objects[0].part_names
    for i, obj in enumerate(objects):
        if obj.part_names != names:
            raise ValueError(f"training object {i} has parts {obj.part_names}, object 0 {names}")
    if WHOLE in names:
        raise ValueError(f"a part may not be called {WHOLE!r} (reserved for the whole object)")
    dense = [obj.sample_part_points(_DENSE, rng) for obj in objects]
    votes: dict[tuple[str, str], int] = {}
    for clouds in dense:
        for pair in find_adjacency(clouds):
            votes[pair] = votes.get(pair, 0) + 1
    adjacency = tuple(p for p, v in votes.items() if v > len(objects) / 2)
    meta = {**(metadata or {}), "category": objects[0].category}
    models = {}
    for name in tqdm([*names, WHOLE], desc=f"training {meta['category']} models",
                     disable=not progress, leave=None):  # under another bar: gone when done
        meshes = [o.mesh() if name == WHOLE else o.parts[name].mesh for o in objects]
        options = dict(train_options)
        if name == WHOLE and dense_whole:
            options["cpd_points"] = len(names) * options.get("cpd_points", CPD_POINTS)
        models[name] = train_shape_model(meshes, rng, metadata={**meta, "part": name}, **options)
    whole = models.pop(WHOLE)
    # label each canonical's points against the other parts of the object it came from
    labels, thresholds = {}, {}
    for name, model in models.items():
        clouds = {**dense[model.metadata["canonical_index"]], name: model.points}
        thresholds[name] = part_thresholds(clouds, name, partners(adjacency, name), rule)
        labels[name] = part_labellings(clouds, name, partners(adjacency, name), rule,
                                       thresholds=thresholds[name])
    source = dense[whole.metadata["canonical_index"]]
    whole_parts = np.argmin([nearest_distances(whole.points, source[n]) for n in names], axis=0)
    return CategoryModel(objects[0].category, names, models, adjacency, labels, whole,
                         whole_parts.astype(np.int8), thresholds, rule, _tilting(dense, names))


def _tilting(dense: Sequence[Mapping[str, np.ndarray]], names: Sequence[str]) -> tuple[str, ...]:
    """The elongated parts whose axis direction differs by more than ``TILT_SPREAD_DEG``
    between training objects (a rack's peg, a spout; not a mug's handle or a trunk)."""
    tilting = []
    for name in names:
        principal = [principal_axis(clouds[name]) for clouds in dense]
        if any(thinness >= ELONGATED for _, thinness in principal):
            continue  # no clear axis on some object: nothing to tilt
        axes = np.stack([axis for axis, _ in principal])
        cosines = np.abs(axes @ axes.T).clip(max=1.0)
        if np.degrees(np.arccos(cosines.min())) > TILT_SPREAD_DEG:
            tilting.append(name)
    return tuple(tilting)


__all__ = ["CategoryModel", "train_category"]
