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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from partwarp.geometry import farthest_point_sampling, invert_pose, transform_points
from partwarp.warp import Fit, ShapeModel

DELTA_M = 0.03  # interaction warping's contact distance
MAX_POINTS = 100
K_ANCHORS = 10


@dataclass(frozen=True, eq=False)
class InteractionPoints:
    """The interaction points of one (child part, parent part) pair.

    ``parent_indices`` (m,): rows of the parent part model's surface points; ``anchors``
    (m, k): rows of the child part model's surface points; ``offsets`` (m, k, 3): from each
    anchor to the point, in the child model's frame (metres before the fit's scale).
    """

    child: str
    parent: str
    parent_indices: np.ndarray
    anchors: np.ndarray
    offsets: np.ndarray

    @property
    def gap_m(self) -> float:
        """Closest approach of the parent-side points to the child part (m, before the fit's
        scale; ``offsets[:, 0]`` lead from the nearest anchor): about 0 for parts in contact."""
        return float(np.linalg.norm(self.offsets[:, 0], axis=1).min())

    def child_points(self, model: ShapeModel, fit: Fit) -> np.ndarray:
        """(m, 3) world positions of the virtual points on the fitted child part."""
        canonical = surface_points(model, fit.latent)
        local = (canonical[self.anchors] + self.offsets).mean(axis=1)
        return transform_points(fit.pose, fit.scale * local)

    def parent_points(self, model: ShapeModel, fit: Fit) -> np.ndarray:
        """(m, 3) world positions of the points on the fitted parent part."""
        return transform_points(fit.pose, fit.scale * surface_points(model, fit.latent)
                                [self.parent_indices])


def surface_points(model: ShapeModel, latent: np.ndarray) -> np.ndarray:
    """(N, 3) warped surface samples in the model frame (the mesh vertices left out)."""
    return model.generate_points(latent)[: model.n_points]


def find_interaction_points(child: str, child_model: ShapeModel, child_fit: Fit, parent: str,
                            parent_model: ShapeModel, parent_fit: Fit, rng: np.random.Generator,
                            delta: float = DELTA_M, max_points: int = MAX_POINTS,
                            k: int = K_ANCHORS) -> InteractionPoints | None:
    """Interaction points of a pair, ``child_fit`` posed at A's final pose; None without contact."""
    parent_world = transform_points(parent_fit.pose, parent_fit.scale
                                    * surface_points(parent_model, parent_fit.latent))
    child_local = surface_points(child_model, child_fit.latent)
    child_world = transform_points(child_fit.pose, child_fit.scale * child_local)
    close = np.flatnonzero(cKDTree(child_world).query(parent_world, k=1)[0] < delta)
    if len(close) == 0:
        return None
    close = close[farthest_point_sampling(parent_world[close], max_points, rng)]
    # the parent points in the child model's frame, where the anchors live
    local = transform_points(invert_pose(child_fit.pose), parent_world[close]) / child_fit.scale
    _, anchors = cKDTree(child_local).query(local, k=min(k, len(child_local)))
    anchors = anchors.reshape(len(close), -1)
    offsets = local[:, None, :] - child_local[anchors]
    return InteractionPoints(child, parent, close.astype(np.int64), anchors.astype(np.int64),
                             offsets)
