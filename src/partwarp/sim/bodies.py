"""Turning part-labelled objects into PyBullet bodies.

Every convex piece becomes its own link, welded to the base by a fixed joint, so that the
body keeps the part's concavities (a cup's inside, a handle's hole) and the segmentation
image (object id + link index) tells which part a pixel shows. The first link of every part
carries the part's surface mesh as its visual shape (what cameras see); the other links of the
part have none, so a pixel's link always names its part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from partwarp.geometry import invert_pose, make_pose
from partwarp.objects.base import PartObject
from partwarp.sim import load_pybullet

DENSITY = 800.0  # kg/m^3, roughly ceramic-filled plastic; only sets masses and inertias


@dataclass(frozen=True)
class SimBody:
    """A spawned object: its PyBullet id and the part each link belongs to (-1 = base)."""

    body_id: int
    link_parts: dict[int, str]

    def pose(self, client: int) -> np.ndarray:
        """(4, 4) current object -> world pose (PyBullet reports the base's inertial frame)."""
        pb = load_pybullet()
        position, orientation = pb.getBasePositionAndOrientation(self.body_id,
                                                                 physicsClientId=client)
        com = make_pose(Rotation.from_quat(orientation), position)
        return com @ invert_pose(self._inertial(client))

    def set_pose(self, client: int, pose: np.ndarray) -> None:
        """Teleport the body to object -> world ``pose`` (4, 4)."""
        pb = load_pybullet()
        position, orientation = pose_to_pybullet(pose @ self._inertial(client))
        pb.resetBasePositionAndOrientation(self.body_id, position, orientation,
                                           physicsClientId=client)

    def _inertial(self, client: int) -> np.ndarray:
        """(4, 4) the base's inertial frame in the object frame."""
        pb = load_pybullet()
        position, orientation = pb.getDynamicsInfo(self.body_id, -1, physicsClientId=client)[3:5]
        return make_pose(Rotation.from_quat(orientation), position)


def pose_to_pybullet(pose: np.ndarray) -> tuple[list[float], list[float]]:
    """(position, xyzw quaternion) of a (4, 4) pose, as PyBullet wants them."""
    return list(pose[:3, 3]), list(Rotation.from_matrix(pose[:3, :3]).as_quat())


def spawn_object(client: int, obj: PartObject, pose: np.ndarray | None = None,
                 fixed: bool = False) -> SimBody:
    """Create ``obj`` in the PyBullet world ``client`` at ``pose`` (object -> world).

    ``fixed`` makes the body static (mass 0). Otherwise masses follow the pieces' volumes.
    """
    pb = load_pybullet()
    pieces = [(name, piece) for name, part in obj.parts.items() for piece in part.pieces]
    shapes = [pb.createCollisionShape(pb.GEOM_MESH, vertices=piece.vertices.tolist(),
                                      physicsClientId=client) for _, piece in pieces]
    first = {name: i for i, (name, _) in reversed(list(enumerate(pieces)))}
    visuals = [_visual_shape(client, obj.parts[name].mesh) if first[name] == i else -1
               for i, (name, _) in enumerate(pieces)]
    masses = [0.0 if fixed else DENSITY * abs(piece.volume) for _, piece in pieces]
    centres = [piece.center_mass.tolist() for _, piece in pieces]
    n_links = len(pieces) - 1
    position, orientation = pose_to_pybullet(np.eye(4) if pose is None else pose)
    identity = [0.0, 0.0, 0.0, 1.0]
    body = pb.createMultiBody(
        baseMass=masses[0],
        baseCollisionShapeIndex=shapes[0],
        baseVisualShapeIndex=visuals[0],
        basePosition=position,
        baseOrientation=orientation,
        baseInertialFramePosition=centres[0],
        linkMasses=masses[1:],
        linkCollisionShapeIndices=shapes[1:],
        linkVisualShapeIndices=visuals[1:],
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


def _visual_shape(client: int, mesh: trimesh.Trimesh) -> int:
    pb = load_pybullet()
    return pb.createVisualShape(pb.GEOM_MESH, vertices=mesh.vertices.tolist(),
                                indices=mesh.faces.reshape(-1).tolist(),
                                physicsClientId=client)
