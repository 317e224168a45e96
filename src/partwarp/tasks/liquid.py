"""Liquid in a pouring vessel, hydrostatically: the level and what leaves through the spout.

The liquid fills ``FILL`` of the vessel's ``body`` (a closed mesh). Turned to any orientation,
its surface is the horizontal plane under which that share of the body lies; the spout is
connected to the body (communicating vessels), so liquid leaves when the plane rises above the
spout's tip, and what lies above the tip's height flows out. The body's volume is represented
by ``INTERIOR_SAMPLES`` points spread uniformly inside it (fixed seed: the same vessel always
gives the same numbers), so "the share of the body below a height" is a count. Pure geometry:
the expert (:mod:`partwarp.tasks.pouring`) tilts by it and the liquid check
(:mod:`partwarp.bench.pour`) pours by it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from partwarp.geometry import make_pose, transform_points
from partwarp.objects.base import PartObject

FILL = 0.5
INTERIOR_SAMPLES = 4000  # about this many grid points inside the body
UP = np.array([0.0, 0.0, 1.0])
MAX_TURN_DEG = 150.0  # a vessel that holds its liquid beyond this is not a pouring vessel


@dataclass(frozen=True, eq=False)
class Vessel:
    """A vessel's body as points (``interior``, (n, 3), object frame) of ``volume_m3`` in
    all, and its spout's tip: ``tip`` (3,) and ``pouring`` (3,), the tip's outward direction,
    object frame."""

    interior: np.ndarray
    volume_m3: float
    tip: np.ndarray
    pouring: np.ndarray

    @classmethod
    def of(cls, obj: PartObject) -> Vessel:
        """The vessel of ``obj`` (parts ``body`` and ``spout``, frame ``spout_tip``); raises
        ValueError naming what is missing. A body that is not a closed surface holds its
        liquid in its convex hull (vessels' bodies are round and nearly convex)."""
        missing = [n for n in ("body", "spout") if n not in obj.parts]
        missing += [] if "spout_tip" in obj.frames else ["frame spout_tip"]
        if missing:
            raise ValueError(f"{obj.category} is not a pouring vessel: it lacks "
                             f"{', '.join(missing)}")
        body = obj.parts["body"].mesh
        if not body.is_watertight:  # a real kettle's body, open where the lid and spout sit
            body = body.convex_hull
        tip = obj.frames["spout_tip"]
        return cls(interior_grid(body, INTERIOR_SAMPLES), float(body.volume), tip[:3, 3].copy(),
                   tip[:3, 2].copy())

    def below(self, pose: np.ndarray, height: float) -> float:
        """The share of the body (posed by ``pose``, 4 x 4) below world height ``height``."""
        return float(np.mean(transform_points(pose, self.interior)[:, 2] < height))

    def room_below_tip(self, pose: np.ndarray) -> float:
        """The share of the body the liquid may fill, at ``pose``, before it leaves."""
        return self.below(pose, float(transform_points(pose, self.tip[None])[0, 2]))

    def heading(self, rotation: np.ndarray) -> np.ndarray:
        """(3,) the horizontal way the spout points (world), the vessel turned by ``rotation``."""
        h = rotation @ self.pouring - (rotation @ self.pouring)[2] * UP
        if np.linalg.norm(h) < 1e-6:  # a spout pointing straight up: the way it leaves the body
            h = rotation @ self.tip - (rotation @ self.tip)[2] * UP
        return h / np.linalg.norm(h)

    def pour_axis(self, rotation: np.ndarray) -> np.ndarray:
        """(3,) the horizontal axis about which turning by a positive angle lowers the spout."""
        return np.cross(UP, self.heading(rotation))

    def turned(self, pose: np.ndarray, degrees: float) -> np.ndarray:
        """``pose`` turned by ``degrees`` about the pour axis through the spout's tip."""
        tip = transform_points(pose, self.tip[None])[0]
        turn = Rotation.from_rotvec(np.radians(degrees) * self.pour_axis(pose[:3, :3]))
        return make_pose(None, tip) @ make_pose(turn.as_matrix()) @ make_pose(None, -tip) @ pose

    def tipping_angle(self, pose: np.ndarray, fill: float = FILL, step_deg: float = 0.5
                      ) -> float:
        """The smallest turn (degrees) from ``pose`` at which liquid filling ``fill`` of the
        body starts to leave; ValueError if none up to ``MAX_TURN_DEG``."""
        for degrees in np.arange(0.0, MAX_TURN_DEG + step_deg, step_deg):
            if self.room_below_tip(self.turned(pose, degrees)) <= fill:
                return float(degrees)
        raise ValueError(f"the vessel holds its liquid when turned {MAX_TURN_DEG:.0f} degrees: "
                         "its spout's tip lies below the liquid in no pose")


def interior_grid(mesh: trimesh.Trimesh, about: int) -> np.ndarray:
    """(n, 3) the points of a regular grid inside closed ``mesh``, about ``about`` of them:
    one vertical ray per grid column, inside between its successive crossings of the surface
    (far faster than testing every point)."""
    lo, hi = mesh.bounds
    step = float(np.cbrt(mesh.volume / about))
    xs, ys = (np.arange(lo[i] + step / 2, hi[i], step) for i in (0, 1))
    columns = np.array(np.meshgrid(xs, ys, indexing="ij")).reshape(2, -1).T
    origins = np.column_stack([columns, np.full(len(columns), lo[2] - step)])
    hits, ray, _ = mesh.ray.intersects_location(
        origins, np.tile(UP, (len(columns), 1)), multiple_hits=True)
    zs = np.arange(lo[2] + step / 2, hi[2], step)
    inside = []
    for i in np.unique(ray):
        crossings = np.sort(hits[ray == i, 2])
        for z0, z1 in zip(crossings[0::2], crossings[1::2], strict=False):
            z = zs[(zs > z0) & (zs < z1)]
            inside.append(np.column_stack([np.tile(columns[i], (len(z), 1)), z]))
    return np.concatenate(inside) if inside else np.zeros((0, 3))
