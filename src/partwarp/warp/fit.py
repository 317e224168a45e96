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
label value and labelling. With known camera positions (``FitOptions.viewpoints``) the model
points a camera would see are matched to their nearest observed points as well (free space).

Algorithm: (1) many rigid starts (yaws, or rotations for any pose) are aligned at once against the
mean shape by a few vectorised trimmed-ICP steps with closed-form (Kabsch / yaw Procrustes) updates;
(2) the best few get a few damped Gauss-Newton steps over latent, rotation, translation and
log-scale with KD-tree correspondences recomputed each step; (3) the cheapest goes on until the
cost stalls.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from partwarp.geometry import check_points, make_pose, transform_points
from partwarp.warp.model import ShapeModel

Mode = Literal["upright", "any"]
Groups = list[tuple[np.ndarray, np.ndarray]]
"""Match groups: (observed indices, model-point indices); each observed point of a group is
matched to its nearest model point among the group's model points."""


@dataclass(frozen=True)
class FitOptions:
    """Settings of :func:`fit_shape`; lengths in metres.

    ``n_starts``: rigid starts (default 12 yaws upright, 60 rotations any pose);
    ``coarse_points``: observed points used to rank starts; ``n_refine``: starts that get
    ``prune_iterations`` Gauss-Newton steps before all but the cheapest are dropped;
    ``max_points``: observed points kept (random subset); ``noise``: residual scale of the data
    term; ``trim``: fraction of worst matches dropped; ``robust_scale``: Cauchy loss scale;
    ``point_weight``: weight of the point-to-point residual next to the point-to-plane one (keeps
    sliding along flat surfaces in check); ``scale_std``: prior std of log-scale
    (``fit_scale=False`` fixes s = 1).
    ``viewpoints``: the positions (world) of the cameras that made the cloud, if known. Then model
    points that a camera would see (facing it and first along their ray) must also lie near
    observed points, with total weight ``visible_weight`` and the worst ``visible_trim`` dropped:
    the one-sided Chamfer alone cannot tell a cup from the same cup upside down, nor penalise
    surface invented where the cameras saw free space (a peg reconstructed longer than it is).
    Needs outward normals (models trained from meshes) and a cloud that holds all the cameras
    saw of the part (a part hidden by another part is not modelled). ``visible_points``: model
    points (an even subset) tested for visibility, for speed.
    ``free_tilt`` (upright fits): the starts are upright, the final refinement turns about every
    axis: for a part whose tilt differs between objects more than its model can warp (a rack's
    peg, 25-35 degrees steep in training, 10-60 on new racks). ``roll_weight`` (per rad^2) holds
    the turn about the part's own main axis to the upright start: the data cannot tell a peg's
    roll, which would turn its interaction points, and the hung mug with them.
    """

    n_starts: int | None = None
    n_refine: int = 3
    prune_iterations: int = 3
    coarse_iterations: int = 8
    coarse_points: int = 150
    max_iterations: int = 30
    tolerance: float = 1e-4
    trim: float = 0.0
    robust_scale: float = 0.005
    point_weight: float = 0.1
    noise: float = 0.002
    prior_weight: float = 0.01
    fit_scale: bool = True
    scale_std: float = 0.05
    max_points: int = 500
    min_points: int = 10
    viewpoints: tuple[tuple[float, float, float], ...] = ()
    visible_weight: float = 1.0
    visible_trim: float = 0.05
    visible_points: int = 500
    free_tilt: bool = False
    roll_weight: float = 100.0


