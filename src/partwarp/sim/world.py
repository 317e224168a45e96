"""A PyBullet world (DIRECT, no GUI) with a floor and a table, stepped a fixed number of times.

Frames: world z up, metres; the floor is the plane z = 0 and the table's top is the plane
z = ``TABLE_Z`` over ``TABLE_EXTENT`` (as in the R-NDF harness, where the table top is at about
1.2 m). Cameras see the table top, as real ones would; the segmented observations
(:func:`partwarp.sim.cameras.observe`) keep only the objects' pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from partwarp.objects.base import PartObject
from partwarp.sim import load_pybullet
from partwarp.sim.bodies import SimBody, spawn_object

TABLE_Z = 1.2
TABLE_EXTENT = ((0.1, 0.9), (-0.6, 0.6))  # x and y ranges of the table top (m)
TABLE_THICKNESS = 0.05
TABLE_RGBA = (0.55, 0.4, 0.25, 1.0)  # cameras see a wooden table top (perception removes it)
TIME_STEP = 1.0 / 240.0  # PyBullet's default; success checks count steps of this length
GRAVITY = -9.81
PARTICLE_GROUP = 16  # a collision group bit of its own (Bullet uses 1 and 2 for bodies)


@dataclass(frozen=True)
class Contact:
    """One contact point of body ``a`` with body ``b``: ``distance`` < 0 is penetration (m);
    ``position``: the point on ``a``, world frame."""

    b: int
    distance: float
    normal_force: float
    position: tuple[float, float, float]


class World:
    """One PyBullet client: floor, optional table and the objects spawned since the last reset."""

    def __init__(self) -> None:
        pb = load_pybullet()
        self._pb = pb
        self.client = pb.connect(pb.DIRECT)
        self.floor = self.table = -1
        self.reset()

    def reset(self, table: bool = True) -> None:
        """Remove every body, then rebuild the floor and (if ``table``) the table."""
        pb, c = self._pb, self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0.0, 0.0, GRAVITY, physicsClientId=c)
        pb.setTimeStep(TIME_STEP, physicsClientId=c)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.floor = pb.createMultiBody(0.0, plane, physicsClientId=c)
        self.table = -1
        if table:
            (x0, x1), (y0, y1) = TABLE_EXTENT
            half = [(x1 - x0) / 2, (y1 - y0) / 2, TABLE_THICKNESS / 2]
            box = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            look = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=TABLE_RGBA,
                                        physicsClientId=c)
            self.table = pb.createMultiBody(
                0.0, box, look, basePosition=[(x0 + x1) / 2, (y0 + y1) / 2,
                                              TABLE_Z - TABLE_THICKNESS / 2],
                physicsClientId=c)

    def spawn(self, obj: PartObject, pose: np.ndarray, fixed: bool = False) -> SimBody:
        """Add ``obj`` at ``pose`` (4, 4; object -> world); ``fixed`` makes it static."""
        return spawn_object(self.client, obj, pose, fixed)

    def spawn_sphere(self, radius: float, position: np.ndarray, velocity: np.ndarray,
                     mass: float) -> int:
        """A free sphere (e.g. a drop of liquid) that collides with every object but no other
        sphere spawned so (PARTICLE_GROUP): drops pass each other, and cost no contacts."""
        pb, c = self._pb, self.client
        shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=radius, physicsClientId=c)
        body = pb.createMultiBody(mass, shape, basePosition=list(position), physicsClientId=c)
        pb.setCollisionFilterGroupMask(body, -1, PARTICLE_GROUP, ~PARTICLE_GROUP,
                                       physicsClientId=c)
        pb.changeDynamics(body, -1, restitution=0.0, lateralFriction=1.0, rollingFriction=0.01,
                          ccdSweptSphereRadius=radius, physicsClientId=c)
        pb.resetBaseVelocity(body, list(velocity), physicsClientId=c)
        return body

    def remove(self, body: int) -> None:
        """Take ``body`` out of the world."""
        self._pb.removeBody(body, physicsClientId=self.client)

    def position(self, body: int) -> np.ndarray:
        """(3,) where ``body``'s base (its centre of mass) is, world frame."""
        return np.asarray(self._pb.getBasePositionAndOrientation(
            body, physicsClientId=self.client)[0])

    def step(self, n: int) -> None:
        for _ in range(n):
            self._pb.stepSimulation(physicsClientId=self.client)

    def contacts(self, body: int, other: int | None = None) -> list[Contact]:
        """Contacts of ``body`` (with ``other`` only, if given) found by the last step or
        :meth:`detect`; includes near-contacts up to PyBullet's contact threshold."""
        kwargs = {} if other is None else {"bodyB": other}
        points = self._pb.getContactPoints(bodyA=body, physicsClientId=self.client, **kwargs)
        return [Contact(p[2], p[8], p[9], p[5]) for p in points]

    def detect(self) -> None:
        """Find contacts at the current poses without stepping (normal forces stay zero)."""
        self._pb.performCollisionDetection(physicsClientId=self.client)

    def penetration(self, body: int, other: int | None = None) -> float:
        """Deepest penetration (m, >= 0) of ``body`` (into ``other``) at the current poses."""
        self.detect()
        return max([-c.distance for c in self.contacts(body, other)] + [0.0])

    def set_friction(self, body: int, friction: float) -> None:
        """Lateral friction coefficient of every link of ``body`` (PyBullet's default: 0.5)."""
        pb, c = self._pb, self.client
        for link in range(-1, pb.getNumJoints(body, physicsClientId=c)):
            pb.changeDynamics(body, link, lateralFriction=friction, physicsClientId=c)

    def close(self) -> None:
        self._pb.disconnect(physicsClientId=self.client)

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
