"""A body of revolution about the vertical axis fitted to points: the axis and the outer radius
by height (steps 1-2 of :mod:`partwarp.objects.segment`'s rule, where they are described)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from partwarp.geometry import check_points

N_BINS = 32
N_SECTORS = 24
ROUND_BIN_SHARE = 0.25  # share of the roundest height bins that give the first axis
RING_KEEP = 0.6  # share of a bin's outline kept in each round of its own circle fit
TRIM_ROUNDS = 3  # fits of the axis, each without outline points far off their bin's circle
TRIM_FACTOR, TRIM_MIN = 3.0, 0.0005  # drop residuals > max(TRIM_MIN, factor x median)


@dataclass(frozen=True)
class RevolutionProfile:
    """A body of revolution about a vertical axis: axis position and outer radius by height.

    ``center``: (2,) xy of the axis. ``z_edges``: (N_BINS + 1,) bin edges. ``radius``:
    (N_BINS,) outer radius per bin.
    """

    center: np.ndarray
    z_edges: np.ndarray
    radius: np.ndarray

    def radial_distance(self, points: np.ndarray) -> np.ndarray:
        """(n,) distance of (n, 3) points from the axis."""
        return np.linalg.norm(points[:, :2] - self.center, axis=1)

    def radius_at(self, z: np.ndarray) -> np.ndarray:
        """(n,) body radius at heights z (the radius of the bin holding each height)."""
        return self.radius[self.bin_of(z)]

    def bin_of(self, z: np.ndarray) -> np.ndarray:
        return height_bin_of(z, self.z_edges)

    def typical_radius(self) -> float:
        return float(np.median(self.radius))


def fit_profile(points: np.ndarray) -> RevolutionProfile:
    """Fit the body of revolution to (n, 3) upright points (steps 1-2 of the module doc)."""
    points = check_points(points, min_points=10)
    z_edges = np.linspace(points[:, 2].min(), points[:, 2].max(), N_BINS + 1)
    outline, height_bin = _bin_outlines(points, z_edges)
    center = _roundest_bins_center(outline, height_bin, points)
    for _ in range(TRIM_ROUNDS):
        residual = _circle_residuals(outline, height_bin, center)
        keep = residual <= max(TRIM_MIN, TRIM_FACTOR * np.median(residual))
        center = _fit_axis(outline[keep], height_bin[keep])
    return RevolutionProfile(center, z_edges, _radius_profile(points, center, z_edges))


def _radius_profile(points: np.ndarray, center: np.ndarray, z_edges: np.ndarray) -> np.ndarray:
    """(N_BINS,) body radius per height bin about the axis at ``center`` (step 2)."""
    offset = points[:, :2] - center
    radial = np.linalg.norm(offset, axis=1)
    sector = ((np.arctan2(offset[:, 1], offset[:, 0]) + np.pi) / (2 * np.pi) * N_SECTORS)
    sector = np.minimum(sector.astype(int), N_SECTORS - 1)
    height_bin = height_bin_of(points[:, 2], z_edges)
    cell = height_bin * N_SECTORS + sector
    # the last index of each cell after sorting by (cell, radius) is its outermost point
    order = np.lexsort((radial, cell))
    last = order[np.r_[np.flatnonzero(np.diff(cell[order])), len(order) - 1]]
    cell_max = np.full(N_BINS * N_SECTORS, np.nan)
    cell_max[cell[last]] = radial[last]
    cell_table = cell_max.reshape(N_BINS, N_SECTORS)
    seen = np.isfinite(cell_table).sum(axis=1)
    radius = np.full(N_BINS, np.nan)
    full = seen >= 0.5 * seen.max()
    radius[full] = np.nanmedian(cell_table[full], axis=1)
    full_bins = np.flatnonzero(full)
    nearest = full_bins[np.abs(np.arange(N_BINS)[:, None] - full_bins).argmin(axis=1)]
    return radius[nearest]


def _bin_outlines(points: np.ndarray, z_edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of each height bin's convex hull in xy: (m, 3) points and their (m,) bins.

    Hull vertices lie on the body's outer circle (or on the protrusion); the straight edge
    where a partial view is cut off contributes only its two end points.
    """
    height_bin = height_bin_of(points[:, 2], z_edges)
    chosen = []
    for b in range(N_BINS):
        members = np.flatnonzero(height_bin == b)
        if len(members) < 3:
            continue
        try:
            chosen.append(members[ConvexHull(points[members, :2]).vertices])
        except QhullError:  # all points of the bin on a line: no outline
            continue
    rows = np.concatenate(chosen) if chosen else np.zeros(0, dtype=int)
    return points[rows], height_bin[rows]


