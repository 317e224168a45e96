"""From RGB-D frames to the objects on the table: fused points, the table removed, the objects
separated by 3D clustering.

Every point keeps where it came from (its frame and pixel), so that labels found in 3D can be
written back into images and masks drawn on one image can be carried to the others.
The support plane is the highest large horizontal plane (world +z up): on a robot's table the
floor, seen past the table's edge, lies lower.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from partwarp.conventions import RandomLike, as_generator
from partwarp.perception.frames import Frame

PLANE_MARGIN_M = 0.003  # points within this of the table (or below it) are the table's
HORIZONTAL_COS = np.cos(np.radians(15.0))  # a support plane's normal is within 15 deg of +z
MIN_PLANE_SHARE = 0.05  # a support plane holds at least this share of the points
CLUSTER_GAP_M = 0.01  # points closer than this belong to one object
MIN_OBJECT_POINTS = 50  # smaller clusters are noise or fragments, not objects
RANSAC_ITERATIONS = 200
RANSAC_SAMPLE = 4000  # points that score the planes drawn (all points judge the winner)


@dataclass(frozen=True, eq=False)
class ScenePoints:
    """Points fused over frames: ``points`` (n, 3) world, ``colors`` (n, 3) uint8, ``frame``
    (n,) index into the frames, ``pixel`` (n,) flat pixel index (row * width + column)."""

    points: np.ndarray
    colors: np.ndarray
    frame: np.ndarray
    pixel: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, keep: np.ndarray) -> ScenePoints:
        """The points selected by ``keep`` (bool mask or indices)."""
        return ScenePoints(self.points[keep], self.colors[keep], self.frame[keep],
                           self.pixel[keep])


def fuse_frames(frames: Sequence[Frame]) -> ScenePoints:
    """Every pixel with a depth return, of every frame, as world points."""
    if not frames:
        raise ValueError("perception needs at least one frame")
    chunks = []
    for i, frame in enumerate(frames):
        valid = frame.valid.ravel()
        pixel = np.flatnonzero(valid)
        chunks.append((frame.world_points().reshape(-1, 3)[valid],
                       frame.color.reshape(-1, 3)[valid], np.full(len(pixel), i), pixel))
    points, colors, frame_index, pixels = (np.concatenate(c) for c in zip(*chunks, strict=True))
    return ScenePoints(points, colors, frame_index.astype(np.int64), pixels.astype(np.int64))


@dataclass(frozen=True)
class Plane:
    """The plane ``normal . x = offset`` (unit ``normal`` pointing up)."""

    normal: np.ndarray
    offset: float

    def height(self, points: np.ndarray) -> np.ndarray:
        """(n,) signed distance of ``points`` above the plane."""
        return points @ self.normal - self.offset


def find_table(points: np.ndarray, rng: RandomLike = 0, *,
               margin_m: float = PLANE_MARGIN_M) -> Plane:
    """The support plane of ``points`` (n, 3) by RANSAC: of the horizontal planes holding at
    least ``MIN_PLANE_SHARE`` of the points, the highest. ValueError if there is none."""
    rng = as_generator(rng)
    remaining = np.asarray(points, dtype=np.float64)
    planes: list[Plane] = []
    for _ in range(3):  # a table, a floor, perhaps a shelf
        if len(remaining) < 3:
            break
        plane, inliers = _ransac_horizontal(remaining, rng, margin_m)
        if plane is None or inliers.sum() < MIN_PLANE_SHARE * len(points):
            break
        planes.append(plane)
        remaining = remaining[~inliers]
    if not planes:
        raise ValueError(f"no table found: no horizontal plane holds {MIN_PLANE_SHARE:.0%} of "
                         f"the {len(points)} points (world +z must be up)")
    return max(planes, key=lambda p: p.offset)


def _ransac_horizontal(points: np.ndarray, rng: np.random.Generator, margin_m: float
                       ) -> tuple[Plane | None, np.ndarray]:
    best, most = None, 0
    sample = points[rng.integers(len(points), size=min(len(points), RANSAC_SAMPLE))]
    triples = rng.integers(len(sample), size=(RANSAC_ITERATIONS, 3))
    for a, b, c in sample[triples]:
        normal = np.cross(b - a, c - a)
        norm = np.linalg.norm(normal)
        if norm < 1e-12:
            continue
        normal = normal / norm * np.sign(normal[2] or 1.0)
        if normal[2] < HORIZONTAL_COS:
            continue
        count = int(np.count_nonzero(np.abs(sample @ normal - normal @ a) < margin_m))
        if count > most:
            best, most = Plane(normal, float(normal @ a)), count
    if best is None:
        return None, np.zeros(len(points), dtype=bool)
    # least squares on the inliers, twice, the second time on a tighter band: the plane the
    # sampled triple only approximated, without the bases of objects standing on it
    plane, inliers = best, np.abs(best.height(points)) < margin_m
    for band in (margin_m, margin_m / 3):
        inlier_points = points[inliers]
        centre = inlier_points.mean(0)
        normal = np.linalg.svd(inlier_points - centre, full_matrices=False)[2][2]
        normal *= np.sign(normal[2])
        plane = Plane(normal, float(normal @ centre))
        inliers = np.abs(plane.height(points)) < band
    return plane, np.abs(plane.height(points)) < margin_m


def objects_on_table(scene: ScenePoints, rng: RandomLike = 0, *,
                     margin_m: float = PLANE_MARGIN_M, gap_m: float = CLUSTER_GAP_M,
                     min_points: int = MIN_OBJECT_POINTS) -> list[ScenePoints]:
    """The objects standing on the table of ``scene``, largest first: the points more than
    ``margin_m`` above the support plane, split into clusters (points closer than ``gap_m``
    are one object); clusters under ``min_points`` points are dropped."""
    table = find_table(scene.points, rng, margin_m=margin_m)
    above = scene.subset(table.height(scene.points) > margin_m)
    if len(above) == 0:
        return []
    pairs = cKDTree(above.points).query_pairs(gap_m, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(above), len(above)))
    _, component = connected_components(graph, directed=False)
    sizes = np.bincount(component)
    order = [int(c) for c in np.argsort(-sizes, kind="stable") if sizes[c] >= min_points]
    return [above.subset(component == c) for c in order]
