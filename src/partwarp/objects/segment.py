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
   Meshes only (seen all around): the outline may be a polygon (a low-poly, 12-sided cup),
   so each sector's radius is scaled by a low quantile over the bins of its cells' radius
   over their bin's, which is below 1 on the flat faces and above 1 at the corners (a sector
   scaled out past a hexagon's corners holds a protrusion as tall as the body and keeps 1).
3. Labels, with hysteresis. Elements (cloud points; a mesh's surface samples and face
   centroids) farther from the axis than the outline + ``margin`` are protrusion seeds; those
   farther than the outline + ``grow_margin`` are candidates. The protrusion is the set of
   candidates, linked by a radius graph, holding the most seed weight (the handle is one
   connected loop), so it reaches down to the body's surface while isolated bumps and noise
   stay body. A face goes with the majority of its samples and centroid.
4. Meshes only: a connected component of the mesh (e.g. a handle exported as a separate,
   embedded shell) that is more than half protrusion by area becomes protrusion as a whole.

Defaults: ``margin = max(2 mm, 5 % of the body radius)``, ``grow_margin = max(0.5 mm, 1 %)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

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

MESH_SAMPLES = 20000  # surface samples that define a mesh's radius profile and are labelled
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
    return _protrusion(fit_profile(points), points, np.ones(len(points)),
                       POINT_GRAPH_SPACING * _spacing(points), margin, grow_margin)


def segment_points(points: np.ndarray, category: str, margin: float | None = None,
                   grow_margin: float | None = None) -> dict[str, np.ndarray]:
    """An upright (n, 3) cloud split into the category's parts: part name -> (k, 3) points."""
    body, protrusion = part_names(category)
    mask = label_points(points, category, margin, grow_margin)
    points = np.asarray(points, dtype=np.float64)
    return {body: points[~mask], protrusion: points[mask]}


def label_faces(mesh: trimesh.Trimesh, category: str, margin: float | None = None,
                grow_margin: float | None = None) -> np.ndarray:
    """(F,) bool, True for the faces of an upright mesh that belong to the protrusion.

    Surface samples and face centroids are labelled as a cloud, against the body's faceted
    outline (``fit_profile(..., faceted=True)``) and linked by distance, not by shared edges
    (a handle in several shells, duplicated faces and triangle soups stay connected). A face
    is protrusion where most of its own samples and its centroid are; a big face is judged by
    its samples, not by its centroid alone. Then step 4 of the module doc.
    """
    part_names(category)
    # a fixed generator: the same mesh always gets the same labels
    samples, sample_face = trimesh.sample.sample_surface(mesh, MESH_SAMPLES,
                                                         seed=np.random.default_rng(0))
    points = np.vstack([samples, mesh.triangles_center])
    face = np.r_[sample_face, np.arange(len(mesh.faces))]
    # the samples weigh by area; centroids only vote for their face
    weights = np.r_[np.ones(len(samples)), np.zeros(len(mesh.faces))]
    profile = fit_profile(samples, faceted=True)
    labels = _protrusion(profile, points, weights, POINT_GRAPH_SPACING * _spacing(samples),
                         margin, grow_margin)
    votes = np.bincount(face, minlength=len(mesh.faces))
    mask = np.bincount(face, weights=labels, minlength=len(mesh.faces)) > 0.5 * votes
    components = trimesh.graph.connected_component_labels(mesh.face_adjacency,
                                                          node_count=len(mesh.faces))
    area = mesh.area_faces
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


@dataclass(frozen=True)
class SegmentStats:
    """How a split looks (checked by :mod:`partwarp.objects.plausible`).

    ``part``: the protrusion's name. ``area_share``: its share of the object's surface area.
    ``protruding_share``: the share of its area farther from the axis than the body's outline
    plus the grow margin (a handle's roots lie on the body or in it, the rest stands out).
    ``azimuth_span_deg``: the smallest arc about the body's axis, in degrees, that holds all
    of that protruding area.
    """

    part: str
    area_share: float
    protruding_share: float
    azimuth_span_deg: float


def segment_stats(parts: Mapping[str, trimesh.Trimesh], category: str) -> SegmentStats:
    """The statistics of an upright object split into ``category``'s (body, protrusion)."""
    body_name, name = part_names(category)
    body, protrusion = parts[body_name], parts[name]
    rng = np.random.default_rng(0)
    profile = fit_profile(trimesh.sample.sample_surface(body, MESH_SAMPLES, seed=rng)[0],
                          faceted=True)
    points = trimesh.sample.sample_surface(protrusion, MESH_SAMPLES // 4, seed=rng)[0]
    excess = profile.radial_distance(points) - profile.outline_radius(points)
    out = points[excess > _margins(profile, None, None)[1]]
    span = 0.0
    if len(out):
        offset = out[:, :2] - profile.center
        azimuth = np.sort(np.degrees(np.arctan2(offset[:, 1], offset[:, 0])))
        span = 360.0 - float(np.diff(np.r_[azimuth, azimuth[0] + 360.0]).max())
    share = float(protrusion.area / (protrusion.area + body.area))
    return SegmentStats(part=name, area_share=share, protruding_share=len(out) / len(points),
                        azimuth_span_deg=span)


def _margins(profile: RevolutionProfile, margin: float | None,
             grow_margin: float | None) -> tuple[float, float]:
    r = profile.typical_radius()
    return (max(0.002, 0.05 * r) if margin is None else margin,
            max(0.0005, 0.01 * r) if grow_margin is None else grow_margin)


def _spacing(points: np.ndarray) -> float:
    """Median distance from each of (n, 3) points to its nearest neighbour."""
    return float(np.median(cKDTree(points).query(points, k=2)[0][:, 1]))


def _protrusion(profile: RevolutionProfile, points: np.ndarray, weights: np.ndarray,
                link: float, margin: float | None, grow_margin: float | None) -> np.ndarray:
    """(n,) bool: the candidate set, linked by distances under ``link``, with the most seed
    weight (step 3)."""
    margin, grow_margin = _margins(profile, margin, grow_margin)
    excess = profile.radial_distance(points) - profile.outline_radius(points)
    seed, candidate = excess > margin, excess > grow_margin
    mask = np.zeros(len(points), dtype=bool)
    if not seed.any():
        return mask
    index = np.flatnonzero(candidate)
    pairs = cKDTree(points[index]).query_pairs(link, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(index), len(index)))
    _, component = connected_components(graph, directed=False)
    weight = weights[index] * seed[index]
    mask[index] = component == np.bincount(component, weights=weight).argmax()
    return mask
