"""The success check of a placement, in three stages with fixed step counts (never wall-clock).

1. No clipping: the child is spawned at its placed pose next to the parent (held as the task
   says) and the table; at that instant the deepest penetration of any child contact must be at
   most ``MAX_PENETRATION_M``, and after one step the summed normal force on the child must be
   at most ``MAX_NORMAL_FORCE_N`` (a body placed inside another is pushed out by a force far
   above its weight, while the expert's bowl resting on a rim needs about its weight). The
   paper measures clipping by the force alone; for a light child that lets deep overlaps pass
   (a 70 g mug raised 12 mm into the peg overlaps it by 10 mm and is pushed out with 4.6 N), so
   ``Outcome.paper_failure`` gives that verdict next to ours, for comparison with its numbers.
2. Holds: the child is released and simulated ``HOLD_STEPS`` (2 s at 240 Hz). It must then
   touch the parent and touch neither the table nor the floor. "Touch" means a contact point
   closer than ``TOUCH_M``.
3. Upside down (R-NDF's interpenetration test): a fresh world without a table; the parent is
   flipped about a horizontal axis through its bounding-box centre, raised ``FLIP_RAISE_M`` and
   fixed; the child is spawned at the same pose relative to it and simulated ``HOLD_STEPS``
   without friction. It must have come off (touch the parent no more): a child that clipped
   into the parent, or is locked through it, stays. Friction is off because a correctly hung
   mug rests, upside down, with its cup wall on the flipped peg, which now slopes down by as
   little as 27 degrees: friction (0.5) would hold it there, and the test is about geometry.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from partwarp.geometry import make_pose
from partwarp.objects.base import PartObject
from partwarp.sim.bodies import SimBody
from partwarp.sim.world import World
from partwarp.tasks import Scene, Task

MAX_PENETRATION_M = 0.002
MAX_NORMAL_FORCE_N = 50.0
HOLD_STEPS = 480
TOUCH_M = 0.001
FLIP_RAISE_M = 0.15
FAILURES = ("clipping", "fell_off", "touches_table", "touches_floor", "stuck_upside_down")
PAPER_FAILURES = ("contact_force", *FAILURES[1:])  # clipping as the paper measures it


@dataclass(frozen=True, eq=False)
class Outcome:
    """Result of :func:`check_placement`: ``failure`` names the first check that failed
    (one of ``FAILURES``) or is None; ``paper_failure`` the same with clipping judged by the
    normal force alone (one of ``PAPER_FAILURES``); the measured penetration and force.
    For pictures: ``penetrations`` (k, 4), each penetrating contact of the child at the placed
    pose (world point on the child, depth in m; the deepest is ``penetration_m``);
    ``rest_pose`` (4, 4), the child's object -> world pose where stage 2 left it (after the hold,
    or after the one step when the force ended the check), and ``parent_rest_pose`` the
    parent's (None when the task holds the parent fixed). A pour
    (:func:`partwarp.bench.pour.check_pour`) also gives ``poured`` and ``spilled`` (shares of
    the liquid's drops that left the vessel, and of those that missed the mug) and ``drops``
    (k, 3), where the drops that left came to rest."""

    success: bool
    failure: str | None
    penetration_m: float
    normal_force_n: float
    paper_failure: str | None
    penetrations: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    rest_pose: np.ndarray | None = None
    parent_rest_pose: np.ndarray | None = None
    poured: float | None = None
    spilled: float | None = None
    drops: np.ndarray | None = None


def check_placement(world: World, task: Task, scene: Scene, placement: np.ndarray) -> Outcome:
    """Run the three checks on ``placement`` (4, 4; child start -> placed) in ``world``.

    A placement whose penetration fails goes through the other stages too, for
    ``paper_failure``. The world is reset; afterwards it holds the last stage's bodies.
    """
    child_pose = placement @ scene.child_pose
    world.reset()
    held = world.spawn(scene.parent, scene.parent_pose, fixed=True)
    body = world.spawn(scene.child, child_pose)
    child = body.body_id
    depth = world.penetration(child)
    penetrations = penetrating_contacts(world, child)
    free = None if task.parent_fixed else _released(world, scene.parent, scene.parent_pose,
                                                    held.body_id)
    parent = (held if free is None else free).body_id
    world.step(1)
    force = sum(c.normal_force for c in world.contacts(child))
    if force > MAX_NORMAL_FORCE_N:
        return Outcome(False, "clipping", depth, force, "contact_force", penetrations,
                       *_poses(world, body, free))
    world.step(HOLD_STEPS - 1)
    rest = _poses(world, body, free)
    failure = None
    if not _touches(world, child, parent):
        failure = "fell_off"
    elif _touches(world, child, world.table):
        failure = "touches_table"
    elif _touches(world, child, world.floor):
        failure = "touches_floor"
    if failure is None and _stays_upside_down(world, scene, child_pose):
        failure = "stuck_upside_down"
    ours = "clipping" if depth > MAX_PENETRATION_M else failure
    return Outcome(ours is None, ours, depth, force, failure, penetrations, *rest)


def penetrating_contacts(world: World, body: int) -> np.ndarray:
    """(k, 4) ``body``'s penetrating contacts found by the last detection: world point on it,
    depth (m)."""
    return np.array([[*c.position, -c.distance] for c in world.contacts(body)
                     if c.distance < 0]).reshape(-1, 4)


def _released(world: World, obj: PartObject, pose: np.ndarray, body: int) -> SimBody:
    """Swap the static parent used for the clipping check for a free one at the same pose."""
    world.remove(body)
    return world.spawn(obj, pose)


def _poses(world: World, child: SimBody, parent: SimBody | None
           ) -> tuple[np.ndarray, np.ndarray | None]:
    """The child's and the free parent's (if any) current object -> world poses."""
    return child.pose(world.client), None if parent is None else parent.pose(world.client)


def _touches(world: World, a: int, b: int) -> bool:
    return any(c.distance < TOUCH_M for c in world.contacts(a, b))


def _stays_upside_down(world: World, scene: Scene, child_pose: np.ndarray) -> bool:
    """R-NDF's test: with the parent flipped, does the child still touch it after the hold?"""
    vertices = scene.parent.transformed(scene.parent_pose).mesh().vertices
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    flip = (make_pose(None, centre + [0.0, 0.0, FLIP_RAISE_M])
            @ make_pose(np.diag([1.0, -1.0, -1.0])) @ make_pose(None, -centre))
    world.reset(table=False)
    parent = world.spawn(scene.parent, flip @ scene.parent_pose, fixed=True).body_id
    child = world.spawn(scene.child, flip @ child_pose).body_id
    for body in (parent, child):
        world.set_friction(body, 0.0)
    world.step(HOLD_STEPS)
    return _touches(world, child, parent)

