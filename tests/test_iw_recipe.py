"""The `iw` method runs interaction warping's own recipe (docs/skills.md, "IW against its
reference"): every yaw start optimised with a scale per axis, models of 10 training meshes with
8 PCA dimensions and dense whole-object warps at the reference's CPD alpha, the final pose the
Kabsch alignment of the interaction points alone. These tests pin what the method does, so
that a change to the shared code cannot quietly weaken the baseline."""

from __future__ import annotations

import numpy as np
import pytest

from partwarp.bench import BenchConfig
from partwarp.bench.lessons import model_recipes
from partwarp.geometry import kabsch, make_pose, transform_points, yaw_matrix
from partwarp.skill.method import Method, get_method
from partwarp.skill.placement import fit_placement
from partwarp.warp import train_shape_model
from partwarp.warp.coarse import start_rotations

IW = get_method("iw")


def test_iw_fits_whole_objects_from_every_yaw_start_with_a_scale_per_axis():
    assert (IW.variant, IW.select) == ("whole", False)  # one unit per object, its one pair
    starts = start_rotations("upright", IW.fit.n_starts, np.random.default_rng(0))
    assert len(starts) == 12  # the reference's 12 yaws ...
    assert IW.fit.n_refine >= len(starts)  # ... each optimised, none pruned by the coarse stage
    assert IW.fit.axis_scale  # the reference's scale is a 3-vector


def test_iw_models_are_trained_on_ten_meshes_with_eight_dimensions():
    config = BenchConfig("mug-on-rack", methods=("psw", "iw"), trials=2)
    # PSW keeps the run's models; IW's are its own, with dense whole-object warps and the
    # reference's CPD alpha
    assert model_recipes(config) == ((config.n_train, False, None), (10, True, 0.01))
    rng = np.random.default_rng(0)
    blobs = [rng.normal(size=(60, 3)) * [1.0, 1.0 + 0.05 * i, 1.0] for i in range(IW.n_train)]
    assert train_shape_model(blobs, rng, n_points=60, cpd_points=30).n_components == 8
    with pytest.raises(ValueError, match="cpd_alpha must be None or > 0"):
        Method("bad", "whole", False, cpd_alpha=0.0)


def test_iw_places_by_the_kabsch_alignment_of_its_points_alone():
    rng = np.random.default_rng(1)
    child = rng.uniform(-0.05, 0.05, size=(40, 3))
    moved = make_pose(yaw_matrix(0.4), [0.1, -0.2, 0.05])
    parent = transform_points(moved, child) + rng.normal(scale=0.002, size=child.shape)
    # an observed surface (a 3 cm ball) whose reconstruction lies 2 cm off: it pulls elsewhere
    ball = rng.normal(size=(200, 3))
    observed = {"whole": 0.03 * ball / np.linalg.norm(ball, axis=1, keepdims=True)}
    targets = {"whole": transform_points(moved, observed["whole"]) + [0.02, 0.0, 0.0]}
    iw = fit_placement(observed, targets, [(child, parent)], [moved], rng,
                       surface_weight=IW.surface_weight)
    np.testing.assert_allclose(iw.transform, kabsch(child, parent), atol=1e-12)
    psw = fit_placement(observed, targets, [(child, parent)], [moved], rng,
                        surface_weight=get_method("psw").surface_weight)
    assert np.linalg.norm(psw.transform[:3, 3] - iw.transform[:3, 3]) > 0.001  # PSW: pulled
