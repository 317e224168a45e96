"""The fit's first stage: many rigid starts aligned at once against the mean shape.

Vectorised trimmed ICP over all starts (a yaw Procrustes upright, a point-to-plane Gauss-Newton
step in any pose), plus the nearest-point matching within match groups that both stages share.
"""

from __future__ import annotations

import weakref
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from partwarp.conventions import Mode
from partwarp.geometry import skew
from partwarp.warp.options import FitOptions

Groups = list[tuple[np.ndarray, np.ndarray]]
"""Match groups: (observed indices, model-point indices); each observed point of a group is
matched to its nearest model point among the group's model points."""


UPRIGHT_STARTS = 12  # evenly spaced yaws
ICOSAHEDRAL_STARTS = 60  # the icosahedral group covers SO(3) evenly (max gap about 37 degrees)
SHIFT = 0.5  # any pose: each rotation also starts this many rms radii of the mean shape to either
# side of the cloud's centroid along its thinnest axis. A view of one side of an object has its
# centroid off the object's, towards the camera: about along the thinnest axis of a shell seen
# from one side (which side is unknown without the camera). From the centroid alone, 2 of 10
# whole-mug views (benchmarks/fit_accuracy.py's, seed 1000) had no start that the steps took
# within 20 degrees of the truth
GRID_CELLS = 40  # cells along the longest side of a NearestGrid's box
GRID_CANDIDATES = 8  # points per cell
GRID_PAD = 0.25  # the box around the points, in their longest extent


def start_rotations(mode: Mode, n_starts: int | None, rng: np.random.Generator) -> np.ndarray:
    """(S, 3, 3) start rotations: evenly spaced yaws upright; in any pose the icosahedral group
    (randomly turned) for the default ``ICOSAHEDRAL_STARTS``, else random rotations."""
    if mode == "upright":
        n = n_starts or UPRIGHT_STARTS
        yaws = rng.uniform(0, 2 * np.pi / n) + np.arange(n) * 2 * np.pi / n
        return yaw_matrices(yaws)
    n = n_starts or ICOSAHEDRAL_STARTS
    offset = Rotation.random(random_state=rng)
    if n == ICOSAHEDRAL_STARTS:
        return (offset * Rotation.create_group("I")).as_matrix()
    return (offset * Rotation.random(n, random_state=rng)).as_matrix()


