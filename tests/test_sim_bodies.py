"""Collision pieces keep concavity in PyBullet: things dropped into a cup or bowl stay inside."""

from __future__ import annotations

import numpy as np
import pytest

from partwarp.objects import get_family
from partwarp.sim.bodies import spawn_object

pb = pytest.importorskip("pybullet")


@pytest.fixture()
def world():
    client = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, -9.81, physicsClientId=client)
    plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
    pb.createMultiBody(0, plane, physicsClientId=client)
    yield client
    pb.disconnect(client)


def _drop_ball(client: int, position, radius: float = 0.01, steps: int = 480) -> np.ndarray:
    shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=radius, physicsClientId=client)
    ball = pb.createMultiBody(0.01, shape, basePosition=list(position), physicsClientId=client)
    for _ in range(steps):  # 2 s at PyBullet's default 240 Hz
        pb.stepSimulation(physicsClientId=client)
    return np.array(pb.getBasePositionAndOrientation(ball, physicsClientId=client)[0])


@pytest.mark.parametrize("dist", ["train", "wide"])
def test_a_ball_dropped_into_a_cup_stays_inside_it(world, dist):
    mug = get_family("mug").sample(dist, np.random.default_rng(11))
    spawn_object(world, mug, fixed=True)
    height, inner = mug.sizes["cup_height"], mug.sizes["rim_inner_radius"]
    inside = _drop_ball(world, [0.005, 0.0, height + 0.05])
    assert np.hypot(inside[0], inside[1]) < inner and inside[2] < height
    assert inside[2] == pytest.approx(mug.params["floor"] + 0.01, abs=2e-3)  # on the floor
    beside = _drop_ball(world, [-(mug.sizes["rim_radius"] + 0.05), 0.0, height + 0.05])
    assert beside[2] == pytest.approx(0.01, abs=1e-3)  # control: it falls to the ground


def test_a_ball_dropped_into_a_bowl_rolls_to_its_bottom(world):
    bowl = get_family("bowl").sample("wide", np.random.default_rng(3))
    spawn_object(world, bowl, fixed=True)
    rest = _drop_ball(world, [0.3 * bowl.sizes["rim_radius"], 0.0, bowl.sizes["height"] + 0.05],
                      steps=1200)
    assert np.hypot(rest[0], rest[1]) < 0.5 * bowl.sizes["rim_radius"]
    assert rest[2] < bowl.sizes["height"]


def test_every_link_is_labelled_with_its_part(world):
    mug = get_family("mug").sample("train", np.random.default_rng(0))
    body = spawn_object(world, mug, fixed=True)
    assert pb.getNumJoints(body.body_id, physicsClientId=world) == len(body.link_parts) - 1
    counts = {name: list(body.link_parts.values()).count(name) for name in mug.part_names}
    assert counts == {name: len(part.pieces) for name, part in mug.parts.items()}
