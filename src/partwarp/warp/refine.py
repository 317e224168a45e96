"""The fit's second stage: damped Gauss-Newton over latent, rotation, translation and log-scale.

The objective is written out in :mod:`partwarp.warp.fit`; correspondences are recomputed each
step, and with camera positions the model points the cameras would see are matched to observed
points too (free space).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from partwarp.conventions import Mode
from partwarp.geometry import outward_axis, skew
from partwarp.warp.coarse import Groups, match_points
from partwarp.warp.model import ShapeModel
from partwarp.warp.options import FitOptions

OCCLUSION_MARGIN = 2.0  # model-point spacings: an occluder must lie this far in front of a
# model point to hide it (a handle meets its cup's wall at about the same depth)


@dataclass
class Problem:
    """What every Gauss-Newton run of one fit shares (built once per fit)."""

    model: ShapeModel
    x: np.ndarray
    groups: Groups
    mode: Mode
    opt: FitOptions
    views: np.ndarray  # (k, 3) camera positions; (0, 3) without the free-space term
    occluders: np.ndarray  # (m, 3) observed points that may hide the part (its object's others)
    upright_start: np.ndarray | None = None  # free tilt: the rotation the roll prior holds to

    def __post_init__(self) -> None:
        n = self.model.n_points
        self.base = self.model.points + self.model.mean[:n]  # (N, 3)
        self.comps = self.model.components[:, :n]  # (d, N, 3)
        centroid = self.base.mean(axis=0)
        centred = self.base - centroid
        self.main_axis = outward_axis(self.base)  # model frame
        # a stretch keeps the free end in place (a spout's tip: the origin is at the base)
        self.stretch_centre = centroid + self.main_axis * float((centred @ self.main_axis).max())
        if self.upright_start is not None:  # the roll prior's axis, in the world
            self.roll_axis = self.upright_start @ self.main_axis
        if len(self.views):
            self.x_tree = cKDTree(self.x)
            # visibility is a coarse z-buffer: a subset of the model points is enough
            step = max(1, n // self.opt.visible_points)
            self.visible_idx = np.arange(0, n, step)
            subset = self.base[self.visible_idx]
            self.spacing = float(np.median(cKDTree(subset).query(subset, k=2)[0][:, 1]))


def refine(problem: Problem, R: np.ndarray, t: np.ndarray, v: np.ndarray, log_size: np.ndarray,
            max_iterations: int):
    """Damped Gauss-Newton over (latent, rotation, translation, log-scale, log-stretch) from
    one state; ``log_size``: the log-scale (1,), or (3,) per model axis
    (``FitOptions.axis_scale``), then with ``FitOptions.stretch_std`` the log-stretch along the
    mean shape's main axis (``Problem.main_axis``, about ``Problem.stretch_centre``).

    Returns (cost, latent, R, t, log_size, chamfer_m, iterations) of the best state visited.
    """
    model, x, mode, opt = problem.model, problem.x, problem.mode, problem.opt
    base, comps = problem.base, problem.comps
    d = model.n_components
    prior_diag = opt.prior_weight / model.variances
    best, previous = None, np.inf
    n_rot = 1 if mode == "upright" else 3
    stretching = opt.stretch_std is not None
    k = len(log_size) - stretching  # scale entries
    size_std = np.r_[np.full(k, opt.scale_std), [opt.stretch_std] * stretching]
    u, c = problem.main_axis, problem.stretch_centre
    for it in range(max_iterations + 1):
        s = np.exp(log_size[:k])
        y = base + np.tensordot(v, comps, axes=1)
        a = float(np.exp(log_size[k])) if stretching else 1.0
        ys = c + stretched(y - c, u, a)
        q = s * ys @ R.T
        obs, mod, w, dist = match_points(q + t, x, facing_groups(problem, q + t, R), opt.trim)
        chamfer_m = float(w @ dist)  # observed -> model only: the number callers judge by
        if len(problem.views):
            idx = problem.visible_idx
            obs, mod, w = add_visible_matches(q[idx] + t, model.normals[idx] @ R.T, problem,
                                               obs, mod, w, idx)
        q_mod = np.take(q, mod, axis=0)  # as q[mod], faster (so the gathers below)
        r = q_mod + t - np.take(x, obs, axis=0)  # (m, 3)
        # the warp's effect on normals is ignored: canonical normals, rotated (and, scaled
        # per axis or stretched, sheared as a surface's normals are)
        normal = np.take(model.normals, mod, axis=0)
        if k > 1 or stretching:
            normal = _unit(stretched(normal, u, 1.0 / a) / s)
        normal = normal @ R.T
        r_plane = np.einsum("mi,mi->m", normal, r)
        prior = prior_diag @ v**2 + opt.prior_weight * float(np.sum((log_size / size_std)**2))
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
            best = (cost, v.copy(), R.copy(), t.copy(), log_size.copy(), chamfer_m, it)
        if it == max_iterations or previous - cost < opt.tolerance * cost:
            break
        previous = cost
        J = jacobian(q_mod, stretched(np.take(comps, mod, axis=1), u, a), R, s, mode,
                     opt.fit_scale, np.take(ys, mod, axis=0))  # (m, 3, p)
        if stretching:  # d/d(log a): the stretched share of each point, scaled and turned
            j_stretch = a * ((y[mod] - c) @ u)[:, None] * ((s * u) @ R.T)  # (m, 3)
            J = np.concatenate([J, j_stretch[:, :, None]], axis=2)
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
        sized = np.array([opt.fit_scale] * k + [True] * stretching)  # size entries fitted
        n_size = int(sized.sum())
        if n_size:
            H[-n_size:, -n_size:] += np.diag(opt.prior_weight / size_std[sized]**2)
            g[-n_size:] += opt.prior_weight * log_size[sized] / size_std[sized]**2
        H += 1e-3 * np.diag(np.diag(H)) + 1e-12 * np.eye(len(H))  # Levenberg damping
        delta = -np.linalg.solve(H, g)
        v = v + delta[:d]
        omega = delta[d:d + n_rot]
        rotvec = np.array([0.0, 0.0, omega[0]]) if mode == "upright" else omega
        R = Rotation.from_rotvec(rotvec).as_matrix() @ R
        t = t + delta[d + n_rot:d + n_rot + 3]
        if n_size:
            log_size = log_size.copy()
            log_size[sized] += delta[-n_size:]
    return best


def stretched(points: np.ndarray, axis: np.ndarray, factor: float) -> np.ndarray:
    """``points`` (..., 3) with their component along the unit ``axis`` times ``factor``."""
    if factor == 1.0:
        return points
    return points + (factor - 1.0) * (points @ axis)[..., None] * axis


def facing_groups(problem: Problem, points: np.ndarray, R: np.ndarray) -> Groups:
    """The match groups less the model points that face away from every camera: a camera only
    sees surface that faces it (without this a cup seen from above fits as well upside down,
    its observed inner wall matched to the outside of the far wall). Unchanged without cameras,
    and for a group that would keep no model point."""
    if not len(problem.views) or problem.opt.facing_margin is None:
        return problem.groups
    normals = problem.model.normals @ R.T
    rays = points[None] - problem.views[:, None]  # (k, N, 3)
    cosine = np.einsum("ni,kni->kn", normals, rays) / np.linalg.norm(rays, axis=2)
    facing = (cosine < problem.opt.facing_margin).any(axis=0)
    kept = [(obs, mod[facing[mod]]) for obs, mod in problem.groups]
    return [(obs, mod if len(mod) else full) for (obs, mod), (_, full) in
            zip(kept, problem.groups, strict=True)]


def jacobian(qm: np.ndarray, comps: np.ndarray, R: np.ndarray, s: np.ndarray, mode: Mode,
              fit_scale: bool, ym: np.ndarray) -> np.ndarray:
    """(m, 3, p) derivative of world points ``qm + t`` (m, 3; ``comps`` (d, m, 3) their latent
    directions, ``ym`` (m, 3) the points before scale and pose) by latent, rotation (left
    increment), translation and log-scale (``s`` (1,), or (3,) per model axis)."""
    if len(s) == 1:
        j_lat = s * np.einsum("ij,dmj->mid", R, comps)
    else:
        j_lat = np.einsum("ij,dmj->mid", R * s, comps)
    if mode == "upright":
        j_rot = np.stack([-qm[:, 1], qm[:, 0], np.zeros(len(qm))], 1)[:, :, None]
    else:
        j_rot = -skew(qm)
    blocks = [j_lat, j_rot, np.broadcast_to(np.eye(3), (len(qm), 3, 3))]
    if fit_scale:  # d/d(log s): the scaled, turned point (per axis: its part along that axis)
        blocks.append(qm[:, :, None] if len(s) == 1 else np.einsum("ik,mk->mik", R, s * ym))
    return np.concatenate(blocks, axis=2)


def add_visible_matches(points: np.ndarray, normals: np.ndarray, problem: Problem,
                         obs: np.ndarray, mod: np.ndarray, w: np.ndarray, index: np.ndarray):
    """Append (observed, model, weight) pairs for model points that a camera of ``problem``
    sees.

    ``points``, ``normals``: (n, 3) world points and outward normals of the model points
    ``index`` (n,). Returns the extended ``obs``, ``mod``, ``w``.
    """
    opt = problem.opt
    seen = np.unique(np.concatenate([seen_from(points, normals, view, problem.spacing,
                                               problem.occluders) for view in problem.views]))
    if len(seen) == 0:
        return obs, mod, w
    d, j = problem.x_tree.query(points[seen], k=1)
    n_keep = max(1, int(np.ceil((1.0 - opt.visible_trim) * len(seen))))
    kept = np.argpartition(d, n_keep - 1)[:n_keep]
    return (np.concatenate([obs, j[kept]]), np.concatenate([mod, index[seen[kept]]]),
            np.concatenate([w, np.full(n_keep, opt.visible_weight / n_keep)]))


def seen_from(points: np.ndarray, normals: np.ndarray, view: np.ndarray, spacing: float,
              occluders: np.ndarray | None = None) -> np.ndarray:
    """Indices of the points a camera at ``view`` sees: facing it, the nearest of their cell in
    an angular z-buffer whose cells are about two model-point spacings wide, and not more than
    ``OCCLUSION_MARGIN`` spacings behind the nearest point of ``occluders`` (m, 3) in their
    cell: a mug's handle behind its cup was hidden from that camera, not seen as free space."""
    rays = points - view
    depth = np.linalg.norm(rays, axis=1)
    facing = np.flatnonzero(np.einsum("ni,ni->n", normals, rays) < 0)
    if len(facing) == 0:
        return facing
    centre = rays[facing].mean(0) / depth[facing].mean()
    # image-plane coordinates about the mean viewing direction, in cells
    basis = np.linalg.svd(np.eye(3) - np.outer(centre, centre) / (centre @ centre))[0][:, :2]
    cell = 2.0 * spacing / np.median(depth[facing])
    blockers = np.zeros((0, 3)) if occluders is None else occluders - view
    blockers = blockers[blockers @ centre > 0]  # in front of the camera
    both = np.concatenate([rays[facing], blockers])  # the part's points, then the occluders'
    both_depth = np.linalg.norm(both, axis=1)
    uv = np.floor(both / both_depth[:, None] @ basis / cell).astype(np.int64)
    uv -= uv.min(axis=0)
    key = uv[:, 0] * (uv[:, 1].max() + 1) + uv[:, 1]  # one integer per cell
    own_key, blocker_key = key[: len(facing)], key[len(facing):]
    first = _first_per_cell(own_key, depth[facing])
    seen, seen_key = facing[first], own_key[first]
    if not len(blockers):
        return seen
    nearest = _first_per_cell(blocker_key, both_depth[len(facing):])  # sorted by cell
    cells, cell_depth = blocker_key[nearest], both_depth[len(facing):][nearest]
    at = np.minimum(np.searchsorted(cells, seen_key), len(cells) - 1)
    hidden = (cells[at] == seen_key) & (cell_depth[at] < depth[seen] - OCCLUSION_MARGIN * spacing)
    return seen[~hidden]


def _first_per_cell(key: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """Indices of the nearest point (least ``depth``) of every cell ``key``."""
    order = np.lexsort((depth, key))
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order][1:] != key[order][:-1]
    return order[first]


def _unit(vectors: np.ndarray) -> np.ndarray:
    return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)
