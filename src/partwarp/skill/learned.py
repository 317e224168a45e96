"""What one demonstration taught: the :class:`Skill`, and its file.

Skill file (``partwarp.skill``, version 5): one ``.npz`` without pickled objects, holding
``pair/<child>/<parent>/{parent_indices,anchors,offsets,gaps}`` per pair with contact (``gaps``
from version 4) and ``meta``,
a JSON string (method, categories, mode, parent mode, delta, k, relations, their weights (from
version 5), skipped pairs, relation scores, approach, settle, model sizes, info). The category
models are not stored; give them to :meth:`Skill.load`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from partwarp.category import CategoryModel
from partwarp.conventions import Mode
from partwarp.fileformat import FormatError, read_npz, write_npz
from partwarp.skill.interaction import (
    DELTA_M,
    K_ANCHORS,
    InteractionPoints,
)
from partwarp.skill.method import Method, get_method, unit_models
from partwarp.skill.selection import Pair, RelationSet

FORMAT_NAME = "partwarp.skill"
FORMAT_VERSION = 5  # 2: the settle flag; 3: the parent's own pose mode; 4: the gaps;
# 5: the relations' weights
_PAIR_ARRAYS = ("parent_indices", "anchors", "offsets")


class SkillFileError(FormatError):
    """A skill file that cannot be read or does not match the given category models."""


@dataclass(frozen=True, eq=False)
class Skill:
    """What one demonstration taught: interaction points per pair and the relations to keep.

    ``interactions``: (child unit, parent unit) -> points, for pairs with contact;
    ``skipped``: pairs without contact (recorded, never used); ``relations``: the chosen pairs;
    ``scores``: relation set -> self-transfer placement error (m) of every set tried;
    ``weights``: each relation's weight in the final pose (aligned with ``relations``,
    :mod:`partwarp.skill.selection`), or empty: the same for each (files before version 5);
    ``approach`` (3,): A's approach direction in the frame of the first relation's parent unit;
    ``settle``: the demonstration ends with A resting on what lies ahead of it, so transfers end
    with the guarded approach (:func:`partwarp.skill.placement.settle`);
    ``mode`` / ``parent_mode``: how the child and the parent are fitted (``any``: in any pose;
    a parent standing on the table is fitted upright even when the child comes tilted);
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
    parent_mode: Mode = "upright"
    delta: float = DELTA_M
    k: int = K_ANCHORS
    info: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    weights: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.weights and len(self.weights) != len(self.relations):
            raise ValueError(f"{len(self.weights)} relation weights for {len(self.relations)} "
                             "relations")

    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` skill file (format in the module docstring)."""
        path = Path(path)
        arrays = {f"pair/{c}/{p}/{key}": getattr(ip, key) for (c, p), ip in
                  self.interactions.items() for key in (*_PAIR_ARRAYS, "gaps")
                  if getattr(ip, key) is not None}
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "method": self.method.name,
                "child_category": self.child_model.category,
                "parent_category": self.parent_model.category, "mode": self.mode,
                "parent_mode": self.parent_mode,
                "delta": self.delta, "k": self.k, "relations": [list(p) for p in self.relations],
                "weights": list(self.weights),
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
                interactions[(c, p)] = InteractionPoints(c, p, parent_indices, anchors, offsets,
                                                         gaps=arrays.get(f"pair/{c}/{p}/gaps"))
        try:
            return cls(method, child_model, parent_model, interactions, _pairs(meta["relations"]),
                       _pairs(meta["skipped"]), {_pairs(s): v for s, v in meta["scores"]},
                       np.asarray(meta["approach"]), meta["settle"], meta["mode"],
                       # before version 3 the parent was fitted as the child
                       meta.get("parent_mode", meta["mode"]), meta["delta"], meta["k"],
                       meta.get("info", {}), tuple(meta.get("weights", ())))
        except ValueError as exc:  # the skill's own checks (its weights against its relations)
            raise SkillFileError(f"{path}: {exc}; the file is damaged") from exc


def _pairs(items: Sequence[Sequence[str]]) -> tuple[Pair, ...]:
    return tuple((c, p) for c, p in items)


def _model_points(child: CategoryModel, parent: CategoryModel, method: Method) -> dict:
    return {side: {n: m.n_points for n, m in unit_models(model, method).items()}
            for side, model in (("child", child), ("parent", parent))}