def start_poses(mode: Mode, n_starts: int | None, rng: np.random.Generator, shape: np.ndarray,
                x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start rotations (S, 3, 3) of :func:`start_rotations` and translations (S, 3) that put
    the mean shape's (N, 3) centroid on the observed cloud's (n, 3), in any pose also
    ``SHIFT`` to either side of it."""
    rotations = start_rotations(mode, n_starts, rng)
    centres = [x.mean(0)]
    if mode == "any":
        thinnest = np.linalg.svd(x - x.mean(0), full_matrices=False)[2][2]
        radius = np.sqrt(((shape - shape.mean(0))**2).sum(1).mean())
        centres += [x.mean(0) + sign * SHIFT * radius * thinnest for sign in (-1.0, 1.0)]
    R = np.concatenate([rotations] * len(centres))
    t = np.concatenate([c - rotations @ shape.mean(0) for c in centres])
    return R, t


class NearestGrid:
    """Approximate nearest points for the coarse stage, about 10x faster than a KD-tree query
    (27,000 queries near a 5000-point mug: 2.3 ms against 20-28; 5.4 with fancy indexing): a grid
    over the points' box (padded by ``GRID_PAD``) whose cells each hold the ``GRID_CANDIDATES``
    points nearest their centre; a query gets the nearest of its cell's. On the coarse stage's
    queries of a mug (mean shape, 5000 points) 96% were exact, the others 0.015 mm farther on
    average."""

    def __init__(self, points: np.ndarray) -> None:
        lo, hi = points.min(0), points.max(0)
        pad = GRID_PAD * float((hi - lo).max())
        self.lo = lo - pad
        self.cell = float((hi - lo).max() + 2 * pad) / GRID_CELLS
        self.shape = np.ceil((hi - lo + 2 * pad) / self.cell).astype(np.int64)
        self.strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1])
        centres = self.lo + self.cell * (np.indices(self.shape).reshape(3, -1).T + 0.5)
        k = min(GRID_CANDIDATES, len(points))
        self.tree = kd_tree(points)  # kept: the coarse stage's final ranking matches exactly
        self.candidates = self.tree.query(centres, k=k)[1].reshape(len(centres), k)
        # their coordinates per cell, (cells, 3, k), single precision: half the memory traffic
        # of a query, and each coordinate's k candidates side by side
        self.candidate_points = np.ascontiguousarray(
            points[self.candidates].astype(np.float32).transpose(0, 2, 1))

    def query(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances (m,) and indices (m,) of the (approximately) nearest points of z (m, 3)."""
        ijk = ((z - self.lo) / self.cell).astype(np.int64)
        cell = np.clip(ijk, 0, self.shape - 1, out=ijk) @ self.strides
        near = np.take(self.candidate_points, cell, axis=0)  # as [cell], 6x faster
        zf = z.astype(np.float32)
        d2 = np.square(near[:, 0] - zf[:, :1])
        d2 += np.square(near[:, 1] - zf[:, 1:2])
        d2 += np.square(near[:, 2] - zf[:, 2:])
        best = d2.argmin(1)
        return (np.sqrt(np.take_along_axis(d2, best[:, None], 1)[:, 0], dtype=np.float64),
                np.take(self.candidates, cell * self.candidates.shape[1] + best))


_GRIDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def nearest_grids(owner: object, shape: np.ndarray, groups: Groups) -> list[NearestGrid]:
    """The grid of every group's model points of ``shape``, built once per ``owner`` (the
    immutable shape model whose mean shape it is) and group."""
    built = _GRIDS.setdefault(owner, {})
    keys = [mod.tobytes() for _, mod in groups]
    for key, (_, mod) in zip(keys, groups, strict=True):
        if key not in built:
            built[key] = NearestGrid(shape[mod])
    return [built[key] for key in keys]


def match_points(points: np.ndarray, x: np.ndarray, groups: Groups, trim: float):
    """Trimmed nearest-model-point matches for every group.

    Returns observed indices, model indices, weights (summing to 1) and distances, all (m,).
    """
    obs_all, mod_all, w_all, d_all = [], [], [], []
    for obs, mod in groups:
        # one tree per group and step: the model moves and warps between steps
        d, j = kd_tree(np.take(points, mod, axis=0)).query(x[obs], k=1)
        n_keep = max(1, int(np.ceil((1.0 - trim) * len(obs))))
        kept = np.argpartition(d, n_keep - 1)[:n_keep] if n_keep < len(obs) else slice(None)
        obs_all.append(obs[kept])
        mod_all.append(mod[j[kept]])
        d_all.append(d[kept])
        w_all.append(np.full(n_keep, 1.0 / (n_keep * len(groups))))
    return (np.concatenate(obs_all), np.concatenate(mod_all), np.concatenate(w_all),
            np.concatenate(d_all))


def coarse_align(shape: np.ndarray, normals: np.ndarray, x: np.ndarray, groups: Groups,
                 rotations: np.ndarray, translations: np.ndarray, mode: Mode, opt: FitOptions,
                 lookups: Sequence[NearestGrid] | None = None):
    """Vectorised trimmed ICP of the mean shape (N, 3), with its normals, from S start poses
    (rotations (S, 3, 3), translations (S, 3)); ``lookups``: each group's :class:`NearestGrid`
    (built here if None).

    Upright, each step is the closed-form yaw Procrustes of the point-to-point matches. In any
    pose it is one Gauss-Newton step of the point-to-plane residual plus ``point_weight`` times
    the point-to-point one (as the refinement's), linearised about the matches' centroid:
    point-to-point ICP slides along a cup's smooth walls and, from 30 degrees off (about the
    icosahedral starts' largest gap), did not reach the right turn in 8 steps. Upright, the
    point-to-point optimum is the better start for what the refinement's point-to-plane
    objective hardly sees (a cup's yaw against its labels, a peg's slide along its axis).
    After ``coarse_prune_iterations`` steps only the ``coarse_keep`` (at least ``n_refine``)
    cheapest starts go on.
    Returns rotations, translations and the weighted mean squared point distance (the starts'
    ranking) of the starts that went on.
    """
    # each group's observed points, model points and normals, gathered once for every step
    gathered = [(x[obs], shape[mod], normals[mod]) for obs, mod in groups]
    if lookups is None:
        lookups = [NearestGrid(points) for _, points, _ in gathered]
    R, t = rotations.copy(), translations.copy()
    n_groups = len(groups)
    for it in range(opt.coarse_iterations + 1):
        src, src_n, dst, wts, cost = [], [], [], [], 0.0
        for (seen, points, point_normals), lookup in zip(gathered, lookups, strict=True):
            # observed points in each start's model frame: R^T (x - t), (S, m, 3)
            z = np.matmul(seen[None] - t[:, None], R)
            # the steps match approximately, the final ranking exactly
            d, j = (lookup.tree.query(z.reshape(-1, 3), k=1) if it == opt.coarse_iterations
                    else lookup.query(z.reshape(-1, 3)))
            d, j = d.reshape(len(R), -1), j.reshape(len(R), -1)
            n_keep = max(1, int(np.ceil((1.0 - opt.trim) * len(seen))))
            if n_keep < len(seen):
                kept = np.argsort(d, axis=1)[:, :n_keep]
                d, j = np.take_along_axis(d, kept, 1), np.take_along_axis(j, kept, 1)
                dst.append(seen[kept])
            else:
                dst.append(np.broadcast_to(seen, (len(R), *seen.shape)))
            cost = cost + (d**2).mean(1) / n_groups
            src.append(np.take(points, j, axis=0))  # as points[j], 5x faster for 2-D j
            src_n.append(np.take(point_normals, j, axis=0))
            wts.append(np.full(n_keep, 1.0 / (n_keep * n_groups)))
        if it == opt.coarse_iterations:
            return R, t, cost
        if it == opt.coarse_prune_iterations and len(R) > max(opt.coarse_keep, opt.n_refine):
            going_on = np.argsort(cost)[: max(opt.coarse_keep, opt.n_refine)]
            R, t = R[going_on], t[going_on]
            src, src_n, dst = ([a[going_on] for a in arrays] for arrays in (src, src_n, dst))
        model_points, w = np.concatenate(src, 1), np.concatenate(wts)
        if mode == "upright":
            R, t = yaw_procrustes(model_points, np.concatenate(dst, 1), w)
        else:
            R, t = plane_step(model_points, np.concatenate(src_n, 1), np.concatenate(dst, 1), w,
                              R, t, opt.point_weight)
    raise AssertionError("unreachable")


def plane_step(y: np.ndarray, n0: np.ndarray, x: np.ndarray, w: np.ndarray, R: np.ndarray,
               t: np.ndarray, point_weight: float):
    """One batched Gauss-Newton step (SE(3)) of model points ``y`` (S, m, 3) with normals ``n0``
    onto observed ``x`` (S, m, 3), weights ``w`` (m,): the new (R, t)."""
    p = np.matmul(y, R.transpose(0, 2, 1)) + t[:, None]
    n = np.matmul(n0, R.transpose(0, 2, 1))
    centre = np.einsum("m,smi->si", w, x)
    q = p - centre[:, None]
    r = p - x
    # unknowns: the turn, then the translation; point-to-plane rows [q x n, n]; the
    # point-to-point rows [-[q]_x, I] are summed in closed form (their J^T J and J^T r)
    J_plane = np.concatenate([np.cross(q, n), n], axis=2)  # (S, m, 6)
    r_plane = np.einsum("smi,smi->sm", n, r)
    wq = w[:, None] * q
    sum_q, sum_qq = wq.sum(1), np.matmul(wq.transpose(0, 2, 1), q)
    H_point = np.zeros((len(R), 6, 6))
    H_point[:, :3, :3] = np.trace(sum_qq, axis1=1, axis2=2)[:, None, None] * np.eye(3) - sum_qq
    H_point[:, :3, 3:] = skew(sum_q)
    H_point[:, 3:, :3] = -skew(sum_q)
    H_point[:, 3:, 3:] = w.sum() * np.eye(3)
    g_point = np.concatenate([np.cross(wq, r).sum(1), np.einsum("m,smi->si", w, r)], axis=1)
    H = np.matmul((w[:, None] * J_plane).transpose(0, 2, 1), J_plane) + point_weight * H_point
    g = np.einsum("m,smk,sm->sk", w, J_plane, r_plane) + point_weight * g_point
    H += 1e-9 * np.eye(6)  # a start matched to one flat patch is rank-deficient
    step = -np.linalg.solve(H, g[..., None])[..., 0]
    turn = Rotation.from_rotvec(step[:, :3]).as_matrix()
    R_new = np.einsum("sij,sjk->sik", turn, R)
    t_new = np.einsum("sij,sj->si", turn, t - centre) + centre + step[:, 3:]
    return R_new, t_new


def yaw_procrustes(a: np.ndarray, b: np.ndarray, w: np.ndarray):
    """Batched weighted least-squares maps a -> b turning about z only (2-D Procrustes); a, b
    (S, m, 3), w (m,) summing to 1."""
    mu_a, mu_b = np.einsum("m,smi->si", w, a), np.einsum("m,smi->si", w, b)
    ac, bc = a - mu_a[:, None], b - mu_b[:, None]
    H = np.einsum("m,smi,smj->sij", w, ac, bc)
    R = yaw_matrices(np.arctan2(H[:, 0, 1] - H[:, 1, 0], H[:, 0, 0] + H[:, 1, 1]))
    return R, mu_b - np.einsum("sij,sj->si", R, mu_a)


def kd_tree(points: np.ndarray) -> cKDTree:
    """A KD-tree built for one use: unbalanced, uncompacted nodes build 2-3x faster."""
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


def yaw_matrices(yaws: np.ndarray) -> np.ndarray:
    """(S,) angles -> (S, 3, 3) rotations about z."""
    c, s = np.cos(yaws), np.sin(yaws)
    R = np.zeros((len(yaws), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R
