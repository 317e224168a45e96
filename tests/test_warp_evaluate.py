"""The reconstruction error is a distance between surfaces, free of point-sampling bias."""

import numpy as np
import pytest
import trimesh

from partwarp.geometry import chamfer
from partwarp.warp.evaluate import surface_chamfer


def test_a_surface_has_zero_error_against_itself_unlike_two_point_samples():
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=64)
    rng = np.random.default_rng(0)
    assert surface_chamfer(mesh, mesh, rng) < 2e-5
    assert chamfer(mesh.sample(2000, seed=1), mesh.sample(2000, seed=2)) > 1e-3


def test_concentric_spheres_are_their_radius_difference_apart():
    inner = trimesh.creation.icosphere(subdivisions=5, radius=0.05)
    outer = trimesh.creation.icosphere(subdivisions=5, radius=0.051)
    assert surface_chamfer(inner, outer, np.random.default_rng(0)) == pytest.approx(1e-3, rel=0.03)
