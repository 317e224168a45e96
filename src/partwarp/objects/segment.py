"""Geometric segmenters: a body of revolution about the vertical axis plus one protrusion.

A mug is a cup plus a handle, a rack a trunk (post on a base) plus a branch (peg). The rule,
shared by meshes and point clouds (the demonstration importer segments observed clouds with
it), assumes the object is upright (+z along the body's axis) but not centred:

1. Axis. Take the vertices of each height bin's convex hull in xy (they lie on the body's
   outer circle or on the protrusion; a straight occlusion edge of a partial view gives only
   its two ends). Start from the median centre of the roundest quarter of the bins (the
   protrusion makes its bins the least round), then repeatedly fit concentric circles, one
   per bin with a shared centre (linear least squares), to the vertices close to their
   bin's circle. Per-bin radii keep a wide base disc and a thin post from pulling on each
   other.
2. Profile. Split the points' height range into ``N_BINS`` bins and the azimuth around the
   axis into ``N_SECTORS`` sectors; per (bin, sector) cell take the largest
   distance from the axis. The body's outer radius r(z) in a bin is the median over its
   non-empty sectors: a protrusion covers only a few sectors, while a base disc covers all of
   them, so it stays body. Bins with less than half the sectors seen by the fullest bin
   (e.g. above the trunk, where only the peg is) borrow the nearest full bin's radius.
3. Labels, with hysteresis. Elements (points or face centroids) farther from the axis than
   r(z) + ``margin`` are protrusion seeds; those farther than r(z) + ``grow_margin`` are
   candidates. The protrusion is the connected set of candidates holding the most seed weight
   (the handle is one connected loop), so it reaches down to the body's surface while
   isolated bumps and noise stay body. Connectivity is face adjacency on meshes and a
   radius graph on point clouds.
4. Meshes only: a connected component of the mesh (e.g. a handle exported as a separate,
   embedded shell) that is more than half protrusion by area becomes protrusion as a whole.

Defaults: ``margin = max(2 mm, 5 % of the body radius)``, ``grow_margin = max(0.5 mm, 1 %)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError, cKDTree

from partwarp.geometry import check_points
from partwarp.objects.base import PartObject
from partwarp.objects.repair import HOLE_PERIMETER_FRACTION, close_holes

SEGMENTERS: dict[str, tuple[str, str]] = {
    "mug": ("cup", "handle"),
    "rack": ("trunk", "branch"),
}
"""Category -> (body part, protrusion part)."""

N_BINS = 32
N_SECTORS = 24
ROUND_BIN_SHARE = 0.25  # share of the roundest height bins that give the first axis
RING_KEEP = 0.6  # share of a bin's outline kept in each round of its own circle fit
TRIM_ROUNDS = 3  # fits of the axis, each without outline points far off their bin's circle
TRIM_FACTOR, TRIM_MIN = 3.0, 0.0005  # drop residuals > max(TRIM_MIN, factor x median)
MESH_SAMPLES = 20000  # surface samples that define a mesh's radius profile
POINT_GRAPH_SPACING = 5.0  # radius graph edge length, in median nearest-neighbour distances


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
        return _height_bin(z, self.z_edges)

    def typical_radius(self) -> float:
        return float(np.median(self.radius))


def part_names(category: str) -> tuple[str, str]:
    """(body, protrusion) part names of a segmentable category, or ValueError."""
    if category not in SEGMENTERS:
        raise ValueError(f"no geometric segmenter for category {category!r}; "
                         f"available: {sorted(SEGMENTERS)}")
    return SEGMENTERS[category]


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


def label_points(points: np.ndarray, category: str, margin: float | None = None,
                 grow_margin: float | None = None) -> np.ndarray:
    """(n,) bool, True where an (n, 3) upright cloud point is on the protrusion.

    Works on partial (single-view) clouds; a cloud where the protrusion is hidden gets all
    False. ``margin`` / ``grow_margin`` in metres override the defaults (raise them for noisy
    clouds).
    """
    part_names(category)
    points = check_points(points, min_points=10)
    profile = fit_profile(points)
    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, k=2)[0][:, 1]))
    pairs = tree.query_pairs(POINT_GRAPH_SPACING * spacing, output_type="ndarray")
    return _protrusion(profile, points, pairs, np.ones(len(points)), margin, grow_margin)


def segment_points(points: np.ndarray, category: str, margin: float | None = None,
                   grow_margin: float | None = None) -> dict[str, np.ndarray]:
    """An upright (n, 3) cloud split into the category's parts: part name -> (k, 3) points."""
    body, protrusion = part_names(category)
    mask = label_points(points, category, margin, grow_margin)
    points = np.asarray(points, dtype=np.float64)
    return {body: points[~mask], protrusion: points[mask]}


def label_faces(mesh: trimesh.Trimesh, category: str, margin: float | None = None,
                grow_margin: float | None = None) -> np.ndarray:
    """(F,) bool, True for the faces of an upright mesh that belong to the protrusion."""
    part_names(category)
    # a fixed generator: the same mesh always gets the same labels
    samples, _ = trimesh.sample.sample_surface(mesh, MESH_SAMPLES, seed=np.random.default_rng(0))
    profile = fit_profile(samples)
    area = mesh.area_faces
    mask = _protrusion(profile, mesh.triangles_center, mesh.face_adjacency, area,
                       margin, grow_margin)
    components = trimesh.graph.connected_component_labels(mesh.face_adjacency,
                                                          node_count=len(mesh.faces))
    share = (np.bincount(components, weights=area * mask)
             / np.maximum(np.bincount(components, weights=area), 1e-300))
    return mask | (share[components] > 0.5)


