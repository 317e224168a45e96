"""A body of revolution about the vertical axis fitted to points: the axis and the outer radius
by height (steps 1-2 of :mod:`partwarp.objects.segment`'s rule, where they are described), the
outline's deviation from a circle by azimuth (a faceted, low-poly body), and how round points
are about the vertical axis (:func:`non_roundness`, which tells a body's axis from the others).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError
from threadpoolctl import threadpool_limits

from partwarp.geometry import check_points

N_BINS = 32
N_SECTORS = 24
ROUND_BIN_SHARE = 0.25  # share of the roundest height bins that give the first axis
RING_KEEP = 0.6  # share of a bin's outline kept in each round of its own circle fit
TRIM_ROUNDS = 3  # fits of the axis, each without outline points far off their bin's circle
TRIM_FACTOR, TRIM_MIN = 3.0, 0.0005  # drop residuals > max(TRIM_MIN, factor x median)
# A sector's outline scale is this low quantile over the height bins of its radius over the
# bin's: a protrusion crossing most bins of its sectors (a tall handle) does not pull it out.
SECTOR_QUANTILE = 0.1
# ... and a sector scaled out by more than a hexagon's corners (1 / cos 30 deg) is a protrusion
# across all bins (a handle as tall as its cup), not a facet: it keeps scale 1
FACET_MAX = 1.16


@dataclass(frozen=True)
class RevolutionProfile:
    """A body of revolution about a vertical axis: axis position and outer radius by height.

    ``center``: (2,) xy of the axis. ``z_edges``: (N_BINS + 1,) bin edges. ``radius``:
    (N_BINS,) outer radius per bin. ``sector_scale``: (N_SECTORS,) the outline's radius by
    azimuth sector over the bin's (about 1 for a round body, below 1 on the flat faces of a
    faceted one), or None for a round outline.
    """

    center: np.ndarray
    z_edges: np.ndarray
    radius: np.ndarray
    sector_scale: np.ndarray | None = None

    def radial_distance(self, points: np.ndarray) -> np.ndarray:
        """(n,) distance of (n, 3) points from the axis."""
        return np.linalg.norm(points[:, :2] - self.center, axis=1)

    def radius_at(self, z: np.ndarray) -> np.ndarray:
        """(n,) body radius at heights z (the radius of the bin holding each height)."""
        return self.radius[self.bin_of(z)]

    def outline_radius(self, points: np.ndarray) -> np.ndarray:
        """(n,) body radius at (n, 3) points' heights and azimuths (``sector_scale`` applied)."""
        radius = self.radius_at(points[:, 2])
        if self.sector_scale is None:
            return radius
        return radius * self.sector_scale[sector_of(points, self.center)]

    def bin_of(self, z: np.ndarray) -> np.ndarray:
        return height_bin_of(z, self.z_edges)

    def typical_radius(self) -> float:
        return float(np.median(self.radius))


def fit_profile(points: np.ndarray, *, faceted: bool = False) -> RevolutionProfile:
    """Fit the body of revolution to (n, 3) upright points (steps 1-2 of the module doc).

    ``faceted`` also measures ``sector_scale`` (from points all around the body, e.g. a mesh's
    surface samples; a partial view leaves sectors unseen, so clouds keep a round outline).
    """
    points = check_points(points, min_points=10)
    z_edges = np.linspace(points[:, 2].min(), points[:, 2].max(), N_BINS + 1)
    outline, height_bin = _bin_outlines(points, z_edges)
    # hundreds of small least-squares fits: BLAS threads only cost time (10x on a busy machine)
    with threadpool_limits(limits=1, user_api="blas"):
        center = _roundest_bins_center(outline, height_bin, points)
        for _ in range(TRIM_ROUNDS):
            residual = _circle_residuals(outline, height_bin, center)
            keep = residual <= max(TRIM_MIN, TRIM_FACTOR * np.median(residual))
            center = _fit_axis(outline[keep], height_bin[keep])
    table = sector_radii(points, center, z_edges)
    radius = _radius_profile(table)
    scale = None
    if faceted:
        ratio = table / radius[:, None]
        seen = np.isfinite(ratio).any(axis=0)
        scale = np.ones(N_SECTORS)
        scale[seen] = np.nanquantile(ratio[:, seen], SECTOR_QUANTILE, axis=0)
        scale[scale > FACET_MAX] = 1.0
    return RevolutionProfile(center, z_edges, radius, scale)


def non_roundness(points: np.ndarray) -> float:
    """How far (n, 3) points are from a body of revolution about the z axis: 0 for a round one.

    Per height bin, the spread of the outline's radius over the azimuth sectors, (75th - 10th
    percentile) / 75th, with empty sectors at radius 0; the median over the bins. A circle
    gives about 0, a 12-sided polygon 0.03, a rectangle 0.2-0.3, an arc open on one side 1. The
    75th percentile ignores a protrusion (a handle, a peg) that fills few sectors.
    """
    profile = fit_profile(points)
    table = np.nan_to_num(sector_radii(points, profile.center, profile.z_edges), nan=0.0)
    high, low = np.quantile(table, 0.75, axis=1), np.quantile(table, 0.1, axis=1)
    spread = (high - low) / np.maximum(high, 1e-300)
    return float(np.median(spread[high > 0]))


def sector_radii(points: np.ndarray, center: np.ndarray, z_edges: np.ndarray) -> np.ndarray:
    """(N_BINS, N_SECTORS) largest distance from the axis at ``center`` of the (n, 3) points
    in each (height bin, azimuth sector) cell; NaN where a cell is empty."""
    radial = np.linalg.norm(points[:, :2] - center, axis=1)
    cell = height_bin_of(points[:, 2], z_edges) * N_SECTORS + sector_of(points, center)
    # the last index of each cell after sorting by (cell, radius) is its outermost point
    order = np.lexsort((radial, cell))
    last = order[np.r_[np.flatnonzero(np.diff(cell[order])), len(order) - 1]]
    cell_max = np.full(N_BINS * N_SECTORS, np.nan)
    cell_max[cell[last]] = radial[last]
    return cell_max.reshape(N_BINS, N_SECTORS)


def sector_of(points: np.ndarray, center: np.ndarray) -> np.ndarray:
    """(n,) azimuth sector about the axis at ``center`` of (n, 3) points."""
    offset = points[:, :2] - center
    sector = (np.arctan2(offset[:, 1], offset[:, 0]) + np.pi) / (2 * np.pi) * N_SECTORS
    return np.minimum(sector.astype(int), N_SECTORS - 1)


def _radius_profile(table: np.ndarray) -> np.ndarray:
    """(N_BINS,) body radius per height bin from its sectors' radii (step 2)."""
    seen = np.isfinite(table).sum(axis=1)
    radius = np.full(N_BINS, np.nan)
    full = seen >= 0.5 * seen.max()
    radius[full] = np.nanmedian(table[full], axis=1)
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
