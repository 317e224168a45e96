"""The hole of a loop handle, measured on meshes: where a peg goes through a mug's or a teapot's
handle, how wide and tall the hole is, and where the handle meets the body.

The handle's loop lies in the vertical plane through the body's axis and the handle's
azimuth (the direction of its centroid from the axis). Both parts are cut by that plane
(exact sections of the meshes) and drawn on a grid of ``CELL_M`` cells, coordinates u (out
from the axis towards the handle) and v (height). The hole is the largest empty region that
the outside cannot reach, that is bounded by both the handle and the body (``BODY_SHARE``)
and that is not inside a solid (rays from it cross the section lines an even number of
times): a hollow wall's inside is bounded by the body alone, the inside of a cup reaches the
outside through its open top, and the inside of a handle's tube or of a solid lug on the wall
is inside a solid. A handle made of a single sheet, with no inside, has no hole by this rule. Gaps
narrower than ``2 * CLOSE_M`` (where a handle does not quite meet the wall) are closed first;
holes that narrow are of no use anyway.

The centre is found from the point farthest from every section line (the widest place),
then moved to the middle of the hole's free horizontal and vertical chords through it; the
width and height are those chords. The hole's axis is the plane's normal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial import cKDTree

CELL_M = 2.5e-4
CLOSE_M = 2.5e-3
MARGIN_M = 5e-3  # empty grid around the handle, so the outside surrounds it
MIN_HOLE_M2 = 1e-5  # holes smaller than about 3 x 3 mm are left out
BODY_SHARE = (0.15, 0.85)  # share of a hole's outline along the body (measured 0.35-0.48)
ATTACH_M = 1.5e-3  # handle points this close to the body's surface are where it attaches
SAMPLES = 40000


@dataclass(frozen=True)
class Opening:
    """A handle's hole in the object frame: ``center`` (3,); ``axis`` (3,) the unit normal of
    the handle's plane, ``axis = z x outward`` with ``outward`` (3,) the horizontal unit
    direction from the body's axis to the handle; ``width`` (along ``outward``) and
    ``height`` (vertical): the free chords through the centre (m); ``thickness``: the
    handle's radial thickness beyond the hole at the centre's height (m); ``top`` / ``bottom``
    (3,): the centres of the handle's attachments to the body above and below the hole."""

    center: np.ndarray
    axis: np.ndarray
    outward: np.ndarray
    width: float
    height: float
    thickness: float
    top: np.ndarray
    bottom: np.ndarray


def find_opening(body: trimesh.Trimesh, handle: trimesh.Trimesh,
                 body_axis: np.ndarray) -> Opening | None:
    """The hole between ``handle`` and ``body`` (module docstring); None when there is none.

    ``body_axis`` is the (2,) xy position of the body's vertical axis.
    """
    points = _samples(handle)
    origin = np.array([body_axis[0], body_axis[1], 0.0])
    outward = points.mean(axis=0) - origin
    outward[2] = 0.0
    if np.linalg.norm(outward) < CELL_M:
        return None  # a handle around the axis has no side
    outward /= np.linalg.norm(outward)
    axis = np.cross([0.0, 0.0, 1.0], outward)
    low = np.array([0.0, points[:, 2].min() - MARGIN_M])
    high = np.array([(points - origin) @ outward, points[:, 2]]).max(axis=1) + MARGIN_M
    grid = _Grid(low, np.ceil((high - low) / CELL_M).astype(int))
    on_handle = grid.section(handle, origin, axis, outward)
    on_body = grid.section(body, origin, axis, outward)
    hole = _hole(on_handle, on_body)
    if hole is None:
        return None
    free = ~(on_handle | on_body)
    clearance = ndimage.distance_transform_edt(free)
    widest = np.argwhere(hole & (clearance >= clearance[hole].max() - 2))
    # the middle of the widest place (the cell of it nearest its mean, inside the hole)
    i, j = widest[np.argmin(np.linalg.norm(widest - widest.mean(axis=0), axis=1))]
    for _ in range(2):  # the middle of the horizontal chord, then of the vertical one
        left, right = _run(free[:, j], i)
        i = (left + right) // 2
        down, up = _run(free[i], j)
        j = (down + up) // 2
    left, right = _run(free[:, j], i)
    beyond = np.flatnonzero(on_handle[right + 1:, j])  # the handle's far side on this row
    thickness = beyond[-1] * CELL_M if len(beyond) else 0.0
    u, v = grid.coordinates(np.array([(left + right) / 2, j]))
    center = origin + u * outward + [0.0, 0.0, v]
    top, bottom = _attachments(points, body, center[2])
    # a chord runs between the middles of the two cells its section lines pass through
    return Opening(center, axis, outward, (right - left + 2) * CELL_M,
                   (up - down + 2) * CELL_M, thickness, top, bottom)


