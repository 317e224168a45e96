"""The virtual depth camera: what is hidden stays hidden."""

import numpy as np
import pytest
import trimesh

from partwarp.observe import Camera, observe, orbit_camera


def test_only_the_side_facing_the_camera_is_seen():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    cloud = observe({"ball": sphere}, Camera(position=(0.5, 0.0, 0.0)), np.random.default_rng(0),
                    noise_std=0.0)["ball"]
    assert 500 < len(cloud) <= 2000
    # the far hemisphere stays hidden (z-buffer splatting lets a few silhouette pixels through)
    assert (cloud[:, 0] > 0.0).mean() > 0.98
    np.testing.assert_allclose(np.linalg.norm(cloud, axis=1), 0.05, atol=1e-3)


def test_a_part_behind_another_is_occluded():
    front = trimesh.creation.box((0.02, 0.2, 0.2))
    back = trimesh.creation.box((0.02, 0.1, 0.1))
    back.apply_translation((-0.1, 0.0, 0.0))
    cam = orbit_camera((0, 0, 0), 0.6, azimuth_deg=0.0, elevation_deg=0.0)
    cloud = observe({"front": front, "back": back}, cam, np.random.default_rng(0))
    assert len(cloud["front"]) > 100 and len(cloud["back"]) == 0


def test_seeded_noise_is_reproducible_and_along_the_ray():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    cam = Camera(position=(0.6, 0.0, 0.0))
    a = observe({"box": box}, cam, np.random.default_rng(3), noise_std=0.001)["box"]
    b = observe({"box": box}, cam, np.random.default_rng(3), noise_std=0.001)["box"]
    np.testing.assert_array_equal(a, b)
    front = np.abs(a[:, 0] - 0.05) < 0.005  # the visible face is x = 0.05
    assert front.mean() > 0.95 and 0.0005 < np.std(a[front, 0]) < 0.002


def test_bad_cameras():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="parallel"):
        observe({"box": box}, Camera(position=(0, 0, 1.0)), np.random.default_rng(0))
    with pytest.raises(ValueError, match="at least one mesh"):
        observe({}, Camera(position=(1.0, 0, 0)), np.random.default_rng(0))
