"""The virtual depth camera: what is hidden stays hidden."""

import numpy as np
import pytest
import trimesh

from partwarp.objects import get_family
from partwarp.observation import Camera, orbit_camera
from partwarp.observe import observe


def test_only_the_side_facing_the_camera_is_seen():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    cloud = observe({"ball": sphere}, Camera.look_at((0.5, 0.0, 0.0)), np.random.default_rng(0),
                    depth_noise_m=0.0).clouds["ball"]
    assert 500 < len(cloud) <= 2000
    # the far hemisphere stays hidden, silhouettes included (its samples face away)
    assert (cloud[:, 0] > 0.0).all()
    np.testing.assert_allclose(np.linalg.norm(cloud, axis=1), 0.05, atol=1e-3)


def test_a_part_behind_another_is_occluded():
    front = trimesh.creation.box((0.02, 0.2, 0.2))
    back = trimesh.creation.box((0.02, 0.1, 0.1))
    back.apply_translation((-0.1, 0.0, 0.0))
    cam = orbit_camera((0, 0, 0), 0.6, azimuth_deg=0.0, elevation_deg=0.0)
    seen = observe({"front": front, "back": back}, cam, np.random.default_rng(0))
    assert len(seen.clouds["front"]) > 100 and "back" not in seen.clouds  # unseen: absent
    np.testing.assert_allclose(seen.viewpoints, [cam.position])


def test_the_point_cap_is_per_part_so_a_small_part_keeps_its_points():
    big = trimesh.creation.box((0.02, 0.2, 0.2))
    small = trimesh.creation.box((0.02, 0.02, 0.02))
    small.apply_translation((0.0, 0.15, 0.0))
    cam = orbit_camera((0, 0, 0), 0.6, azimuth_deg=0.0, elevation_deg=0.0)
    alone = observe({"small": small}, cam, np.random.default_rng(0),
                    max_points=None).clouds["small"]
    both = observe({"big": big, "small": small}, cam, np.random.default_rng(0),
                   max_points=300).clouds
    assert len(alone) < 300 and len(both["big"]) == 300
    assert len(both["small"]) == pytest.approx(len(alone), rel=0.05)  # all it has, not a share


def test_a_mug_part_seen_by_the_benchmark_camera_gets_1000_to_2000_points():
    mug = get_family("mug").sample("train", np.random.default_rng(0))
    cam = orbit_camera((0, 0, 0.05), 0.5, azimuth_deg=0.0, elevation_deg=25.0, width=1280,
                       height=960)  # the handle points along +x, towards the camera
    seen = observe({k: p.mesh for k, p in mug.parts.items()}, cam,
                   np.random.default_rng(0)).clouds
    assert len(seen["cup"]) == 2000 and 1000 <= len(seen["handle"]) <= 2000


def test_seeded_noise_is_reproducible_and_along_the_ray():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    cam = Camera.look_at((0.6, 0.0, 0.0))
    a, b = (observe({"box": box}, cam, np.random.default_rng(3), depth_noise_m=0.001).clouds["box"]
            for _ in range(2))
    np.testing.assert_array_equal(a, b)
    front = np.abs(a[:, 0] - 0.05) < 0.005  # the visible face is x = 0.05
    assert front.mean() > 0.95 and 0.0005 < np.std(a[front, 0]) < 0.002


def test_bad_cameras():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="parallel"):
        observe({"box": box}, Camera.look_at((0, 0, 1.0)), np.random.default_rng(0))
    with pytest.raises(ValueError, match="at least one mesh"):
        observe({}, Camera.look_at((1.0, 0, 0)), np.random.default_rng(0))
