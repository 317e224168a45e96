"""Inference: the latent, pose and scale of a shape model that explain an observed cloud.

World model points are ``p_i = s R y_i(v) + t`` with ``y(v) = canonical + mean + C v`` (linear in
the latent ``v``); ``n_i = R n0_i`` are their normals (the canonical's, rotated: the warp's small
effect on normals is ignored). With ``r_j = p_{m(j)} - x_j`` the objective is

    E = sum_j w_j rho(e_j) / noise^2 + prior_weight * (sum_k v_k^2 / var_k + (log s / scale_std)^2)
    e_j = (n_{m(j)} . r_j)^2 + point_weight |r_j|^2,   rho(e) = c^2 log(1 + e / c^2)

where ``m(j)`` is the nearest model point of observed point ``x_j`` within its match group (a
one-sided Chamfer that tolerates occlusion), measured mostly along the model normal
(point-to-plane: converges in a few steps and has no floor from the model's point spacing), with
a Cauchy loss of scale ``c = robust_scale`` against stray points that segmentation lets through
(and optionally the worst ``trim`` fraction dropped). The weights make every group contribute
its mean. Groups default to one (all observed points against all model points); per-point
integer labels for observed and model points restrict matches to equal labels, one group per
label value and labelling. With known camera positions (``fit_shape``'s ``viewpoints``) the model
points a camera would see are matched to their nearest observed points as well (free space).

Algorithm: (1) many rigid starts (yaws, or rotations for any pose) are aligned at once against the
mean shape by a few vectorised trimmed-ICP steps with closed-form (Kabsch / yaw Procrustes) updates;
(2) the best few get a few damped Gauss-Newton steps over latent, rotation, translation and
log-scale with KD-tree correspondences recomputed each step; (3) the cheapest goes on until the
cost stalls.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import trimesh
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from partwarp.conventions import Mode, RandomLike, as_generator, check_mode
from partwarp.geometry import (
    check_cloud,
    check_points,
    invert_pose,
    make_pose,
    principal_axis,
    transform_points,
)
from partwarp.observation import as_viewpoints
from partwarp.warp.coarse import Groups, coarse_align, nearest_grids, start_poses
from partwarp.warp.model import ShapeModel
from partwarp.warp.options import FitOptions
from partwarp.warp.refine import Problem, refine, stretched

SLENDER = 0.3  # second / first singular value below this: slender (spouts 0.1-0.23, pegs
# 0.13-0.15; mugs' handles 0.39-0.46, racks' trunks 0.36-0.41)
STRETCH_GAIN = 0.65  # a stretched fit replaces the rigid one below this share of its Chamfer.
# Seen by the benchmark's cameras (seed 1000): can spouts by the teapot's model 0.36-0.54;
# teapot spouts 0.90-0.98, rack pegs 0.77-1.05, whose stretch (0.79-1.31) was noise


@dataclass(frozen=True)
class Fit:
    """The result of a fit: world points are ``pose @ (scale * model.generate_points(latent))``,
    the points first stretched ``stretch`` times along the unit ``stretch_axis`` about
    ``stretch_centre`` (model frame; ``FitOptions.stretch_std``); :meth:`to_world` applies it
    all.

    ``latent`` (d,); ``pose`` (4, 4) object -> world; ``scale``: a float, or (3,) per model
    axis (``FitOptions.axis_scale``); ``cost``: the objective E at the optimum
    (about 1 + prior when residuals are at the noise level); ``chamfer_m``: mean distance (metres)
    of the kept observed points to the model, the easiest number to judge a fit by;
    ``iterations``: Gauss-Newton steps of the winning start.
    """

    latent: np.ndarray
    pose: np.ndarray
    scale: float | np.ndarray
    cost: float
    chamfer_m: float
    iterations: int
    time_s: float
    mode: str
    n_starts: int
    n_observed: int
    extra: dict = field(default_factory=dict)
    stretch: float = 1.0
    stretch_axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    stretch_centre: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def to_world(self, local: np.ndarray, stretch: bool = True) -> np.ndarray:
        """Model-frame points (n, 3) of the warped shape, stretched (unless ``stretch`` is
        False), scaled and posed."""
        factor = self.stretch if stretch else 1.0
        c = self.stretch_centre
        return transform_points(self.pose,
                                self.scale * (c + stretched(local - c, self.stretch_axis, factor)))

    def to_model(self, world: np.ndarray, stretch: bool = True) -> np.ndarray:
        """The inverse of :meth:`to_world`."""
        factor = self.stretch if stretch else 1.0
        c = self.stretch_centre
        local = transform_points(invert_pose(self.pose), world) / self.scale
        return c + stretched(local - c, self.stretch_axis, 1.0 / factor)

    def points(self, model: ShapeModel) -> np.ndarray:
        """The complete reconstructed surface (N, 3) in the world frame."""
        return self.to_world(model.generate_points(self.latent))

    def mesh(self, model: ShapeModel) -> trimesh.Trimesh:
        """The warped canonical mesh in the world frame."""
        mesh = model.generate_mesh(self.latent)
        mesh.vertices = self.to_world(mesh.vertices)
        return mesh

    def to_dict(self) -> dict:
        """JSON-friendly record."""
        return {"latent": self.latent.tolist(), "pose": self.pose.tolist(),
                "scale": np.asarray(self.scale).tolist(), "stretch": self.stretch,
                "stretch_axis": self.stretch_axis.tolist(),
                "stretch_centre": self.stretch_centre.tolist(), "cost": self.cost,
                "chamfer_m": self.chamfer_m, "iterations": self.iterations, "time_s": self.time_s,
                "mode": self.mode, "n_starts": self.n_starts, "n_observed": self.n_observed,
                **self.extra}


def label_groups(observed_labels: Sequence[np.ndarray], model_labels: Sequence[np.ndarray],
                 n_observed: int, n_model: int) -> Groups:
    """Match groups from labellings: one group per (labelling, label value).

    ``observed_labels[r]`` (n_observed,) and ``model_labels[r]`` (n_model,) are integer labels
    of relation/labelling ``r``; an observed point only matches model points with its label.
    """
    if len(observed_labels) != len(model_labels):
        raise ValueError(f"{len(observed_labels)} observed labellings but "
                         f"{len(model_labels)} model labellings")
    groups: Groups = []
    for r, (obs, mod) in enumerate(zip(observed_labels, model_labels, strict=True)):
        obs, mod = np.asarray(obs), np.asarray(mod)
        if obs.shape != (n_observed,) or mod.shape != (n_model,):
            raise ValueError(f"labelling {r}: expected shapes ({n_observed},) and ({n_model},), "
                             f"got {obs.shape} and {mod.shape}")
        for value in np.unique(obs):
            model_idx = np.flatnonzero(mod == value)
            if len(model_idx) == 0:
                raise ValueError(f"labelling {r}: label {value} has observed but no model points")
            groups.append((np.flatnonzero(obs == value), model_idx))
    return groups


def fit_shape(
    model: ShapeModel,
    cloud: ArrayLike,
    *,
    mode: Mode = "upright",
    rng: RandomLike = 0,
    options: FitOptions | None = None,
    viewpoints: ArrayLike | None = None,
    observed_labels: Sequence[np.ndarray] | None = None,
    model_labels: Sequence[np.ndarray] | None = None,
    occluders: ArrayLike | None = None,
) -> Fit:
    """Fit ``model`` to an observed cloud (n, 3) in the world frame.

    ``mode``: "upright" (rotation about world z only) or "any" (full SE(3)). ``rng``: a
    Generator or seed; the same seed gives the same fit. ``viewpoints`` (k, 3): the positions
    (world) of the cameras that made the cloud, if known (the free-space term of
    :class:`FitOptions`). ``observed_labels`` / ``model_labels``:
    optional sequences of integer label arrays, (n,) and (model.n_points,); see
    :func:`label_groups`. ``occluders`` (m, 3): observed points of what else the cameras saw
    (the object's other parts), which may hide the part: the free-space term does not ask for
    model points behind them. With ``FitOptions.stretch_std`` a :func:`slender` model is fitted
    twice, from the same starts, rigid and stretched; the stretched fit is kept only if its
    Chamfer is below ``STRETCH_GAIN`` times the rigid fit's.
    """
    start_time = time.perf_counter()
    opt = options or FitOptions()
    mode = check_mode(mode)
    rng = as_generator(rng)
    cloud = check_cloud(cloud, "observed cloud", min_points=opt.min_points)
    views = as_viewpoints(viewpoints)
    hiding = np.zeros((0, 3)) if occluders is None else check_points(occluders, "occluders",
                                                                      min_points=0)
    if len(views) and not model.has_mesh:
        raise ValueError("fitting with viewpoints needs outward normals: a model trained from "
                         "meshes, not point sets")
    if (observed_labels is None) != (model_labels is None):
        raise ValueError("give both observed_labels and model_labels, or neither")
    # a random subset: the cloud is already spread over the surface by the sensor
    keep = rng.permutation(len(cloud))[: opt.max_points]
    x = cloud[keep]
    if observed_labels is None or model_labels is None:
        groups = [(np.arange(len(x)), np.arange(model.n_points))]
    else:
        groups = label_groups([np.asarray(o)[keep] for o in observed_labels], model_labels,
                              len(x), model.n_points)

    is_slender = slender(model)
    if is_slender:
        opt = replace(opt, visible_weight=opt.slender_visible_weight,
                      visible_trim=opt.slender_visible_trim)
    # the fit's matrices are small: BLAS threads only contend, most on a busy machine
    with threadpool_limits(limits=1, user_api="blas"):
        stretching = opt.stretch_std is not None and is_slender
        same_starts = copy.deepcopy(rng) if stretching else rng
        fit = _fit(model, x, groups, mode, replace(opt, stretch_std=None), (views, hiding), rng,
                   start_time)
        if not stretching:
            return fit
        longer = _fit(model, x, groups, mode, opt, (views, hiding), same_starts, start_time)
    # where the rigid fit explains the cloud about as well, a stretch only adds noise
    return longer if longer.chamfer_m < STRETCH_GAIN * fit.chamfer_m else replace(
        fit, time_s=longer.time_s)


def slender(model: ShapeModel) -> bool:
    """Whether a model's mean shape is much longer than it is wide (a spout, a peg; not a
    mug's handle or a rack's trunk): its length may vary more than its warps can stretch."""
    return principal_axis(model.generate_points(None))[1] < SLENDER


def _fit(model: ShapeModel, x: np.ndarray, groups: Groups, mode: Mode, opt: FitOptions,
         cameras: tuple[np.ndarray, np.ndarray], rng: np.random.Generator,
         start_time: float) -> Fit:
    """:func:`fit_shape` after input checks: coarse starts, pruned Gauss-Newton;
    ``cameras``: their positions and the occluders."""
    mean_shape = model.generate_points(None)
    rotations, translations = start_poses(mode, opt.n_starts, rng, mean_shape, x)
    # the first points of the random subset are a smaller random subset: enough to rank starts
    coarse_groups = [(o[o < opt.coarse_points], m) for o, m in groups]
    coarse_groups = [(o, m) for o, m in coarse_groups if len(o)] or groups
    coarse_R, coarse_t, coarse_cost = coarse_align(
        mean_shape, model.normals, x, coarse_groups, rotations, translations, mode, opt,
        nearest_grids(model, mean_shape, coarse_groups))
    problem = Problem(model, x, groups, mode, opt, *cameras)
    # every kept start gets a few steps, then only the cheapest goes on (most converge alike)
    unit_size = np.zeros((3 if opt.axis_scale else 1) + (opt.stretch_std is not None))
    order = np.argsort(coarse_cost)[: opt.n_refine]
    poses = [(coarse_R[s], coarse_t[s]) for s in order]
    if mode == "any":
        poses += half_turns(mean_shape, *poses[0])
    starts = [refine(problem, R, t, np.zeros(model.n_components), unit_size,
                     opt.prune_iterations) for R, t in poses]
    _, v, R, t, log_size, _, pruned = min(starts, key=lambda result: result[0])
    left = opt.max_iterations - pruned
    if opt.free_tilt:
        problem = Problem(model, x, groups, "any", opt, *cameras, upright_start=R)
        # its best state is each run's step 0, so the result is never worse
        cost, v, R, t, log_size, chamfer_m, iterations = min(
            (refine(problem, R_s, t_s, v, log_size, left)
             for R_s, t_s in ((R, t), *tilted_to_cloud(problem, R, t, log_size))),
            key=lambda result: result[0])
    else:  # its best state is the new run's step 0, so the result is never worse
        cost, v, R, t, log_size, chamfer_m, iterations = refine(problem, R, t, v, log_size, left)
    size = np.exp(log_size)
    scale = size[:3].copy() if opt.axis_scale else float(size[0])
    stretch = float(size[-1]) if opt.stretch_std is not None else 1.0
    return Fit(latent=v, pose=make_pose(R, t), scale=scale, cost=cost, chamfer_m=chamfer_m,
               iterations=pruned + iterations, time_s=time.perf_counter() - start_time, mode=mode,
               n_starts=len(rotations), n_observed=len(x), stretch=stretch,
               stretch_axis=problem.main_axis, stretch_centre=problem.stretch_centre)


def tilted_to_cloud(problem: Problem, R: np.ndarray, t: np.ndarray,
                    log_size: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The pose (R, t) turned, about the posed mean shape's centroid, so that its main axis
    lies along the observed cloud's; none for a cloud without a clear axis.

    From the upright start alone the refinement left some pegs far steeper than any in
    training (45-60 degrees against 25-35) 6-9 degrees short of their tilt. With this start,
    on the complete clouds of 60 `wide` racks (seeds 1000-1002), the peg's interaction points
    for a hung mug lay 0.7 mm (median; p90 3.0) off the true peg's axis, against 1.5 (5.1).
    """
    axis, thinness = principal_axis(problem.x)
    if thinness >= SLENDER:
        return []
    current = R @ problem.main_axis
    turn = Rotation.align_vectors([axis if axis @ current >= 0 else -axis], [current])[0]
    centre = np.exp(log_size[0]) * R @ problem.base.mean(axis=0) + t
    return [(turn.as_matrix() @ R, centre + turn.apply(t - centre))]


def half_turns(shape: np.ndarray, R: np.ndarray,
               t: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The pose (R, t) of ``shape`` (N, 3) turned 180 degrees about each of its principal axes
    through its centroid: the near-symmetric twins (a cup upside down, a handle's C top for
    bottom) that trimmed ICP against the mean shape ranks alike but the full objective
    (facing surfaces, free space, labels) tells apart."""
    centre = shape.mean(axis=0)
    axes = np.linalg.svd(shape - centre, full_matrices=False)[2]
    out = []
    for axis in axes:
        turn = 2.0 * np.outer(axis, axis) - np.eye(3)  # 180 degrees about the axis
        out.append((R @ turn, t + R @ centre - R @ turn @ centre))
    return out
