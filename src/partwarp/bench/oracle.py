"""The oracle: the scripted expert's placement, cleared of the parent's collision shapes.

The expert's pose (:attr:`partwarp.tasks.Task.expert_pose`) is geometry on surface meshes;
the simulator collides convex pieces, which bulge a little past the surface, and the expert's
resting height for a bowl uses the rim's outer edge. So the oracle takes the smallest move, in
``RETREAT_STEP_M`` steps up to ``MAX_RETREAT_M`` along one of the task's clearing directions
(up for a bowl; for a mug along the peg, up or down), that leaves it clear of the parent.
The demonstration uses the same pose, so what the methods learn is a placement the simulator
accepts.
"""

from __future__ import annotations

import numpy as np

from partwarp.geometry import invert_pose, make_pose
from partwarp.observation import Observation
from partwarp.sim.world import World
from partwarp.skill import Demonstration
from partwarp.tasks import Scene, Task

RETREAT_STEP_M = 0.0005
MAX_RETREAT_M = 0.05  # 2 cm left 18 of 300 `wide` bowls in the rim (the bowl on convex pieces)
CLEAR_M = 5e-4  # penetration the oracle accepts: PyBullet reports up to ~0.2 mm at 2 mm clearance


def oracle_placement(world: World, task: Task, scene: Scene) -> np.ndarray:
    """(4, 4) child start -> placed transform: the expert's pose, retreated clear of the parent.

    Resets ``world``; the parent is spawned fixed at its start pose.
    """
    posed_parent = scene.parent.transformed(scene.parent_pose)
    expert = task.expert_pose(scene.child, posed_parent)
    world.reset()
    parent = world.spawn(scene.parent, scene.parent_pose, fixed=True).body_id
    child = world.spawn(scene.child, expert, fixed=True)
    directions = task.clearing(posed_parent)
    n_steps = int(round(MAX_RETREAT_M / RETREAT_STEP_M))
    for pose in (make_pose(None, k * RETREAT_STEP_M * d) @ expert
                 for k in range(n_steps + 1) for d in directions):
        child.set_pose(world.client, pose)
        if world.penetration(child.body_id, parent) <= CLEAR_M:
            return pose @ invert_pose(scene.child_pose)
    return expert @ invert_pose(scene.child_pose)  # nothing clears: the success check will say


def expert_demonstration(world: World, task: Task, scene: Scene, child_seen: Observation,
                         parent_seen: Observation) -> Demonstration:
    """A demonstration of ``task`` on ``scene``: the oracle's placement, with the objects as
    the cameras saw them at their start poses, as a robot sees a demonstration (both seen by
    the same cameras)."""
    transform = oracle_placement(world, task, scene)
    approach = task.approach(scene.parent.transformed(scene.parent_pose))
    return Demonstration(
        scene.child.category, scene.parent.category, child_seen.clouds, parent_seen.clouds,
        transform, tuple(approach), {"expert": True, "task": task.name,
                                     "child": dict(scene.child.params),
                                     "parent": dict(scene.parent.params)},
        child_seen.viewpoints)
