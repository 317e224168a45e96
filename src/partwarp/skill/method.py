"""The methods: one pipeline, configured by a :class:`Method`.

The child and parent are fitted as "units": their parts (PSW) or, for interaction warping, one
unit ``"whole"`` per object; everything after the fit is the same code for both. A method also
carries its recipe: how its units are fitted, how its final pose is computed and how many
objects its models are trained on. IW's is its reference implementation's
(ondrejbiza/shapewarping, compared point by point in docs/skills.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from partwarp.category import WHOLE, CategoryModel
from partwarp.object_fit import Variant
from partwarp.skill.placement import CLEARANCE_WEIGHT, SURFACE_WEIGHT
from partwarp.warp import FitOptions, ShapeModel


@dataclass(frozen=True)
class Method:
    """A configuration of the pipeline: how objects are fitted and whether relations are chosen.

    ``variant``: :func:`partwarp.object_fit.fit_object`'s (``labels``, ``parts``, ``whole``);
    ``select``: search the salient relation set (else keep every pair with contact);
    ``fit``: the settings of every fit of its units, in learning and in transfers;
    ``surface_weight``: the observed surfaces' share of the final pose fit
    (:func:`partwarp.skill.placement.fit_placement`; 0: the Kabsch alignment of the interaction
    points alone); ``clearance_weight``: the share of it that keeps the parent's interaction
    points as clear of the child as in the demonstration
    (:class:`partwarp.skill.placement.Clearance`; 0: none); ``n_train``: training objects per
    category of its models (None: the run's);
    ``dense_whole``: their whole-object model registers as many CPD points per part as a part
    model (:func:`partwarp.category.train_category`); ``cpd_alpha``: the CPD smoothness weight
    of its models (None: :func:`partwarp.warp.train_shape_model`'s); :mod:`partwarp.bench.lessons`
    trains a method's models apart when they differ from the run's.
    """

    name: str
    variant: Variant
    select: bool
    fit: FitOptions = field(default_factory=FitOptions)
    surface_weight: float = SURFACE_WEIGHT
    clearance_weight: float = CLEARANCE_WEIGHT
    n_train: int | None = None
    dense_whole: bool = False
    cpd_alpha: float | None = None

    def __post_init__(self) -> None:
        for name in ("surface_weight", "clearance_weight"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"Method.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.cpd_alpha is not None and not self.cpd_alpha > 0:
            raise ValueError(f"Method.cpd_alpha must be None or > 0, got {self.cpd_alpha!r}")
        if self.n_train is not None and self.n_train < 2:
            raise ValueError(f"Method.n_train must be None or at least 2, got {self.n_train!r}")


# Interaction warping as its reference runs it (run_warp.py, lib/ndf_interface.py,
# lib/object_warping.py, learn_warp.py): every one of the 12 yaw starts optimised, not the best
# few, with a scale per axis; the final pose the Kabsch alignment of the interaction points
# alone; models of 10 training meshes (8 PCA dimensions follow: min(K - 1, 8)) whose
# whole-object warps register dense clouds. What still differs is in docs/skills.md. Its fits
# match observed points to every model point, as its reference does: restricted to surface
# facing a camera (FitOptions.facing_margin), IW's median offset grew in 13 of 20 mug-on-rack
# trials (success 3 -> 1 of 20) while PSW's stayed the same. Its CPD keeps the reference's
# alpha 0.01: at PSW's alpha 1 its success fell (seed 0, `wide`: mug on rack 0.163 -> 0.117,
# bowl on mug 0.990 -> 0.933; mug on rack at seed 1000 0.11 -> 0.09).
IW_RECIPE = Method("iw", "whole", False,
                   fit=FitOptions(n_refine=12, axis_scale=True, facing_margin=None),
                   surface_weight=0.0, clearance_weight=0.0, n_train=10, dense_whole=True,
                   cpd_alpha=0.01)

# PSW's slender parts (a spout, a peg) may stretch along their axis: a skill learned on
# teapots reaches a watering can's spout tip, twice as far out (docs/pouring.md)
PSW_FIT = FitOptions(stretch_std=0.3)
METHODS: dict[str, Method] = {m.name: m for m in (
    Method("psw", "labels", True, fit=PSW_FIT),
    Method("psw-all-pairs", "labels", False, fit=PSW_FIT),  # ablation: no relation selection
    Method("psw-no-labels", "parts", True, fit=PSW_FIT),  # ablation: no relational labels
    IW_RECIPE,  # interaction warping: one unit per object, one pair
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
