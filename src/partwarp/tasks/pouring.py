"""Pre-pour alignment: a vessel (teapot, or a watering can treated as a teapot) held with its
spout's tip over a mug standing on the table, tilted to just before the liquid would leave.

Expert: the vessel turned about the world's up so that its spout heads towards the mug's
handle (its body then keeps to the side away from the handle), tilted about the pour axis
(:mod:`partwarp.tasks.liquid`) to ``TILT_MARGIN_DEG`` short of its tipping angle, the spout's
tip ``TIP_ABOVE_RIM_M`` above the rim's centre, then raised until every other point of the
vessel is ``CLEAR_M`` above the mug and the table. Success is judged by pouring
(:mod:`partwarp.bench.pour`). Approach: straight down. Offset: the tip's horizontal distance
from the rim's centre.

``watering-can-over-mug`` transfers a skill learned on teapots (``learn_child``) to watering
cans through ``PART_MAP``, retargeted onto the cans' own models (:mod:`partwarp.skill.retarget`);
the teapot's lid has no counterpart.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from partwarp.geometry import make_pose, transform_points, yaw_matrix
from partwarp.objects.base import PartObject
from partwarp.sim.world import TABLE_Z  # a constant: importing it needs no pybullet
from partwarp.skill.part_map import PartMap
from partwarp.tasks.base import Task, surface_samples, upwards
from partwarp.tasks.liquid import UP, Vessel

TIP_ABOVE_RIM_M = 0.03
TILT_MARGIN_DEG = 3.0
CLEAR_M = 0.025  # above the skills' RESTING_M: the vessel hovers, it does not rest
SURFACE_SAMPLES = 3000
INTERACTION_M = 0.10  # the skills' contact distance: the vessel hovers 2.5+ cm above the mug,
# and at IW's 3 cm only the spout's few points near the rim relate it to the cup (seed 1000,
# 4 demonstrations x 5 `wide` trials, PSW: 0.06 m 15/20, 0.10 m 19/20, 0.15 m 16/20)
PART_MAP = PartMap({"body": "body", "spout": "spout", "handle": "handle"})  # teapot -> can


def pre_pour_pose(vessel: PartObject, mug: PartObject) -> np.ndarray:
    """(4, 4) world pose of ``vessel`` (object frame) ready to pour into ``mug`` (world)."""
    liquid = Vessel.of(vessel)
    rim = mug.frames["rim"][:3, 3]
    towards_handle = mug.parts["handle"].mesh.centroid - rim
    towards_handle -= (towards_handle @ UP) * UP
    heading = liquid.heading(np.eye(3))
    yaw = np.arctan2(np.cross(heading, towards_handle)[2], heading @ towards_handle)
    pose = make_pose(yaw_matrix(yaw))
    pose = liquid.turned(pose, max(0.0, liquid.tipping_angle(pose) - TILT_MARGIN_DEG))
    tip = transform_points(pose, liquid.tip[None])[0]
    pose = make_pose(None, rim + TIP_ABOVE_RIM_M * UP - tip) @ pose
    return make_pose(None, _lift_clear(vessel, pose, mug) * UP) @ pose


def _lift_clear(vessel: PartObject, pose: np.ndarray, mug: PartObject) -> float:
    """How far (m, >= 0) to raise ``vessel`` at ``pose`` so that each of its points is
    ``CLEAR_M`` above the table and above every point of ``mug`` within ``CLEAR_M`` of it
    horizontally (the spout's tip itself stays over the opening, where the mug is low)."""
    points = transform_points(pose, surface_samples(vessel.mesh(), SURFACE_SAMPLES))
    mug_points = surface_samples(mug.mesh(), SURFACE_SAMPLES)
    near = cKDTree(mug_points[:, :2]).query_ball_point(points[:, :2], CLEAR_M)
    needed = [TABLE_Z + CLEAR_M - points[:, 2].min()]
    needed += [mug_points[i, 2].max() + CLEAR_M - z for i, z in zip(near, points[:, 2],
                                                                   strict=True) if i]
    return max(0.0, *needed)


def can_pour(vessel: PartObject, _: PartObject) -> bool:
    """The vessel has a spout its liquid leaves by when turned (:meth:`Vessel.tipping_angle`)."""
    try:
        Vessel.of(vessel).tipping_angle(np.eye(4))
    except ValueError:
        return False
    return True


def tip_to_rim_centre(vessel: PartObject, vessel_pose: np.ndarray, mug: PartObject,
                      mug_pose: np.ndarray) -> float:
    """Horizontal distance (m) of the placed spout's tip from the mug's rim centre."""
    tip = (vessel_pose @ vessel.frames["spout_tip"])[:3, 3]
    rim = (mug_pose @ mug.frames["rim"])[:3, 3]
    return float(np.linalg.norm((tip - rim)[:2]))


def _pouring_task(name: str, child: str, learn_child: str | None = None,
                  part_map: PartMap | None = None) -> Task:
    return Task(name, child, "mug", pre_pour_pose, upwards, (("spout_tip",), ("rim", "rim_radius")),
                parent_fixed=False, solvable=can_pour, offset=tip_to_rim_centre, check="pour",
                interaction_m=INTERACTION_M,
                learn_child=learn_child, part_map=part_map)


TEAPOT_TASK = _pouring_task("teapot-over-mug", "teapot")
WATERING_CAN_TASK = _pouring_task("watering-can-over-mug", "watering_can", "teapot", PART_MAP)
