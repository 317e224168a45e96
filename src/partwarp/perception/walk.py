"""Seeded random walks on surface graphs: what the built-in segmenter does on one image's
pixel grid and what carries labels to the points no prompted pixel saw.

Parts meet at concave creases (the minima rule: a handle meets a cup in a concave fold), so
a walk crosses an edge with weight ``exp(-concave * fold)``, ``fold`` the concave turn of the
surface normals along the edge (0 flat or convex, up to 2). A point takes the part whose seeds
a walk from it most likely reaches first (Grady's random walker): unlike the nearest seed
along the surface, this does not leak through a narrow gap in a crease.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.sparse import coo_matrix, diags
from scipy.sparse.linalg import splu

from partwarp.perception.frames import Frame

UNREACHED = 1e-3  # a probability no higher than this only leaked in: no seed reaches the node


def grid_normals(frame: Frame, region: np.ndarray) -> np.ndarray:
    """(H, W, 3) unit normals of ``frame``'s pixels in ``region`` (zero elsewhere), facing the
    camera: the cross product of the horizontal and vertical tangents, each the shorter of
    the forward and backward differences inside ``region``, so that none spans a depth jump."""
    world = frame.world_points()
    points = np.where(region[:, :, None], world, np.nan)
    tangents = []
    for axis in (1, 0):
        forward = np.roll(points, -1, axis) - points
        backward = points - np.roll(points, 1, axis)
        forward_len = np.nan_to_num(np.linalg.norm(forward, axis=2), nan=np.inf)
        backward_len = np.nan_to_num(np.linalg.norm(backward, axis=2), nan=np.inf)
        tangents.append(np.where((forward_len <= backward_len)[:, :, None], forward, backward))
    normals = np.nan_to_num(np.cross(tangents[0], tangents[1]))
    away = np.einsum("hwi,hwi->hw", normals, frame.position - np.nan_to_num(world)) < 0
    normals[away] *= -1
    length = np.linalg.norm(normals, axis=2, keepdims=True)
    return normals / np.maximum(length, 1e-12)


def point_normals(frames: Sequence[Frame], frame: np.ndarray, pixel: np.ndarray) -> np.ndarray:
    """(n, 3) normals of fused points (``frame`` index, flat ``pixel``), each from its own
    frame's grid over the points of that frame given."""
    normals = np.zeros((len(pixel), 3))
    for i, f in enumerate(frames):
        mine = frame == i
        if not mine.any():
            continue
        region = np.zeros(f.depth.size, dtype=bool)
        region[pixel[mine]] = True
        normals[mine] = grid_normals(f, region.reshape(f.depth.shape)).reshape(-1, 3)[
            pixel[mine]]
    return normals


def concave_fold(points: np.ndarray, normals: np.ndarray, a: np.ndarray,
                 b: np.ndarray) -> np.ndarray:
    """(m,) how much the surface folds concavely along each edge (a, b): the normals turn
    towards each other, (n_b - n_a) . (p_b - p_a) / |p_b - p_a| < 0; 0 where flat or convex."""
    step = points[b] - points[a]
    direction = step / np.maximum(np.linalg.norm(step, axis=1), 1e-12)[:, None]
    return np.maximum(-np.einsum("ij,ij->i", normals[b] - normals[a], direction), 0.0)


def random_walk(a: np.ndarray, b: np.ndarray, weight: np.ndarray, label: np.ndarray, k: int,
                leak: float = 1e-6) -> np.ndarray:
    """(n,) the likeliest of ``k`` labels of every node of the graph with undirected edges
    (a, b, ``weight``), seeds ``label`` >= 0 kept; -1 where no seed is reachable. ``leak``
    ties every node weakly to no label, so that a piece without seeds is solvable."""
    n = len(label)
    W = coo_matrix((np.maximum(weight, 1e-12), (a, b)), shape=(n, n)).tocsr()
    W = W + W.T
    laplacian = (diags(np.asarray(W.sum(axis=1)).ravel() + leak) - W).tocsr()
    seeded = np.flatnonzero(label >= 0)
    free = np.flatnonzero(label < 0)
    result = label.copy()
    if len(free) == 0 or len(seeded) == 0:
        return result
    boundary = np.zeros((len(seeded), k))
    boundary[np.arange(len(seeded)), label[seeded]] = 1.0
    rhs = -(laplacian[free][:, seeded] @ boundary)
    probability = splu(laplacian[free][:, free].tocsc()).solve(rhs).reshape(len(free), k)
    result[free] = np.where(probability.max(axis=1) > UNREACHED, probability.argmax(axis=1), -1)
    return result
