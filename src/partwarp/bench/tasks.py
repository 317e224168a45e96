"""The benchmark tasks and their random scenes (R-NDF protocol ranges, docs/anchors.md).

A task names the child and parent categories, the expert's placement (pure geometry, from the
objects' task frames) and how the parent is held while the success check runs: the rack stays
fixed as in R-NDF; the mug under a bowl is released (a free body resting on the table), as in
R-NDF's "remove the parent's hold", so a bowl that tips the mug fails.

Scenes: both objects upright on the table with a uniform random yaw, the parent at
x ~ U[0.4, 0.5], y ~ U[0.075, 0.2], the child at x ~ U[0.4, 0.5], y ~ U[-0.3, -0.2]. In the
``any`` pose variant the child is also tilted about a random horizontal axis by up to
``MAX_TILT_DEG`` and held in the air (a static body) with its lowest point ``HOLD_CLEARANCE_M``
above the table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from partwarp.geometry import (
    invert_pose,
    line_distance,
    make_pose,
    transform_points,
    yaw_matrix,
)
from partwarp.objects.base import PartObject
from partwarp.sim.world import TABLE_Z
from partwarp.skill.expert import bowl_on_mug_pose, hang_mug_pose

PoseMode = Literal["upright", "any"]
X_RANGE = (0.4, 0.5)
PARENT_Y_RANGE = (0.075, 0.2)
CHILD_Y_RANGE = (-0.3, -0.2)
MAX_TILT_DEG = 60.0
HOLD_CLEARANCE_M = 0.05


@dataclass(frozen=True)
class Task:
    """One placement task: child on parent.

    ``expert_pose(child, posed_parent)``: (4, 4) world pose of the child (object frame) placed
    on the parent already moved to its world pose; ``clearing(posed_parent)``: (k, 3) unit
    directions in which a small move may free a child that the expert's pose leaves touching
    the parent, the first being the reverse approach (the way it came);
    ``frames``: task frames the expert needs (objects without them get no oracle);
    ``parent_fixed``: the parent is static during the hold check; ``solvable(child, parent)``:
    whether the pair can be done at all (built-in test pairs that cannot are redrawn);
    ``offset(child, child_pose, parent, parent_pose)``: how far (m) a placement is from the
    task's ideal, finer than success (for mug on rack the peg's axis to the centre of the
    handle opening; for bowl on mug the rim's centre to the bowl's axis).
    """

    name: str
    child: str
    parent: str
    expert_pose: Callable[[PartObject, PartObject], np.ndarray]
    clearing: Callable[[PartObject], np.ndarray]
    frames: tuple[str, ...]
    parent_fixed: bool
    solvable: Callable[[PartObject, PartObject], bool]
    offset: Callable[[PartObject, np.ndarray, PartObject, np.ndarray], float]

    def has_frames(self, child: PartObject, parent: PartObject) -> bool:
        """Whether the expert can place ``child`` on ``parent`` (both carry the task frames)."""
        return all(f in child.frames or f in parent.frames for f in self.frames)


def _peg_directions(rack: PartObject) -> np.ndarray:
    """(3, 3): along the peg towards its tip (a hung mug comes off that way), then up and down
    square to the peg (the peg sits between handle and cup wall: one of them may touch it)."""
    axis = rack.frames["peg_tip"][:3, 3] - rack.frames["peg_base"][:3, 3]
    axis /= np.linalg.norm(axis)
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    up /= np.linalg.norm(up)
    return np.stack([axis, up, -up])


CLEARANCE_M = 0.002


def _peg_fits_handle(mug: PartObject, rack: PartObject) -> bool:
    """The peg passes through the handle's hole with 2 mm to spare on every side."""
    needed = 2 * (rack.sizes["peg_radius"] + CLEARANCE_M)
    return min(mug.sizes["handle_opening_width"], mug.sizes["handle_opening_height"]) >= needed