@dataclass(frozen=True)
class Fit:
    """The result of a fit: world points are ``pose @ (scale * model.generate_points(latent))``.

    ``latent`` (d,); ``pose`` (4, 4) object -> world; ``cost``: the objective E at the optimum
    (about 1 + prior when residuals are at the noise level); ``chamfer_m``: mean distance (metres)
    of the kept observed points to the model, the easiest number to judge a fit by;
    ``iterations``: Gauss-Newton steps of the winning start.
    """

    latent: np.ndarray
    pose: np.ndarray
    scale: float
    cost: float
    chamfer_m: float
    iterations: int
    time_s: float
    mode: str
    n_starts: int
    n_observed: int
    extra: dict = field(default_factory=dict)

    def points(self, model: ShapeModel) -> np.ndarray:
        """The complete reconstructed surface (N, 3) in the world frame."""
        return transform_points(self.pose, self.scale * model.generate_points(self.latent))

    def mesh(self, model: ShapeModel) -> trimesh.Trimesh:
        """The warped canonical mesh in the world frame."""
        mesh = model.generate_mesh(self.latent)
        mesh.vertices = transform_points(self.pose, self.scale * mesh.vertices)
        return mesh

    def to_dict(self) -> dict:
        """JSON-friendly record."""
        return {"latent": self.latent.tolist(), "pose": self.pose.tolist(), "scale": self.scale,
                "cost": self.cost, "chamfer_m": self.chamfer_m, "iterations": self.iterations,
                "time_s": self.time_s, "mode": self.mode, "n_starts": self.n_starts,
                "n_observed": self.n_observed, **self.extra}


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
    cloud: np.ndarray,
    mode: Mode = "upright",
    rng: np.random.Generator | int = 0,
    options: FitOptions | None = None,
    observed_labels: Sequence[np.ndarray] | None = None,
    model_labels: Sequence[np.ndarray] | None = None,
) -> Fit:
    """Fit ``model`` to an observed cloud (n, 3) in the world frame.

    ``mode``: "upright" (rotation about world z only) or "any" (full SE(3)). ``rng``: a
    Generator or seed; the same seed gives the same fit. ``observed_labels`` / ``model_labels``:
    optional sequences of integer label arrays, (n,) and (model.n_points,); see
    :func:`label_groups`.
    """
    start_time = time.perf_counter()
    opt = options or FitOptions()
    if mode not in ("upright", "any"):
        raise ValueError(f"mode must be 'upright' or 'any', got {mode!r}")
    rng = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
    cloud = check_points(cloud, "observed cloud", min_points=opt.min_points)
    if opt.viewpoints and not model.has_mesh:
        raise ValueError("FitOptions.viewpoints needs outward normals: a model trained from "
                         "meshes, not point sets")
    if (observed_labels is None) != (model_labels is None):
        raise ValueError("give both observed_labels and model_labels, or neither")
    # a random subset: the cloud is already spread over the surface by the sensor
    keep = rng.permutation(len(cloud))[: opt.max_points]
    x = cloud[keep]
    if observed_labels is None:
        groups = [(np.arange(len(x)), np.arange(model.n_points))]
    else:
        groups = label_groups([np.asarray(o)[keep] for o in observed_labels], model_labels,
                              len(x), model.n_points)

    # the fit's matrices are small: BLAS threads only contend, most on a busy machine
    with threadpool_limits(limits=1, user_api="blas"):
        return _fit(model, x, groups, mode, opt, rng, start_time)


def _fit(model: ShapeModel, x: np.ndarray, groups: Groups, mode: Mode, opt: FitOptions,
         rng: np.random.Generator, start_time: float) -> Fit:
    """:func:`fit_shape` after input checks: coarse starts, pruned Gauss-Newton."""
    mean_shape = model.generate_points(None)
    rotations = _start_rotations(mode, opt.n_starts, rng)
    # the first points of the random subset are a smaller random subset: enough to rank starts
    coarse_groups = [(o[o < opt.coarse_points], m) for o, m in groups]
    coarse_groups = [(o, m) for o, m in coarse_groups if len(o)] or groups
    coarse_R, coarse_t, coarse_cost = _coarse_align(mean_shape, x, coarse_groups, rotations,
                                                    mode, opt)
    problem = _Problem(model, x, groups, mode, opt)
    # every kept start gets a few steps, then only the cheapest goes on (most converge alike)
    starts = [_refine(problem, coarse_R[s], coarse_t[s], np.zeros(model.n_components), 0.0,
                      opt.prune_iterations) for s in np.argsort(coarse_cost)[: opt.n_refine]]
    _, v, R, t, scale, _, pruned = min(starts, key=lambda result: result[0])
    if opt.free_tilt:
        problem = _Problem(model, x, groups, "any", opt, upright_start=R)
    # its best state is the new run's step 0, so the result is never worse
    cost, v, R, t, scale, chamfer_m, iterations = _refine(problem, R, t, v, np.log(scale),
                                                          opt.max_iterations - pruned)
    return Fit(latent=v, pose=make_pose(R, t), scale=scale, cost=cost, chamfer_m=chamfer_m,
               iterations=pruned + iterations, time_s=time.perf_counter() - start_time, mode=mode,
               n_starts=len(rotations), n_observed=len(x))


def _start_rotations(mode: Mode, n_starts: int | None, rng: np.random.Generator) -> np.ndarray:
    """(S, 3, 3) start rotations: evenly spaced yaws, or a rotation group / random rotations."""
    if mode == "upright":
        n = n_starts or 12
        yaws = rng.uniform(0, 2 * np.pi / n) + np.arange(n) * 2 * np.pi / n
        return _yaw_matrices(yaws)
    n = n_starts or 60
    offset = Rotation.random(random_state=rng)
    if n == 60:  # the icosahedral group covers SO(3) evenly (max gap about 37 degrees)
        return (offset * Rotation.create_group("I")).as_matrix()
    return (offset * Rotation.random(n, random_state=rng)).as_matrix()