def segment_mesh(mesh: trimesh.Trimesh, category: str, margin: float | None = None,
                 grow_margin: float | None = None) -> dict[str, trimesh.Trimesh]:
    """An upright mesh split into the category's two parts: part name -> mesh.

    The cut boundaries are closed (:func:`partwarp.objects.repair.close_holes`) so each part is
    watertight when the input was. Raises ValueError when no protrusion stands out of the body
    (often a sign of a wrong ``up`` axis).
    """
    body, protrusion = part_names(category)
    mask = label_faces(mesh, category, margin, grow_margin)
    if not mask.any() or mask.all():
        raise ValueError(
            f"{category}: found no {protrusion} standing out of the {body}'s body of revolution "
            "about the z axis; is the mesh upright (check the up axis)?"
        )
    max_perimeter = HOLE_PERIMETER_FRACTION * float(np.linalg.norm(mesh.extents))
    parts = {}
    for name, faces in ((body, ~mask), (protrusion, mask)):
        part = mesh.submesh([np.flatnonzero(faces)], append=True)
        part = close_holes(part, max_perimeter)
        trimesh.repair.fix_normals(part)
        parts[name] = part
    return parts


def _radius_profile(points: np.ndarray, center: np.ndarray, z_edges: np.ndarray) -> np.ndarray:
    """(N_BINS,) body radius per height bin about the axis at ``center`` (step 2)."""
    offset = points[:, :2] - center
    radial = np.linalg.norm(offset, axis=1)
    sector = ((np.arctan2(offset[:, 1], offset[:, 0]) + np.pi) / (2 * np.pi) * N_SECTORS)
    sector = np.minimum(sector.astype(int), N_SECTORS - 1)
    height_bin = _height_bin(points[:, 2], z_edges)
    cell = height_bin * N_SECTORS + sector
    # the last index of each cell after sorting by (cell, radius) is its outermost point
    order = np.lexsort((radial, cell))
    last = order[np.r_[np.flatnonzero(np.diff(cell[order])), len(order) - 1]]
    cell_max = np.full(N_BINS * N_SECTORS, np.nan)
    cell_max[cell[last]] = radial[last]
    cell_max = cell_max.reshape(N_BINS, N_SECTORS)
    seen = np.isfinite(cell_max).sum(axis=1)
    radius = np.full(N_BINS, np.nan)
    full = seen >= 0.5 * seen.max()
    radius[full] = np.nanmedian(cell_max[full], axis=1)
    full_bins = np.flatnonzero(full)
    nearest = full_bins[np.abs(np.arange(N_BINS)[:, None] - full_bins).argmin(axis=1)]
    return radius[nearest]


def _bin_outlines(points: np.ndarray, z_edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of each height bin's convex hull in xy: (m, 3) points and their (m,) bins.

    Hull vertices lie on the body's outer circle (or on the protrusion); the straight edge
    where a partial view is cut off contributes only its two end points.
    """
    height_bin = _height_bin(points[:, 2], z_edges)
    chosen = []
    for b in range(N_BINS):
        members = np.flatnonzero(height_bin == b)
        if len(members) < 3:
            continue
        try:
            chosen.append(members[ConvexHull(points[members, :2]).vertices])
        except QhullError:  # all points of the bin on a line: no outline
            continue
    chosen = np.concatenate(chosen) if chosen else np.zeros(0, dtype=int)
    return points[chosen], height_bin[chosen]


def _height_bin(z: np.ndarray, z_edges: np.ndarray) -> np.ndarray:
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


def _margins(profile: RevolutionProfile, margin: float | None,
             grow_margin: float | None) -> tuple[float, float]:
    r = profile.typical_radius()
    return (max(0.002, 0.05 * r) if margin is None else margin,
            max(0.0005, 0.01 * r) if grow_margin is None else grow_margin)


def _protrusion(profile: RevolutionProfile, points: np.ndarray, pairs: np.ndarray,
                weights: np.ndarray, margin: float | None,
                grow_margin: float | None) -> np.ndarray:
    """(n,) bool: the connected candidate set with the most seed weight (step 3)."""
    margin, grow_margin = _margins(profile, margin, grow_margin)
    excess = profile.radial_distance(points) - profile.radius_at(points[:, 2])
    seed, candidate = excess > margin, excess > grow_margin
    mask = np.zeros(len(points), dtype=bool)
    if not seed.any():
        return mask
    pairs = np.asarray(pairs).reshape(-1, 2)
    pairs = pairs[candidate[pairs].all(axis=1)]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(points), len(points)))
    _, component = connected_components(graph, directed=False)
    seed_weight = np.bincount(component[seed], weights=weights[seed], minlength=component.max() + 1)
    mask[candidate] = component[candidate] == seed_weight.argmax()
    return mask


def nearest_part_accuracy(original: PartObject, imported: PartObject,
                          rng: np.random.Generator, n: int = 2000) -> float:
    """Share of the original's surface samples whose nearest imported part has their label."""
    names = list(imported.parts)
    trees = [cKDTree(imported.parts[k].mesh.sample(10000, seed=rng)) for k in names]
    correct = 0
    for part, points in original.sample_points(n, rng).items():
        distances = np.column_stack([tree.query(points)[0] for tree in trees])
        correct += int((np.array(names)[distances.argmin(axis=1)] == part).sum())
    return correct / n