def _bowl_wider_than_rim(bowl: PartObject, mug: PartObject) -> bool:
    """The bowl's outside is wider than the mug's rim, so it can rest on it."""
    return bowl.sizes["outer_radius"] >= mug.sizes["rim_radius"] + CLEARANCE_M


def _peg_to_opening(mug: PartObject, mug_pose: np.ndarray, rack: PartObject,
                    rack_pose: np.ndarray) -> float:
    opening = (mug_pose @ mug.frames["handle_opening"])[:3, 3]
    base, tip = ((rack_pose @ rack.frames[f])[:3, 3] for f in ("peg_base", "peg_tip"))
    return float(line_distance(opening[None], base, (tip - base) / np.linalg.norm(tip - base))[0])


def _rim_to_bowl_axis(bowl: PartObject, bowl_pose: np.ndarray, mug: PartObject,
                      mug_pose: np.ndarray) -> float:
    rim = (mug_pose @ mug.frames["rim"])[:3, 3]
    return float(line_distance(rim[None], bowl_pose[:3, 3], bowl_pose[:3, 2])[0])


def _up(_: PartObject) -> np.ndarray:
    """(1, 3): a bowl comes off a mug upwards."""
    return np.array([[0.0, 0.0, 1.0]])


TASKS: dict[str, Task] = {t.name: t for t in (
    Task("mug-on-rack", "mug", "rack", hang_mug_pose, _peg_directions,
         ("handle_opening", "peg_base", "peg_tip"), parent_fixed=True,
         solvable=_peg_fits_handle, offset=_peg_to_opening),
    Task("bowl-on-mug", "bowl", "mug", bowl_on_mug_pose, _up, ("rim",), parent_fixed=False,
         solvable=_bowl_wider_than_rim, offset=_rim_to_bowl_axis),
)}


def get_task(name: str) -> Task:
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; choose from {sorted(TASKS)}")
    return TASKS[name]


@dataclass(frozen=True)
class Scene:
    """A trial's objects (object frames) and their start poses (4, 4; object -> world)."""

    child: PartObject
    parent: PartObject
    child_pose: np.ndarray
    parent_pose: np.ndarray


def sample_scene(child: PartObject, parent: PartObject, rng: np.random.Generator,
                 pose_mode: PoseMode = "upright") -> Scene:
    """Random start poses for ``child`` and ``parent`` (ranges in the module docstring)."""
    parent_pose = _on_table(rng, PARENT_Y_RANGE)
    child_pose = _on_table(rng, CHILD_Y_RANGE)
    if pose_mode == "any":
        axis_angle = rng.uniform(0, 2 * np.pi)
        tilt = Rotation.from_rotvec(np.radians(rng.uniform(0, MAX_TILT_DEG))
                                    * np.array([np.cos(axis_angle), np.sin(axis_angle), 0.0]))
        child_pose = make_pose(tilt.as_matrix() @ child_pose[:3, :3], child_pose[:3, 3])
        lowest = transform_points(child_pose, child.mesh().vertices)[:, 2].min()
        child_pose[2, 3] += TABLE_Z + HOLD_CLEARANCE_M - lowest
    elif pose_mode != "upright":
        raise ValueError(f"pose mode must be 'upright' or 'any', got {pose_mode!r}")
    return Scene(child, parent, child_pose, parent_pose)


def _on_table(rng: np.random.Generator, y_range: tuple[float, float]) -> np.ndarray:
    """(4, 4) upright pose with a random yaw, base on the table."""
    return make_pose(yaw_matrix(rng.uniform(-np.pi, np.pi)),
                     [rng.uniform(*X_RANGE), rng.uniform(*y_range), TABLE_Z])


def expert_placement(task: Task, scene: Scene) -> np.ndarray:
    """(4, 4) child start -> placed transform that the expert would execute on ``scene``."""
    final = task.expert_pose(scene.child, scene.parent.transformed(scene.parent_pose))
    return final @ invert_pose(scene.child_pose)
