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

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from partwarp.geometry import check_points
from partwarp.objects.repair import HOLE_PERIMETER_FRACTION, close_holes
from partwarp.objects.revolution import RevolutionProfile, fit_profile

SEGMENTERS: dict[str, tuple[str, str]] = {
    "mug": ("cup", "handle"),
    "rack": ("trunk", "branch"),
}
"""Category -> (body part, protrusion part)."""

MESH_SAMPLES = 20000  # surface samples that define a mesh's radius profile
POINT_GRAPH_SPACING = 5.0  # radius graph edge length, in median nearest-neighbour distances


def part_names(category: str) -> tuple[str, str]:
    """(body, protrusion) part names of a segmentable category, or ValueError."""
    if category not in SEGMENTERS:
        raise ValueError(f"no geometric segmenter for category {category!r}; "
                         f"available: {sorted(SEGMENTERS)}")
    return SEGMENTERS[category]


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
        piece: trimesh.Trimesh = mesh.submesh([np.flatnonzero(faces)], append=True)  # type: ignore[assignment]
        part = close_holes(piece, max_perimeter)
        trimesh.repair.fix_normals(part)
        parts[name] = part
    return parts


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