def _match(points: np.ndarray, x: np.ndarray, groups: Groups, trim: float):
    """Trimmed nearest-model-point matches for every group.

    Returns observed indices, model indices, weights (summing to 1) and distances, all (m,).
    """
    obs_all, mod_all, w_all, d_all = [], [], [], []
    for obs, mod in groups:
        # one tree per group and step: the model moves and warps between steps
        d, j = _tree(points[mod]).query(x[obs], k=1)
        n_keep = max(1, int(np.ceil((1.0 - trim) * len(obs))))
        kept = np.argpartition(d, n_keep - 1)[:n_keep] if n_keep < len(obs) else slice(None)
        obs_all.append(obs[kept])
        mod_all.append(mod[j[kept]])
        d_all.append(d[kept])
        w_all.append(np.full(n_keep, 1.0 / (n_keep * len(groups))))
    return (np.concatenate(obs_all), np.concatenate(mod_all), np.concatenate(w_all),
            np.concatenate(d_all))


def _coarse_align(shape: np.ndarray, x: np.ndarray, groups: Groups, rotations: np.ndarray,
                  mode: Mode, opt: FitOptions):
    """Vectorised trimmed ICP of the mean shape from S start rotations.

    Returns rotations (S, 3, 3), translations (S, 3) and the weighted mean squared residual (S,).
    """
    trees = [_tree(shape[mod]) for _, mod in groups]
    R = rotations.copy()
    t = x.mean(0) - np.einsum("sij,j->si", R, shape.mean(0))
    n_groups = len(groups)
    for it in range(opt.coarse_iterations + 1):
        src, dst, wts, cost = [], [], [], 0.0
        for (obs, mod), tree in zip(groups, trees, strict=True):
            # observed points in each start's model frame: R^T (x - t), (S, m, 3)
            z = np.einsum("sji,smj->smi", R, x[obs][None] - t[:, None])
            d, j = tree.query(z.reshape(-1, 3), k=1)
            d, j = d.reshape(len(R), -1), j.reshape(len(R), -1)
            n_keep = max(1, int(np.ceil((1.0 - opt.trim) * len(obs))))
            kept = np.argsort(d, axis=1)[:, :n_keep]
            cost = cost + (np.take_along_axis(d, kept, 1) ** 2).mean(1) / n_groups
            src.append(shape[mod][np.take_along_axis(j, kept, 1)])
            dst.append(x[obs][kept])
            wts.append(np.full(n_keep, 1.0 / (n_keep * n_groups)))
        if it == opt.coarse_iterations:
            return R, t, cost
        R, t = _weighted_rigid(np.concatenate(src, 1), np.concatenate(dst, 1),
                               np.concatenate(wts), mode)
    raise AssertionError("unreachable")


def _weighted_rigid(a: np.ndarray, b: np.ndarray, w: np.ndarray, mode: Mode):
    """Batched weighted least-squares rigid maps a -> b; a, b (S, m, 3), w (m,) summing to 1.

    Upright: rotation about z only (2-D Procrustes); any: Kabsch with reflection guard.
    """
    mu_a, mu_b = np.einsum("m,smi->si", w, a), np.einsum("m,smi->si", w, b)
    ac, bc = a - mu_a[:, None], b - mu_b[:, None]
    H = np.einsum("m,smi,smj->sij", w, ac, bc)
    if mode == "upright":
        theta = np.arctan2(H[:, 0, 1] - H[:, 1, 0], H[:, 0, 0] + H[:, 1, 1])
        R = _yaw_matrices(theta)
    else:
        U, _, Vt = np.linalg.svd(H)
        sign = np.sign(np.linalg.det(np.einsum("sji,skj->sik", Vt, U)))
        D = np.tile(np.eye(3), (len(H), 1, 1))
        D[:, 2, 2] = sign
        R = np.einsum("sji,sjk,slk->sil", Vt, D, U)
    return R, mu_b - np.einsum("sij,sj->si", R, mu_a)


