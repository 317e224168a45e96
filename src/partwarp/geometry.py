"""Rigid transforms, point-set distances and sampling shared by every module.

Conventions, fixed once here and followed everywhere:

- units are metres;
- a pose is a (4, 4) float64 homogeneous matrix mapping object-frame points to world-frame
  points (``x_world = T @ x_object``);
- point sets are (n, 3) float64 arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation


def check_points(points: ArrayLike, name: str = "points", min_points: int = 1) -> np.ndarray:
    """Return ``points`` as an (n, 3) float64 array, or raise ValueError saying what is wrong."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must be an (n, 3) array, got shape {arr.shape}")
    if len(arr) < min_points:
        raise ValueError(f"{name} has {len(arr)} points, at least {min_points} needed")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).any(axis=1).sum())
        raise ValueError(f"{name} contains {bad} points with NaN or inf coordinates")
    return arr


# what an object's cloud in metres can be (objects are 2 cm to 1 m): a cloud spanning more
# than MAX_CLOUD_EXTENT_M is in other units (a 2 cm object in millimetres spans 20), one
# spanning less than MIN_CLOUD_EXTENT_M or with fewer than MIN_DISTINCT_POINTS different points
# fixes no shape or pose (a camera's pixels lie millimetres apart)
MAX_CLOUD_EXTENT_M = 5.0
MIN_CLOUD_EXTENT_M = 1e-3
MIN_DISTINCT_POINTS = 4


def check_cloud(points: ArrayLike, name: str = "cloud", min_points: int = 1) -> np.ndarray:
    """:func:`check_points`, then a ValueError if the cloud cannot be an object in metres: it
    spans more than ``MAX_CLOUD_EXTENT_M`` (millimetres?), or it is degenerate (fewer than
    ``MIN_DISTINCT_POINTS`` distinct points, or spanning less than ``MIN_CLOUD_EXTENT_M``).
    The span is the diagonal of the points' bounding box."""
    arr = check_points(points, name, min_points)
    if not len(arr):
        return arr
    extent = float(np.linalg.norm(np.ptp(arr, axis=0)))
    if extent > MAX_CLOUD_EXTENT_M:
        raise ValueError(f"{name} spans {extent:.4g} m, more than any object "
                         f"({MAX_CLOUD_EXTENT_M:g} m): it looks like millimetres; scale it to "
                         "metres (x 0.001)")
    distinct = len(np.unique(arr, axis=0))
    if distinct < MIN_DISTINCT_POINTS or extent < MIN_CLOUD_EXTENT_M:
        raise ValueError(f"{name} is degenerate: {len(arr)} points, {distinct} distinct, "
                         f"spanning {extent * 1e3:.2f} mm (needs at least {MIN_DISTINCT_POINTS} "
                         f"distinct points spanning {MIN_CLOUD_EXTENT_M * 1e3:g} mm)")
    return arr


