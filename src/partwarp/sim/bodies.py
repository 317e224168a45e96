"""Turning part-labelled objects into PyBullet bodies.

Every convex piece becomes its own link, welded to the base by a fixed joint, so that the
body keeps the part's concavities (a cup's inside, a handle's hole) and the segmentation
image (object id + link index) tells which part a pixel shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from partwarp.objects.base import PartObject

DENSITY = 800.0  # kg/m^3, roughly ceramic-filled plastic; only sets masses and inertias


@dataclass(frozen=True)
class SimBody:
    """A spawned object: its PyBullet id and the part each link belongs to (-1 = base)."""

    body_id: int
    link_parts: dict[int, str]


def pose_to_pybullet(pose: np.ndarray) -> tuple[list[float], list[float]]:
    """(position, xyzw quaternion) of a (4, 4) pose, as PyBullet wants them."""
    return list(pose[:3, 3]), list(Rotation.from_matrix(pose[:3, :3]).as_quat())


def spawn_object(client: int, obj: PartObject, pose: np.ndarray | None = None,
                 fixed: bool = False) -> SimBody:
    """Create ``obj`` in the PyBullet world ``client`` at ``pose`` (object -> world).

    ``fixed`` makes the body static (mass 0). Otherwise masses follow the pieces' volumes.
    """
    import pybullet as pb

    pieces = [(name, piece) for name, part in obj.parts.items() for piece in part.pieces]
    shapes = [pb.createCollisionShape(pb.GEOM_MESH, vertices=piece.vertices.tolist(),
                                      physicsClientId=client) for _, piece in pieces]
    masses = [0.0 if fixed else DENSITY * abs(piece.volume) for _, piece in pieces]
    centres = [piece.center_mass.tolist() for _, piece in pieces]
    n_links = len(pieces) - 1
    position, orientation = pose_to_pybullet(np.eye(4) if pose is None else pose)
    identity = [0.0, 0.0, 0.0, 1.0]
    body = pb.createMultiBody(
        baseMass=masses[0],
        baseCollisionShapeIndex=shapes[0],
        basePosition=position,
        baseOrientation=orientation,
        baseInertialFramePosition=centres[0],
        linkMasses=masses[1:],
        linkCollisionShapeIndices=shapes[1:],
        linkVisualShapeIndices=[-1] * n_links,
        linkPositions=[[0.0, 0.0, 0.0]] * n_links,
        linkOrientations=[identity] * n_links,
        linkInertialFramePositions=centres[1:],
        linkInertialFrameOrientations=[identity] * n_links,
        linkParentIndices=[0] * n_links,
        linkJointTypes=[pb.JOINT_FIXED] * n_links,
        linkJointAxis=[[0.0, 0.0, 1.0]] * n_links,
        physicsClientId=client,
    )
    link_parts = {i - 1: name for i, (name, _) in enumerate(pieces)}
    return SimBody(body, link_parts)
