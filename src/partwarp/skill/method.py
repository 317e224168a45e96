"""The methods: one pipeline, configured by a :class:`Method`.

The child and parent are fitted as "units": their parts (PSW) or, for interaction warping, one
unit ``"whole"`` per object; everything after the fit is the same code for both.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from partwarp.category import WHOLE, CategoryModel, Variant
from partwarp.warp import ShapeModel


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