@dataclass(frozen=True)
class _Grid:
    """Cells of ``CELL_M`` in the (u, v) plane: ``low`` (2,) is the corner of cell (0, 0)."""

    low: np.ndarray
    shape: np.ndarray

    def section(self, mesh: trimesh.Trimesh, origin: np.ndarray, normal: np.ndarray,
                outward: np.ndarray) -> np.ndarray:
        """(shape) bool: the cells the mesh's section by the plane passes through."""
        lines = trimesh.intersections.mesh_plane(mesh, normal, origin)
        uv = np.stack([(lines - origin) @ outward, lines[..., 2]], axis=-1)  # (n, 2, 2)
        # dots a third of a cell apart along every line
        steps = np.ceil(np.linalg.norm(uv[:, 1] - uv[:, 0], axis=1) / (CELL_M / 3)).astype(int)
        line = np.repeat(np.arange(len(uv)), steps + 1)
        first = np.repeat(np.cumsum(steps + 1) - (steps + 1), steps + 1)
        t = ((np.arange(len(line)) - first) / np.maximum(steps[line], 1))[:, None]
        dots = uv[line, 0] + t * (uv[line, 1] - uv[line, 0])
        cells = np.floor((dots - self.low) / CELL_M).astype(int)
        cells = cells[((cells >= 0) & (cells < self.shape)).all(axis=1)]
        marked = np.zeros(tuple(self.shape), dtype=bool)
        marked[cells[:, 0], cells[:, 1]] = True
        return marked

    def coordinates(self, cell: np.ndarray) -> np.ndarray:
        """(u, v) in metres of the centre of a (possibly fractional) cell index."""
        return self.low + (cell + 0.5) * CELL_M


def _hole(on_handle: np.ndarray, on_body: np.ndarray) -> np.ndarray | None:
    """The cells of the largest hole (module docstring), or None."""
    close = CLOSE_M / CELL_M
    from_handle = ndimage.distance_transform_edt(~on_handle)
    from_body = ndimage.distance_transform_edt(~on_body)
    clearance = np.minimum(from_handle, from_body)
    regions, count = ndimage.label(clearance > close)
    outside = np.unique(np.r_[regions[0], regions[-1], regions[:, 0], regions[:, -1]])
    candidates = []
    for label in sorted(set(range(1, count + 1)) - set(outside.tolist())):
        region = regions == label
        if region.sum() < MIN_HOLE_M2 / CELL_M**2:
            continue
        outline = ndimage.binary_dilation(region) & ~region
        share = float(np.mean(from_body[outline] < from_handle[outline]))
        if BODY_SHARE[0] <= share <= BODY_SHARE[1] and _is_air(on_handle | on_body, region,
                                                                clearance):
            candidates.append((region.sum(), label))
    if not candidates:
        return None
    best = regions == max(candidates)[1]
    # the region was shrunk by the closing distance: grow it back within the free cells
    grown = ndimage.distance_transform_edt(~best) <= close + 1
    return grown & ~(on_handle | on_body)


def _is_air(lines: np.ndarray, region: np.ndarray, clearance: np.ndarray) -> bool:
    """Whether ``region`` is empty space rather than the inside of a solid: from its widest
    cell, rays outwards, up and down cross section lines an even number of times (at least
    two of the three; the grid's inner edge, the body's axis, may lie inside a solid body)."""
    i, j = np.unravel_index(np.argmax(np.where(region, clearance, -1.0)), region.shape)
    rays = (lines[i:, j], lines[i, j:], lines[i, j::-1])
    return sum(_crossings(ray) % 2 == 0 for ray in rays) >= 2


def _crossings(ray: np.ndarray) -> int:
    """How many separate runs of section cells a 1-d ray passes."""
    return int(ray[0]) + int(np.count_nonzero(np.diff(ray.astype(np.int8)) == 1))


def _run(free: np.ndarray, start: int) -> tuple[int, int]:
    """First and last index of the run of True in the 1-d ``free`` that holds ``start``."""
    blocked = np.flatnonzero(~free)
    before, after = blocked[blocked < start], blocked[blocked > start]
    return (before[-1] + 1 if len(before) else 0,
            after[0] - 1 if len(after) else len(free) - 1)


def _attachments(points: np.ndarray, body: trimesh.Trimesh,
                 height: float) -> tuple[np.ndarray, np.ndarray]:
    """Centres (3,) of the handle points near the body's surface above and below ``height``
    (the ring where the handle enters the wall); the handle's end points where it has none."""
    near = cKDTree(_samples(body)).query(points, distance_upper_bound=ATTACH_M)[0] < np.inf
    ends = []
    for side in (points[:, 2] > height, points[:, 2] <= height):
        chosen = points[near & side]
        if not len(chosen):  # a handle that does not reach the body: its end on that side
            tip = points[side][np.argmax(np.abs(points[side][:, 2] - height))]
            chosen = tip[None]
        ends.append(chosen.mean(axis=0))
    return ends[0], ends[1]


def _samples(mesh: trimesh.Trimesh) -> np.ndarray:
    """(SAMPLES, 3) surface samples from a fixed seed (the same mesh gives the same frames)."""
    return np.asarray(trimesh.sample.sample_surface(mesh, SAMPLES, seed=0)[0])
