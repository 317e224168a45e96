"""The success check of a pre-pour placement: pour, and see where the liquid lands.

1. No clipping: the vessel, held (static) at its placed pose, and the mug, free on the table;
   the deepest penetration of any vessel contact must be at most ``MAX_PENETRATION_M``.
2. Pour: the vessel is turned ``TURN_DEG`` about its pour axis through the spout's tip, over
   ``TURN_STEPS`` steps, held kinematically. The liquid (:mod:`partwarp.tasks.liquid`) is
   ``particles`` drops of equal volume filling half the body; as the level rises above the tip,
   the drops above it leave through the tip, each spawned just beyond it with the spout's
   direction at ``EXIT_SPEED_M_S``, and fall as spheres of ``radius`` that collide with the
   mug, the vessel and the table (not each other). Then ``SETTLE_STEPS`` more steps.
3. Success: some liquid left (else ``no_pour``), at least ``IN_MUG_SHARE`` of it lies inside
   the mug's cup (else ``spilled``), and the mug still stands (its axis within
   ``UPRIGHT_DEG`` of up, else ``mug_tipped``).

Every count is in fixed steps of the world's time step, so a check is deterministic.
"""

from __future__ import annotations

import numpy as np

from partwarp.bench.success import MAX_PENETRATION_M, Outcome, penetrating_contacts
from partwarp.geometry import invert_pose, transform_points
from partwarp.sim.world import TABLE_Z, World
from partwarp.tasks import Scene, Task
from partwarp.tasks.liquid import FILL, Vessel

PARTICLES = 150
PARTICLE_RADIUS_M = 0.004
MAX_PARTICLE_RADIUS_M = 0.005
MIN_PARTICLES = 20  # fewer drops cannot tell 70 % from 75 %
TURN_DEG = 35.0
TURN_STEPS = 240
SETTLE_STEPS = 240
EXIT_SPEED_M_S = 0.1
WATER_KG_M3 = 1000.0
IN_MUG_SHARE = 0.7
UPRIGHT_DEG = 20.0
FAILURES = ("clipping", "no_pour", "spilled", "mug_tipped")


def check_pour(world: World, task: Task, scene: Scene, placement: np.ndarray, *,
               particles: int = PARTICLES, radius: float = PARTICLE_RADIUS_M) -> Outcome:
    """Pour from the vessel at ``placement`` (4, 4; child start -> placed) into the mug, in
    ``world`` (reset); the outcome's ``poured`` and ``spilled`` are shares of the drops,
    ``drops`` (k, 3) where the drops that left came to rest (world)."""
    if not isinstance(particles, int | np.integer) or particles < MIN_PARTICLES:
        raise ValueError(f"particles must be an integer of at least {MIN_PARTICLES}, got "
                         f"{particles!r}")
    if not 0 < radius <= MAX_PARTICLE_RADIUS_M:
        raise ValueError(f"particle radius must be in (0, {MAX_PARTICLE_RADIUS_M}] m, got "
                         f"{radius!r}")
    vessel = Vessel.of(scene.child)
    pose = placement @ scene.child_pose
    world.reset()
    mug = world.spawn(scene.parent, scene.parent_pose)
    held = world.spawn(scene.child, pose, fixed=True)
    depth = world.penetration(held.body_id)
    penetrations = penetrating_contacts(world, held.body_id)
    if depth > MAX_PENETRATION_M:
        return Outcome(False, "clipping", depth, 0.0, "clipping", penetrations, pose,
                       mug.pose(world.client))
    share = FILL / particles  # of the body's volume, per drop
    mass = WATER_KG_M3 * share * vessel.volume_m3
    live: list[int] = []
    ends: list[tuple[np.ndarray, bool]] = []  # where each drop came to rest; in the cup?
    for step in range(1, TURN_STEPS + SETTLE_STEPS + 1):
        if step <= TURN_STEPS:
            turned = vessel.turned(pose, TURN_DEG * step / TURN_STEPS)
            held.set_pose(world.client, turned)
            due = min(particles, int((FILL - vessel.room_below_tip(turned)) / share + 0.5))
            tip = transform_points(turned, vessel.tip[None])[0]
            out = turned[:3, :3] @ vessel.pouring
            for _ in range(due - len(live) - len(ends)):
                live.append(world.spawn_sphere(radius, tip + (radius + 0.002) * out,
                                               EXIT_SPEED_M_S * out, mass))
        world.step(1)
        live = _settle_drops(world, scene, mug.pose(world.client), live, ends, radius,
                             last=step == TURN_STEPS + SETTLE_STEPS)
    mug_pose = mug.pose(world.client)
    poured = len(ends) / particles
    spilled = float(np.mean([not inside for _, inside in ends])) if ends else 0.0
    failure = None
    if not ends:
        failure = "no_pour"
    elif 1.0 - spilled < IN_MUG_SHARE:
        failure = "spilled"
    elif mug_pose[2, 2] < np.cos(np.radians(UPRIGHT_DEG)):
        failure = "mug_tipped"
    return Outcome(failure is None, failure, depth, 0.0, failure, penetrations,
                   held.pose(world.client), mug_pose, poured=poured, spilled=spilled,
                   drops=np.array([p for p, _ in ends]).reshape(-1, 3))


def _settle_drops(world: World, scene: Scene, mug_pose: np.ndarray, live: list[int],
                  ends: list[tuple[np.ndarray, bool]], radius: float, last: bool
                  ) -> list[int]:
    """Take out of the world the drops whose fate is known, recording it in ``ends``: in the
    cup once below its rim, spilled once down on the table or the floor (or, on the
    ``last`` step, wherever a drop is); the drops still falling stay (returned). Taking them
    out keeps the contacts few (PyBullet reuses their ids), and a drop in the cup cannot get
    out again."""
    if not live:
        return live
    where = np.array([world.position(d) for d in live])
    inside = _in_cup(scene, mug_pose, where)
    down = where[:, 2] < TABLE_Z + 2 * radius
    falling = []
    for drop, point, into, fell in zip(live, where, inside, down, strict=True):
        if into or fell or last:
            ends.append((point, bool(into)))
            world.remove(drop)
        else:
            falling.append(drop)
    return falling


def _in_cup(scene: Scene, mug_pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(k,) which ``points`` (world) lie inside the cup of the mug at ``mug_pose``: within its
    inner rim radius of its axis, below the rim and above the mug's base."""
    mug = scene.parent
    local = transform_points(invert_pose(mug_pose @ mug.frames["rim"]), points)
    radius = mug.sizes.get("rim_inner_radius", mug.sizes["rim_radius"])
    height = mug.frames["rim"][2, 3] - mug.mesh().bounds[0, 2]
    return (np.linalg.norm(local[:, :2], axis=1) < radius) & (local[:, 2] < 0) & (
        local[:, 2] > -height)