@dataclass
class _Problem:
    """What every Gauss-Newton run of one fit shares (built once per fit)."""

    model: ShapeModel
    x: np.ndarray
    groups: Groups
    mode: Mode
    opt: FitOptions
    upright_start: np.ndarray | None = None  # free tilt: the rotation the roll prior holds to

    def __post_init__(self) -> None:
        n = self.model.n_points
        self.base = self.model.points + self.model.mean[:n]  # (N, 3)
        self.comps = self.model.components[:, :n]  # (d, N, 3)
        if self.upright_start is not None:  # the mean shape's main axis, in the world
            centred = self.base - self.base.mean(axis=0)
            self.roll_axis = self.upright_start @ np.linalg.svd(centred, full_matrices=False)[2][0]
        self.views = np.asarray(self.opt.viewpoints, dtype=np.float64).reshape(-1, 3)
        if len(self.views):
            self.x_tree = cKDTree(self.x)
            # visibility is a coarse z-buffer: a subset of the model points is enough
            step = max(1, n // self.opt.visible_points)
            self.visible_idx = np.arange(0, n, step)
            subset = self.base[self.visible_idx]
            self.spacing = float(np.median(cKDTree(subset).query(subset, k=2)[0][:, 1]))


def _refine(problem: _Problem, R: np.ndarray, t: np.ndarray, v: np.ndarray, log_s: float,
            max_iterations: int):
    """Damped Gauss-Newton over (latent, rotation, translation, log-scale) from one state.

    Returns (cost, latent, R, t, scale, chamfer_m, iterations) of the best state visited.
    """
    model, x, groups, mode, opt = (problem.model, problem.x, problem.groups, problem.mode,
                                   problem.opt)
    base, comps = problem.base, problem.comps
    d = model.n_components
    prior_diag = opt.prior_weight / model.variances
    best, previous = None, np.inf
    n_rot = 1 if mode == "upright" else 3
    for it in range(max_iterations + 1):
        s = np.exp(log_s)
        y = base + np.tensordot(v, comps, axes=1)
        q = s * y @ R.T
        obs, mod, w, dist = _match(q + t, x, groups, opt.trim)
        chamfer_m = float(w @ dist)  # observed -> model only: the number callers judge by
        if len(problem.views):
            idx = problem.visible_idx
            obs, mod, w = _add_visible_matches(q[idx] + t, model.normals[idx] @ R.T,
                                               problem.x_tree, problem.views, problem.spacing,
                                               obs, mod, w, opt, idx)
        r = q[mod] + t - x[obs]  # (m, 3)
        # the warp's effect on normals is ignored: canonical normals, rotated
        normal = model.normals[mod] @ R.T  # (m, 3)
        r_plane = np.einsum("mi,mi->m", normal, r)
        prior = prior_diag @ v**2 + opt.prior_weight * (log_s / opt.scale_std) ** 2
        if problem.upright_start is not None:
            roll = float(Rotation.from_matrix(R @ problem.upright_start.T).as_rotvec()
                         @ problem.roll_axis)
            prior += opt.roll_weight * roll**2
        # Cauchy loss c^2 log(1 + e / c^2) of the squared residual e: strays far from the
        # model lose their pull, points a few mm off (a hidden base edge) keep most of it
        e = r_plane**2 + opt.point_weight * (r**2).sum(1)
        c2 = opt.robust_scale**2
        data = w @ (c2 * np.log1p(e / c2)) / opt.noise**2
        cost = float(data + prior)
        if best is None or cost < best[0]:
            best = (cost, v.copy(), R.copy(), t.copy(), float(s), chamfer_m, it)
        if it == max_iterations or previous - cost < opt.tolerance * cost:
            break
        previous = cost
        J = _jacobian(q[mod], comps[:, mod], R, s, mode, opt.fit_scale)  # (m, 3, p)
        J_plane = np.einsum("mi,mip->mp", normal, J)  # (m, p), normal held fixed
        wn = w / (1.0 + e / c2) / opt.noise**2  # IRLS weights of the Cauchy loss
        H = (J_plane * wn[:, None]).T @ J_plane
        g = (J_plane * wn[:, None]).T @ r_plane
        if opt.point_weight > 0:
            Jw = J * (opt.point_weight * wn)[:, None, None]
            H += np.einsum("mip,miq->pq", Jw, J)
            g += np.einsum("mip,mi->p", Jw, r)
        H[:d, :d] += np.diag(prior_diag)
        if problem.upright_start is not None:  # left increments: d(roll)/d(omega) ~ axis
            H[d:d + 3, d:d + 3] += opt.roll_weight * np.outer(problem.roll_axis,
                                                              problem.roll_axis)
            g[d:d + 3] += opt.roll_weight * roll * problem.roll_axis
        g[:d] += prior_diag * v
        if opt.fit_scale:
            H[-1, -1] += opt.prior_weight / opt.scale_std**2
            g[-1] += opt.prior_weight * log_s / opt.scale_std**2
        H += 1e-3 * np.diag(np.diag(H)) + 1e-12 * np.eye(len(H))  # Levenberg damping
        delta = -np.linalg.solve(H, g)
        v = v + delta[:d]
        omega = delta[d:d + n_rot]
        rotvec = np.array([0.0, 0.0, omega[0]]) if mode == "upright" else omega
        R = Rotation.from_rotvec(rotvec).as_matrix() @ R
        t = t + delta[d + n_rot:d + n_rot + 3]
        if opt.fit_scale:
            log_s += delta[-1]
    return best


def _jacobian(qm: np.ndarray, comps: np.ndarray, R: np.ndarray, s: float, mode: Mode,
              fit_scale: bool) -> np.ndarray:
    """(m, 3, p) derivative of world points ``qm + t`` (m, 3; ``comps`` (d, m, 3) their latent
    directions) by latent, rotation (left increment), translation and log-scale."""
    j_lat = s * np.einsum("ij,dmj->mid", R, comps)
    if mode == "upright":
        j_rot = np.stack([-qm[:, 1], qm[:, 0], np.zeros(len(qm))], 1)[:, :, None]
    else:
        j_rot = -_skew(qm)
    blocks = [j_lat, j_rot, np.broadcast_to(np.eye(3), (len(qm), 3, 3))]
    if fit_scale:
        blocks.append(qm[:, :, None])
    return np.concatenate(blocks, axis=2)


def _add_visible_matches(points: np.ndarray, normals: np.ndarray, x_tree: cKDTree,
                         views: np.ndarray, spacing: float, obs: np.ndarray, mod: np.ndarray,
                         w: np.ndarray, opt: FitOptions, index: np.ndarray):
    """Append (observed, model, weight) pairs for model points that a camera in ``views``
    (k, 3) sees.

    ``points``, ``normals``: (n, 3) world points and outward normals of the model points
    ``index`` (n,). Returns the extended ``obs``, ``mod``, ``w``.
    """
    seen = np.unique(np.concatenate([_seen_from(points, normals, view, spacing)
                                     for view in views]))
    if len(seen) == 0:
        return obs, mod, w
    d, j = x_tree.query(points[seen], k=1)
    n_keep = max(1, int(np.ceil((1.0 - opt.visible_trim) * len(seen))))
    kept = np.argpartition(d, n_keep - 1)[:n_keep]
    return (np.concatenate([obs, j[kept]]), np.concatenate([mod, index[seen[kept]]]),
            np.concatenate([w, np.full(n_keep, opt.visible_weight / n_keep)]))


def _seen_from(points: np.ndarray, normals: np.ndarray, view: np.ndarray,
               spacing: float) -> np.ndarray:
    """Indices of the points a camera at ``view`` sees: facing it and the nearest of their
    cell in an angular z-buffer whose cells are about two model-point spacings wide."""
    rays = points - view
    depth = np.linalg.norm(rays, axis=1)
    facing = np.flatnonzero(np.einsum("ni,ni->n", normals, rays) < 0)
    if len(facing) == 0:
        return facing
    centre = rays[facing].mean(0) / depth[facing].mean()
    # image-plane coordinates about the mean viewing direction, in cells
    basis = np.linalg.svd(np.eye(3) - np.outer(centre, centre) / (centre @ centre))[0][:, :2]
    cell = 2.0 * spacing / np.median(depth[facing])
    uv = np.floor((rays[facing] / depth[facing, None]) @ basis / cell).astype(np.int64)
    uv -= uv.min(axis=0)
    key = uv[:, 0] * (uv[:, 1].max() + 1) + uv[:, 1]  # one integer per cell
    order = np.lexsort((depth[facing], key))
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order][1:] != key[order][:-1]
    return facing[order[first]]


def _tree(points: np.ndarray) -> cKDTree:
    """A KD-tree built for one use: unbalanced, uncompacted nodes build 2-3x faster."""
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


def _yaw_matrices(yaws: np.ndarray) -> np.ndarray:
    """(S,) angles -> (S, 3, 3) rotations about z."""
    c, s = np.cos(yaws), np.sin(yaws)
    R = np.zeros((len(yaws), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def _skew(p: np.ndarray) -> np.ndarray:
    """(m, 3) -> (m, 3, 3) cross-product matrices [p]x."""
    z = np.zeros(len(p))
    return np.stack([np.stack([z, -p[:, 2], p[:, 1]], 1),
                     np.stack([p[:, 2], z, -p[:, 0]], 1),
                     np.stack([-p[:, 1], p[:, 0], z], 1)], 1)