def check_pose(pose: ArrayLike, name: str = "pose") -> np.ndarray:
    """Return ``pose`` as a (4, 4) float64 rigid transform, or raise ValueError with the reason."""
    T = np.asarray(pose, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a (4, 4) matrix, got shape {T.shape}")
    if not np.isfinite(T).all():
        raise ValueError(f"{name} contains NaN or inf")
    if not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise ValueError(f"{name} last row must be [0, 0, 0, 1], got {T[3]}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"{name} rotation block is not a proper rotation")
    return T


def make_pose(rotation: ArrayLike | Rotation | None = None,
              translation: ArrayLike | None = None) -> np.ndarray:
    """Build a (4, 4) pose from a rotation (3x3 matrix or scipy Rotation) and a translation."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation.as_matrix() if isinstance(rotation, Rotation) else rotation
    if translation is not None:
        T[:3, 3] = translation
    return T


def yaw_matrix(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about +z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a (4, 4) pose to (n, 3) points."""
    return points @ pose[:3, :3].T + pose[:3, 3]


def invert_pose(pose: np.ndarray) -> np.ndarray:
    """Inverse of a rigid (4, 4) pose."""
    R, t = pose[:3, :3], pose[:3, 3]
    return make_pose(R.T, -R.T @ t)


def frame_from_axis(origin: ArrayLike, axis: ArrayLike) -> np.ndarray:
    """A pose whose origin is ``origin`` and whose z-axis points along ``axis``.

    The x-axis is chosen deterministically (as horizontal as possible), so the frame is a pure
    function of its inputs.
    """
    z = np.asarray(axis, dtype=np.float64)
    z = z / np.linalg.norm(z)
    helper = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_pose(np.column_stack([x, y, z]), origin)


def line_distance(points: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(n,) distance of every point of ``points`` (n, 3) to the line through ``origin`` (3,)
    along ``direction`` (3,, any length)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    v = np.atleast_2d(points) - origin
    return np.linalg.norm(v - np.outer(v @ d, d), axis=1)


def principal_axis(points: np.ndarray) -> tuple[np.ndarray, float]:
    """(3,) unit direction of the largest spread of (n, 3) points, and how thin they are
    across it (second / first singular value: 0 for a line, 1 for a round blob)."""
    _, sv, vt = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)
    return vt[0], float(sv[1] / sv[0])


def outward_axis(points: np.ndarray) -> np.ndarray:
    """(3,) unit main axis of (n, 3) points (:func:`principal_axis`), pointing away from the
    origin (an object's base: out along a spout or a peg)."""
    axis = principal_axis(points)[0]
    return axis if points.mean(axis=0) @ axis >= 0 else -axis


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle in radians of the rotation that takes ``R_a`` to ``R_b``."""
    cos = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def skew(p: np.ndarray) -> np.ndarray:
    """(m, 3) -> (m, 3, 3) cross-product matrices [p]x (``skew(p) @ v == cross(p, v)``)."""
    z = np.zeros(len(p))
    return np.stack([np.stack([z, -p[:, 2], p[:, 1]], 1),
                     np.stack([p[:, 2], z, -p[:, 0]], 1),
                     np.stack([-p[:, 1], p[:, 0], z], 1)], 1)


def kabsch(source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None
           ) -> np.ndarray:
    """Rigid pose (no scale, reflection-safe) minimising sum w ||T(source) - target||² over
    pairs (``weights`` (n,), default all equal)."""
    w = np.full(len(source), 1.0 / len(source)) if weights is None else weights / weights.sum()
    mu_s, mu_t = w @ source, w @ target
    H = (source - mu_s).T @ ((target - mu_t) * w[:, None])
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return make_pose(R, mu_t - R @ mu_s)


def nearest_distances(query: np.ndarray, reference: np.ndarray | cKDTree) -> np.ndarray:
    """Distance from every query point to its nearest reference point."""
    tree = reference if isinstance(reference, cKDTree) else cKDTree(reference)
    return tree.query(query, k=1)[0]


def chamfer(a: np.ndarray, b: np.ndarray, one_sided: bool = False) -> float:
    """Mean nearest-neighbour distance (metres, not squared).

    One-sided: from ``a`` to ``b``. Two-sided: the mean of both directions.
    """
    d_ab = nearest_distances(a, b).mean()
    if one_sided:
        return float(d_ab)
    return float(0.5 * (d_ab + nearest_distances(b, a).mean()))


def farthest_point_sampling(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``k`` points spread out by farthest-point sampling (all if fewer)."""
    n = len(points)
    if k >= n:
        return np.arange(n)
    # squared distances, one coordinate column at a time, in place: the same choices as with
    # Euclidean norms of (n, 3) rows, about 20 times faster
    columns = np.ascontiguousarray(np.asarray(points, dtype=np.float64).T)
    chosen = np.empty(k, dtype=np.int64)
    chosen[0] = rng.integers(n)
    nearest = np.full(n, np.inf)
    squared, term = np.empty(n), np.empty(n)
    for i in range(k):
        if i:
            chosen[i] = int(np.argmax(nearest))
        squared[:] = 0.0
        for column in columns:
            np.subtract(column, column[chosen[i]], out=term)
            squared += term * term
        np.minimum(nearest, squared, out=nearest)
    return chosen


def estimate_normals(points: np.ndarray, k: int = 12) -> np.ndarray:
    """(n, 3) unit surface normals (unoriented) from the local PCA of each point's ``k``
    nearest neighbours: the direction of least spread."""
    points = np.asarray(points, dtype=np.float64)
    _, idx = cKDTree(points).query(points, k=min(k, len(points)))
    local = points[idx] - points[idx].mean(axis=1, keepdims=True)
    return np.linalg.eigh(np.einsum("nki,nkj->nij", local, local))[1][:, :, 0]