def height_bin_of(z: np.ndarray, z_edges: np.ndarray) -> np.ndarray:
    """(n,) index of the height bin holding each z (heights outside go to the end bins)."""
    return np.clip(np.searchsorted(z_edges, z, side="right") - 1, 0, len(z_edges) - 2)


def _roundest_bins_center(outline: np.ndarray, height_bin: np.ndarray,
                          points: np.ndarray) -> np.ndarray:
    """A first axis (2,): the median centre of the bins whose outline is roundest.

    Each bin gets its own circle, fitted to the ``RING_KEEP`` share of its outline closest to
    the previous fit (the body's arc outnumbers the protrusion's points); its roundness is
    the median deviation of those points over the radius. Bins crossed by the protrusion are
    the least round, so the best ``ROUND_BIN_SHARE`` of bins give a start the protrusion does
    not bias.
    """
    centers, errors = [], []
    for b in np.unique(height_bin):
        ring = outline[height_bin == b]
        if len(ring) < 5:
            continue
        keep = np.ones(len(ring), dtype=bool)
        for _ in range(TRIM_ROUNDS):  # least trimmed squares: the body's arc is the majority
            center = _fit_axis(ring[keep], np.zeros(keep.sum(), dtype=int))
            distance = np.linalg.norm(ring[:, :2] - center, axis=1)
            residual = np.abs(distance - np.median(distance[keep]))
            keep = residual <= np.quantile(residual, RING_KEEP)
        centers.append(center)
        errors.append(np.median(residual[keep]) / max(np.median(distance[keep]), 1e-12))
    if not centers:
        return np.median(points[:, :2], axis=0)
    best = np.array(errors) <= np.quantile(errors, ROUND_BIN_SHARE)
    return np.median(np.array(centers)[best], axis=0)


def _circle_residuals(outline: np.ndarray, height_bin: np.ndarray,
                      center: np.ndarray) -> np.ndarray:
    """(m,) distance of each outline point from its bin's circle about ``center``.

    A bin's circle has the median distance of its points from the centre as radius.
    """
    distance = np.linalg.norm(outline[:, :2] - center, axis=1)
    _, index = np.unique(height_bin, return_inverse=True)
    radius = np.array([np.median(distance[index == i]) for i in range(index.max() + 1)])
    return np.abs(distance - radius[index])


def _fit_axis(points: np.ndarray, height_bin: np.ndarray) -> np.ndarray:
    """Centre (2,) of concentric circles, one per height bin, through (m, 3) points.

    Linear least squares on x^2 + y^2 = 2 cx x + 2 cy y + d_b with one offset d_b per bin, so
    circles of different radii (a base disc and a thin post) do not pull on each other.
    """
    bins, bin_index = np.unique(height_bin, return_inverse=True)
    design = np.zeros((len(points), 2 + len(bins)))
    design[:, :2] = 2 * points[:, :2]
    design[np.arange(len(points)), 2 + bin_index] = 1.0
    solution, *_ = np.linalg.lstsq(design, (points[:, :2] ** 2).sum(axis=1), rcond=None)
    return solution[:2]
