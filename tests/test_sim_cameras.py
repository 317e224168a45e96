"""The simulated cameras see each part where it is, and bodies go where they are put."""

from __future__ import annotations

import numpy as np
import pytest

from partwarp.geometry import make_pose, nearest_distances, yaw_matrix
from partwarp.objects import get_family
from partwarp.sim.world import TABLE_Z, World

pytest.importorskip("pybullet")


@pytest.fixture(scope="module")
def world():
    with World() as w:
        yield w


def test_each_part_cloud_lies_on_that_part(world):
    from partwarp.sim.cameras import observe, rndf_cameras

    mug = get_family("mug").sample("wide", np.random.default_rng(0))
    rack = get_family("rack").sample("wide", np.random.default_rng(0))
    poses = make_pose(yaw_matrix(0.7), [0.45, -0.25, TABLE_Z]), make_pose(yaw_matrix(2.0),
                                                                           [0.45, 0.1, TABLE_Z])
    world.reset()
    bodies = [world.spawn(o, p, fixed=True) for o, p in zip((mug, rack), poses, strict=True)]
    cameras = rndf_cameras()
    seen = observe(world, cameras, bodies)
    for obj, pose, cloud in zip((mug, rack), poses, (s.clouds for s in seen), strict=True):
        assert set(cloud) == set(obj.part_names)  # every part seen, each under its own name
        truth = obj.transformed(pose).sample_part_points(20000, np.random.default_rng(0))
        for name, points in cloud.items():
            assert len(points) > 50
            others = np.concatenate([truth[n] for n in obj.part_names if n != name])
            on_part = nearest_distances(points, truth[name])
            assert np.percentile(on_part, 95) < 0.003  # depth-buffer error of a few mm at most
            assert np.median(on_part) < np.median(nearest_distances(points, others))


def test_depth_noise_and_drop_change_the_cloud_as_asked(world):
    from partwarp.sim.cameras import observe, rndf_cameras

    bowl = get_family("bowl").sample("train", np.random.default_rng(1))
    world.reset()
    body = world.spawn(bowl, make_pose(None, [0.45, 0.0, TABLE_Z]), fixed=True)
    cameras = rndf_cameras((160, 120))
    clean = observe(world, cameras, [body])[0].clouds["bowl"]
    noisy = observe(world, cameras, [body], np.random.default_rng(0), depth_noise_m=0.002,
                    drop=0.5)[0].clouds["bowl"]
    assert len(noisy) == pytest.approx(len(clean) / 2, rel=0.1)
    with pytest.raises(ValueError, match="rng"):
        observe(world, cameras, [body], depth_noise_m=0.001)


def test_a_body_reports_and_takes_its_object_pose(world):
    mug = get_family("mug").sample("train", np.random.default_rng(0))
    pose = make_pose(yaw_matrix(1.0), [0.4, 0.1, TABLE_Z + 0.2])
    world.reset()
    body = world.spawn(mug, pose)
    np.testing.assert_allclose(body.pose(world.client), pose, atol=1e-6)
    moved = make_pose(yaw_matrix(-0.5), [0.5, -0.1, TABLE_Z + 0.3])
    body.set_pose(world.client, moved)
    np.testing.assert_allclose(body.pose(world.client), moved, atol=1e-6)
