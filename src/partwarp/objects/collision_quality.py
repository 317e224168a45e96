"""How well a part's convex collision pieces stand for its surface.

A simulator collides the pieces, not the mesh, so two things matter: the pieces must cover the
surface (else a peg passes through a wall), and they must not stick out past it (else they
bridge a handle's hole or fill a cup). :func:`collision_quality` measures both on surface
samples; :func:`handle_gap_point` gives a point that must stay free on a mug: the middle of its
handle's hole.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh

from partwarp.conventions import RandomLike, as_generator

COVER_TOLERANCE_M = 1.5e-3
"""A surface sample counts as covered when it lies inside a piece or within this distance."""

_ON_FACE_M = 1e-5  # a piece's sample this close inside another piece lies on a shared cut


@dataclass(frozen=True)
class CollisionQuality:
    """Coverage and excess of a part's pieces, measured on surface samples.

    ``coverage``: the fraction of the part's surface samples within ``COVER_TOLERANCE_M`` of
    the pieces' union (inside a piece counts as 0). ``excess_p95_m`` / ``excess_max_m``: the 95th
    percentile and the maximum distance from the union's outer surface (samples of the pieces'
    surfaces that lie in no other piece) to the part's surface: how far the pieces stick out.
    ``blocked``: how many of the points that must stay free lie inside a piece.
    """

    coverage: float
    excess_p95_m: float
    excess_max_m: float
    blocked: int

    def meets(self, *, min_coverage: float, max_excess_p95_m: float) -> bool:
        """Whether coverage and the 95th-percentile excess are within bounds and no free point
        is blocked."""
        return (self.coverage >= min_coverage and self.excess_p95_m <= max_excess_p95_m
                and self.blocked == 0)


def collision_quality(mesh: trimesh.Trimesh, pieces: Sequence[trimesh.Trimesh],
                      free_points: np.ndarray | None = None, *, samples: int = 3000,
                      rng: RandomLike = 0) -> CollisionQuality:
    """Coverage and excess of the convex ``pieces`` of the part surface ``mesh``.

    ``samples`` surface points are drawn on the mesh and as many on the pieces (spread by
    area); ``free_points`` ((k, 3), e.g. :func:`handle_gap_point`) must lie outside every piece.
    Distances are exact point-to-triangle distances, so results do not depend on how finely
    the pieces are tessellated.
    """
    if not pieces:
        raise ValueError("no collision pieces to measure")
    rng = as_generator(rng)
    union = trimesh.util.concatenate(list(pieces))
    points = trimesh.sample.sample_surface(mesh, samples, seed=rng)[0]
    gap = np.zeros(len(points))
    outside = _inside_count(points, pieces, -_ON_FACE_M) == 0
    if outside.any():
        gap[outside] = trimesh.proximity.closest_point(union, points[outside])[1]
    on_pieces = trimesh.sample.sample_surface(union, samples, seed=rng)[0]
    # a sample lies in its own piece; one also in another piece is not on the union's surface
    outer = on_pieces[_inside_count(on_pieces, pieces, _ON_FACE_M) <= 1]
    excess = trimesh.proximity.closest_point(mesh, outer)[1] if len(outer) else np.zeros(1)
    blocked = 0
    if free_points is not None:
        blocked = int((_inside_count(np.atleast_2d(free_points), pieces, 0.0) > 0).sum())
    return CollisionQuality(coverage=float((gap <= COVER_TOLERANCE_M).mean()),
                            excess_p95_m=float(np.percentile(excess, 95)),
                            excess_max_m=float(excess.max()), blocked=blocked)


def _inside_count(points: np.ndarray, pieces: Sequence[trimesh.Trimesh],
                  margin: float) -> np.ndarray:
    """How many pieces hold each point, a piece's faces pushed out by ``margin``."""
    count = np.zeros(len(points), dtype=np.int64)
    for piece in pieces:
        low, high = piece.bounds
        near = np.flatnonzero(np.all((points >= low - margin) & (points <= high + margin), axis=1))
        normals = piece.face_normals
        offsets = np.einsum("ij,ij->i", normals, piece.triangles[:, 0]) + margin
        count[near] += np.all(points[near] @ normals.T <= offsets, axis=1)
    return count


def handle_gap_point(cup: trimesh.Trimesh, handle: trimesh.Trimesh) -> np.ndarray:
    """The middle of a mug's handle hole: a (3,) point that no collision piece may hold.

    At the handle's mid-height, halfway along the horizontal line from the cup's axis towards
    the handle between the cup's outer wall and the handle's inner surface (the definition of
    the built-in mugs' ``handle_opening`` frame). Both meshes are upright (+z up). Raises
    ValueError when the handle does not stand off the wall there.
    """
    cup_points = np.asarray(cup.vertices)
    handle_points = trimesh.sample.sample_surface(handle, 4000, seed=0)[0]
    axis = 0.5 * (cup_points[:, :2].min(axis=0) + cup_points[:, :2].max(axis=0))
    out = handle_points[:, :2].mean(axis=0) - axis
    out /= np.linalg.norm(out)
    side = np.array([-out[1], out[0]])
    z_low, z_high = handle_points[:, 2].min(), handle_points[:, 2].max()
    z_mid, slab = 0.5 * (z_low + z_high), 0.1 * (z_high - z_low)

    def near_line(points: np.ndarray) -> np.ndarray:
        """Radial positions (along ``out``) of points close to the vertical plane of the line."""
        xy = points[:, :2] - axis
        keep = (np.abs(points[:, 2] - z_mid) <= slab) & (np.abs(xy @ side) <= slab)
        return xy[keep] @ out

    wall = near_line(trimesh.sample.sample_surface(cup, 20000, seed=0)[0])
    inner = near_line(handle_points)
    inner = inner[inner > 0]
    if not len(wall) or not len(inner) or inner.min() <= wall.max():
        raise ValueError("the handle does not stand off the cup's wall at its mid-height")
    radius = 0.5 * (wall.max() + inner.min())
    return np.array([*(axis + radius * out), z_mid])
