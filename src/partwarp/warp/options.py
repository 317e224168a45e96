"""The settings of a shape fit (:func:`partwarp.warp.fit.fit_shape`), validated when made."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FitOptions:
    """Settings of :func:`fit_shape`; lengths in metres.

    ``n_starts``: start rotations (default 12 yaws upright, the 60 rotations of the icosahedral
    group in any pose, where each starts on three centres, :func:`~partwarp.warp.coarse.
    start_poses`; other counts draw random rotations); ``coarse_points``: observed points used
    to rank starts; ``coarse_keep``: starts that go on after ``coarse_prune_iterations`` of the
    ``coarse_iterations`` rigid steps (at least ``n_refine``; pruned sooner, the right start was
    lost: docs/shape_models.md); ``n_refine``: starts that get
    ``prune_iterations`` Gauss-Newton steps before all but the cheapest are dropped;
    ``max_points``: observed points kept (random subset); ``noise``: residual scale of the data
    term; ``trim``: fraction of worst matches dropped; ``robust_scale``: Cauchy loss scale;
    ``point_weight``: weight of the point-to-point residual next to the point-to-plane one (keeps
    sliding along flat surfaces in check); ``scale_std``: prior std of log-scale
    (``fit_scale=False`` fixes s = 1); ``axis_scale``: a scale per model axis (x, y, z), each
    with that prior, instead of one (interaction warping's fit scales each axis).
    ``stretch_std``: prior std of the log-stretch along the mean shape's main axis (None: no
    stretch), about its free end, for slender models only (a spout or a peg, whose length may
    vary more than its warps can follow), kept where it explains the cloud clearly better
    (:func:`~partwarp.warp.fit_shape`).
    With the positions of the cameras that made the cloud (``fit_shape``'s ``viewpoints``), model
    points that a camera would see (facing it and first along their ray) must also lie near
    observed points, with total weight ``visible_weight`` and the worst ``visible_trim`` dropped:
    the one-sided Chamfer alone cannot tell a cup from the same cup upside down, nor penalise
    surface invented where the cameras saw free space (a peg reconstructed longer than it is).
    A :func:`~partwarp.warp.fit.slender` model's free end is a small share of the surface the
    cameras see, about what the trim drops: such models get ``slender_visible_weight`` and
    ``slender_visible_trim`` instead (a spout reconstructed past its tip otherwise pays nothing).
    Needs outward normals (models trained from meshes) and a cloud that holds all the cameras
    saw of the part; what else they saw (``fit_shape``'s ``occluders``: the object's other
    parts) may hide model points behind it (a handle behind its cup). ``visible_points``: model
    points (an even subset) tested for visibility, for speed. ``facing_margin``: with cameras,
    observed points only match model points that face a camera (cosine between the outward
    normal and the ray from the camera below the margin; 0.3 leaves room for surfaces seen
    edge-on and the warp's unmodelled turn of normals; None: every model point): a cup seen
    from above otherwise fits as well upside down.
    ``free_tilt`` (upright fits): the starts are upright, the final refinement turns about every
    axis, from the best upright start and from it turned onto the cloud's own main axis: for a
    part whose tilt differs between objects more than its model can warp (a rack's peg, 25-35
    degrees steep in training, 10-60 on new racks). ``roll_weight`` (per rad^2) holds
    the turn about the part's own main axis to the upright start: the data cannot tell a peg's
    roll, which would turn its interaction points, and the hung mug with them.
    """

    n_starts: int | None = None
    n_refine: int = 3
    prune_iterations: int = 3
    coarse_iterations: int = 20  # 8 left upright ICP still sliding (docs/shape_models.md)
    coarse_points: int = 150
    coarse_keep: int = 24
    coarse_prune_iterations: int = 6
    max_iterations: int = 30
    tolerance: float = 1e-4
    trim: float = 0.0
    robust_scale: float = 0.005
    point_weight: float = 0.1
    noise: float = 0.002
    prior_weight: float = 0.01
    fit_scale: bool = True
    scale_std: float = 0.05
    axis_scale: bool = False
    stretch_std: float | None = None
    max_points: int = 500
    min_points: int = 10
    visible_weight: float = 1.0
    visible_trim: float = 0.05
    slender_visible_weight: float = 3.0
    slender_visible_trim: float = 0.02
    visible_points: int = 500
    facing_margin: float | None = 0.3
    free_tilt: bool = False
    roll_weight: float = 100.0

    def __post_init__(self) -> None:
        counts = {"n_refine": 1, "prune_iterations": 0, "coarse_iterations": 0,
                  "coarse_points": 1, "coarse_keep": 1, "coarse_prune_iterations": 0,
                  "max_iterations": 1, "max_points": 1, "min_points": 1,
                  "visible_points": 1}
        for name, least in counts.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
                raise ValueError(f"FitOptions.{name} must be an integer >= {least}, got {value!r}")
        if self.n_starts is not None and (not isinstance(self.n_starts, int | np.integer)
                                          or self.n_starts < 1):
            raise ValueError(f"FitOptions.n_starts must be None or an integer >= 1, got "
                             f"{self.n_starts!r}")
        if self.prune_iterations > self.max_iterations:
            raise ValueError(f"FitOptions.prune_iterations ({self.prune_iterations}) exceeds "
                             f"max_iterations ({self.max_iterations})")
        if self.facing_margin is not None and not -1.0 < self.facing_margin <= 1.0:
            raise ValueError(f"FitOptions.facing_margin is a cosine in (-1, 1] or None, got "
                             f"{self.facing_margin!r}")
        for name in ("trim", "visible_trim", "slender_visible_trim"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"FitOptions.{name} is a fraction of matches dropped, in "
                                 f"[0, 1); got {getattr(self, name)!r}")
        for name in ("tolerance", "robust_scale", "noise", "scale_std"):
            if not getattr(self, name) > 0:
                raise ValueError(f"FitOptions.{name} must be positive, got {getattr(self, name)!r}")
        if self.stretch_std is not None and not self.stretch_std > 0:
            raise ValueError(f"FitOptions.stretch_std must be positive or None, got "
                             f"{self.stretch_std!r}")
        for name in ("point_weight", "prior_weight", "visible_weight", "slender_visible_weight",
                     "roll_weight"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"FitOptions.{name} must be >= 0, got {getattr(self, name)!r}")
