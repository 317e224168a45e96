"""Interaction points between one part of the child and one part of the parent (IW, per part).

With A at its demonstrated final pose, the parent part's reconstructed points closer than
``delta`` to the child part's reconstruction are the interaction points (at most
``max_points``, spread by farthest-point sampling). Each is stored twice:

- on the parent's side as an index into the parent part model's canonical points, so it is read
  off any warped parent part;
- on the child's side as a "virtual point" of the child part: the mean of its ``k`` nearest
  canonical points of the child part model plus fixed offsets (in the child model's frame,
  before scale and pose), so it moves as the child part warps.

On new objects the two sides give two point sets whose rigid alignment (Kabsch) is the child's
relative pose for this pair.

A slender parent part (a rack's peg) gives its points' turn about its own axis from its mean
shape (:func:`parent_surface_points`): a peg's warps match points round the cylinder
arbitrarily, which the clouds cannot see, and its latent moved the interaction points round
the peg, the hung mug with them.

Both sides ignore a fit's stretch (``FitOptions.stretch_std``): the points keep their distance
from the stretched part's free end. A watering can's spout is about twice a teapot's; stretched,
the points found near a teapot spout's middle would move with it and hold the cup there, 5-8 cm
short of the can's tip (seed 1000, 8 trials), where the liquid leaves.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from partwarp.geometry import farthest_point_sampling, frame_from_axis, outward_axis
from partwarp.warp import Fit, ShapeModel
from partwarp.warp.fit import slender

DELTA_M = 0.03  # interaction warping's contact distance
MAX_POINTS = 100
K_ANCHORS = 10
SIDE_POINTS = 20  # parent points nearest the child part that say which side it lies on


@dataclass(frozen=True, eq=False)
class Contact:
    """How a pair's parts met at the demonstrated final pose: ``gap_m``, how close they came
    (m; about 0 for parts in contact), and ``side`` (3,), the unit direction (world) from the
    parent part to the child part where they came closest."""

    gap_m: float
    side: np.ndarray


@dataclass(frozen=True, eq=False)
class InteractionPoints:
    """The interaction points of one (child part, parent part) pair.

    ``parent_indices`` (m,): rows of the parent part model's surface points; ``anchors``
    (m, k): rows of the child part model's surface points; ``offsets`` (m, k, 3): from each
    anchor to the point, in the child model's frame (metres before the fit's scale);
    ``contact``: how the two reconstructed parts met in the demonstration (None when read from
    a file: only learning uses it); ``gaps`` (m,): how far each parent point was from the
    child's whole reconstruction at the demonstrated final pose (:func:`with_gaps`; None in
    skill files before version 4).
    """

    child: str
    parent: str
    parent_indices: np.ndarray
    anchors: np.ndarray
    offsets: np.ndarray
    contact: Contact | None = None
    gaps: np.ndarray | None = None

    def child_points(self, model: ShapeModel, fit: Fit) -> np.ndarray:
        """(m, 3) world positions of the virtual points on the fitted child part."""
        canonical = surface_points(model, fit.latent)
        local = (canonical[self.anchors] + self.offsets).mean(axis=1)
        return fit.to_world(local, stretch=False)

    def parent_points(self, model: ShapeModel, fit: Fit) -> np.ndarray:
        """(m, 3) world positions of the points on the fitted parent part."""
        return fit.to_world(parent_surface_points(model, fit.latent)[self.parent_indices],
                            stretch=False)


def surface_points(model: ShapeModel, latent: np.ndarray | None) -> np.ndarray:
    """(N, 3) warped surface samples in the model frame (the mesh vertices left out; None:
    the mean shape)."""
    return model.generate_points(latent)[: model.n_points]


def parent_surface_points(model: ShapeModel, latent: np.ndarray | None) -> np.ndarray:
    """:func:`surface_points` of a parent part; for a slender one (a peg) each point keeps its
    warped distance along and from the part's main axis and its mean shape's turn about it.

    Why: CPD matched a cylinder's points round its axis as it pleased, so the peg model's warps
    slide them round the peg, unseen by any cloud. Seed 0, `wide` mugs on racks: the handle's
    peg points turned 18-46 degrees between the demonstration's fit and the new peg's in the
    failing trials examined (the hung mug with them, its cup into the trunk), 3-8 degrees in
    most of those that succeeded.
    """
    warped = surface_points(model, latent)
    if latent is None or not slender(model):
        return warped
    mean = surface_points(model, None)
    # each shape's frame: origin at its centroid, z along its main axis (outward)
    (x_m, y_m, _, c_m), (x_w, y_w, a_w, c_w) = (
        frame_from_axis(points.mean(axis=0), outward_axis(points))[:3].T
        for points in (mean, warped))
    turn = np.arctan2((mean - c_m) @ y_m, (mean - c_m) @ x_m)
    local = warped - c_w
    along = local @ a_w
    radius = np.linalg.norm(local - np.outer(along, a_w), axis=1)
    return c_w + np.outer(along, a_w) + radius[:, None] * (
        np.outer(np.cos(turn), x_w) + np.outer(np.sin(turn), y_w))


def find_interaction_points(child: str, child_model: ShapeModel, child_fit: Fit, parent: str,
                            parent_model: ShapeModel, parent_fit: Fit, rng: np.random.Generator,
                            *, delta: float = DELTA_M, max_points: int = MAX_POINTS,
                            k: int = K_ANCHORS) -> InteractionPoints | None:
    """Interaction points of a pair, ``child_fit`` posed at A's final pose; None without contact."""
    parent_world = parent_fit.to_world(parent_surface_points(parent_model, parent_fit.latent),
                                        stretch=False)
    child_local = surface_points(child_model, child_fit.latent)
    child_world = child_fit.to_world(child_local, stretch=False)
    distances, nearest = cKDTree(child_world).query(parent_world, k=1)
    close = np.flatnonzero(distances < delta)
    if len(close) == 0:
        return None
    gap = float(distances.min())
    closest = np.argsort(distances)[:SIDE_POINTS]
    side = (child_world[nearest[closest]] - parent_world[closest]).mean(axis=0)
    close = close[farthest_point_sampling(parent_world[close], max_points, rng)]
    # the parent points in the child model's frame, where the anchors live
    local = child_fit.to_model(parent_world[close], stretch=False)
    _, anchors = cKDTree(child_local).query(local, k=min(k, len(child_local)))
    anchors = anchors.reshape(len(close), -1)
    offsets = local[:, None, :] - child_local[anchors]
    return InteractionPoints(child, parent, close.astype(np.int64), anchors.astype(np.int64),
                             offsets, Contact(gap, side / np.linalg.norm(side)))


def with_gaps(interactions: Mapping[tuple[str, str], InteractionPoints],
              child_surface: np.ndarray, parent_models: Mapping[str, ShapeModel],
              parent_fits: Mapping[str, Fit]) -> dict[tuple[str, str], InteractionPoints]:
    """Every pair's points with their ``gaps``: the distances from its parent points to
    ``child_surface`` (n, 3), the child's reconstruction at the demonstrated final pose."""
    tree = cKDTree(child_surface)
    return {pair: replace(ip, gaps=tree.query(ip.parent_points(parent_models[ip.parent],
                                                               parent_fits[ip.parent]))[0])
            for pair, ip in interactions.items()}


def reconstructions(fits: Mapping[str, Fit], models: Mapping[str, ShapeModel]
                    ) -> dict[str, np.ndarray]:
    """Unit -> (N, 3) world surface samples of its fit, stretched as fitted."""
    return {n: fit.to_world(surface_points(models[n], fit.latent)) for n, fit in fits.items()}
