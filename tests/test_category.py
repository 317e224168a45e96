"""Part decomposition with relational labels: every part fitted, handles on the right side."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from partwarp.category import CategoryModel, train_category
from partwarp.geometry import make_pose, nearest_distances, rotation_angle
from partwarp.object_fit import fit_object
from partwarp.objects import get_family
from partwarp.observation import Observation, orbit_camera
from partwarp.observe import observe
from partwarp.relations import LabelRule, find_adjacency, near_labels, part_labellings
from partwarp.warp import fit_shape
from partwarp.warp.evaluate import surface_chamfer
from partwarp.warp.fit import slender

TRAIN = dict(n_points=1000, cpd_points=200)


@pytest.fixture(scope="module")
def mug_model(trainer) -> CategoryModel:
    mugs = get_family("mug").sample_many("train", 5, seed=0)
    return trainer(mugs, np.random.default_rng(0), **TRAIN)  # test_skill's mug model


def _view(obj, yaw_deg: float, camera_azimuth_deg: float, elevation_deg: float, seed: int):
    pose = make_pose(Rotation.from_euler("z", yaw_deg, degrees=True), [0.4, -0.2, 0.0])
    world = obj.transformed(pose)
    camera = orbit_camera(pose[:3, 3] + [0, 0, 0.05], 0.5, camera_azimuth_deg, elevation_deg)
    clouds = observe({n: p.mesh for n, p in world.parts.items()}, camera,
                     np.random.default_rng(seed)).clouds
    return world, clouds


def _handle_azimuth(world_cup: np.ndarray, handle: np.ndarray) -> float:
    direction = handle.mean(0) - world_cup.mean(0)
    return float(np.degrees(np.arctan2(direction[1], direction[0])))


def test_training_finds_the_cup_handle_relation_and_labels_the_joint(mug_model):
    assert mug_model.adjacency == (("cup", "handle"),)
    near_cup = mug_model.labels["handle"]["cup"].astype(bool)
    # the handle's points near the cup are its two ends, at the wall
    handle = mug_model.parts["handle"].points
    assert 0.05 < near_cup.mean() < 0.4
    assert handle[near_cup, 0].mean() < handle[~near_cup, 0].mean()
    assert set(mug_model.labels["cup"]) == {"handle", "height"}


@pytest.mark.parametrize(("seed", "away", "elevation"), [(21, 140, 20), (22, 150, 40),
                                                         (22, 170, 40)])
def test_a_mug_seen_from_away_from_its_handle_gets_the_handle_on_the_correct_side(
        mug_model, seed, away, elevation):
    mug = get_family("mug").sample("wide", np.random.default_rng(seed))
    yaw = 70.0
    # the camera looks at the cup from `away` degrees off the handle's side: the handle is
    # almost hidden behind the cup (a few dozen points out of 2000)
    world, clouds = _view(mug, yaw, yaw + away, elevation, seed=1)
    assert 10 <= len(clouds["handle"]) <= 60
    truth = world.sample_part_points(3000, np.random.default_rng(0))
    true_azimuth = _handle_azimuth(truth["cup"], truth["handle"])
    fit = fit_object(mug_model, clouds, variant="labels", rng=0)
    points = fit.part_points(mug_model)
    error = abs((_handle_azimuth(truth["cup"], points["handle"]) - true_azimuth + 180) % 360 - 180)
    assert error < 20.0  # right side; the whole-object model flips most of these (70-175 deg)


def test_labels_on_the_canonical_agree_with_labels_on_an_observation_of_it(mug_model):
    mugs = get_family("mug").sample_many("train", 5, seed=0)
    canonical = mugs[mug_model.parts["handle"].metadata["canonical_index"]]
    agreement = []
    for azimuth in (0.0, 60.0, 300.0):
        _, clouds = _view(canonical, 0.0, azimuth, 30.0, seed=2)
        world_to_object = make_pose(translation=[-0.4, 0.2, 0.0])
        local = {n: c @ np.eye(3) + world_to_object[:3, 3] for n, c in clouds.items()}
        observed = part_labellings(local, "handle", ["cup"])["cup"]  # as fit_object does
        model_points = mug_model.parts["handle"].points
        nearest = np.argmin(np.linalg.norm(local["handle"][:, None] - model_points[None], axis=2),
                            axis=1)
        agreement.append((observed == mug_model.labels["handle"]["cup"][nearest]).mean())
    assert np.mean(agreement) >= 0.95, agreement


def test_a_category_without_relations_fits_exactly_as_a_single_part():
    bowls = get_family("bowl").sample_many("train", 4, seed=0)
    model = train_category(bowls, np.random.default_rng(0), **TRAIN)
    assert model.adjacency == () and model.labels == {"bowl": {}}
    cloud = get_family("bowl").sample("wide", np.random.default_rng(5)).sample_points(
        800, np.random.default_rng(6))["bowl"]
    together = fit_object(model, {"bowl": cloud}, variant="labels", rng=3).fits["bowl"]
    alone = fit_shape(model.parts["bowl"], cloud, rng=np.random.default_rng(3))
    assert np.array_equal(together.pose, alone.pose)
    assert np.array_equal(together.latent, alone.latent)


def test_an_observation_without_its_handle_fits_the_cup_and_reports_the_handle_missing(
        mug_model):
    mug = get_family("mug").sample("train", np.random.default_rng(8))
    clouds = mug.sample_points(1500, np.random.default_rng(9))
    fit = fit_object(mug_model, {"cup": clouds["cup"], "handle": clouds["handle"][:3]})
    assert fit.missing == ("handle",) and set(fit.fits) == {"cup"}
    assert fit.fits["cup"].chamfer_m < 0.004
    with pytest.raises(ValueError, match="no part"):
        fit_object(mug_model, {"cup": None})
    with pytest.raises(ValueError, match="has no part"):
        fit_object(mug_model, {"spout": clouds["cup"]})


def test_whole_and_parts_variants_reconstruct_every_part(mug_model):
    mug = get_family("mug").sample("train", np.random.default_rng(12))
    clouds = mug.sample_points(1500, np.random.default_rng(13))
    for variant in ("whole", "parts", "labels"):
        points = fit_object(mug_model, clouds, variant=variant, rng=0).part_points(mug_model)
        assert set(points) == {"cup", "handle"}
        for name, cloud in clouds.items():
            assert nearest_distances(cloud, points[name]).mean() < 0.006, (variant, name)


@pytest.mark.parametrize("seed", [47, 48])
def test_the_camera_position_does_not_make_a_handle_fit_worse(mug_model, seed):
    # both views made the handle's fit worse with the camera's position than without it
    # (1.61 -> 1.73 mm, 1.75 -> 1.84 mm) while the model could match observed points to its
    # surfaces that face away from the camera
    rng = np.random.default_rng(seed)
    mug = get_family("mug").sample("train", rng)
    pose = make_pose(Rotation.from_euler("z", rng.uniform(0, 360), degrees=True), [0.4, -0.2, 0])
    world = mug.transformed(pose)
    camera = orbit_camera(pose[:3, 3] + [0, 0, 0.05], 0.5, rng.uniform(0, 360), 25, width=1280,
                          height=960)
    seen = observe({n: p.mesh for n, p in world.parts.items()}, camera, rng, max_points=1000)
    errors = []
    for views in (np.zeros((0, 3)), seen.viewpoints):
        fit = fit_object(mug_model, Observation(seen.clouds, views), variant="labels", rng=0)
        errors.append(surface_chamfer(fit.fits["handle"].mesh(mug_model.parts["handle"]),
                                      world.parts["handle"].mesh, np.random.default_rng(0)))
    assert errors[1] <= errors[0], errors


def test_tilted_mugs_get_their_handles_the_right_way_up_from_the_cup(mug_model):
    # a handle's C looks alike top for bottom. Of these 12 views in random rotations, 9 show
    # the handle; fitted on its own (variant "parts") 7 of those 9 handles came out turned by
    # 140-180 degrees, fitted upright in the cup's frame 2 (one where the cup itself was fitted
    # upside down, one with 45 handle points)
    errors = []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        mug = get_family("mug").sample("train", rng)
        pose = make_pose(Rotation.random(random_state=rng), [0.4, -0.2, 0.2])
        world = mug.transformed(pose)
        camera = orbit_camera(pose[:3, 3], 0.5, rng.uniform(0, 360), 25, width=1280, height=960)
        seen = observe({n: p.mesh for n, p in world.parts.items()}, camera, rng, max_points=1000)
        if len(seen.clouds.get("handle", ())) < 10:
            continue  # hidden behind the cup
        handle = fit_object(mug_model, seen, mode="any", variant="labels", rng=0).fits["handle"]
        errors.append(np.degrees(rotation_angle(handle.pose[:3, :3], pose[:3, :3])))
    assert len(errors) == 9 and sum(e < 20.0 for e in errors) >= 7, np.round(errors, 1)


@pytest.fixture(scope="module")
def rack_model(trainer) -> CategoryModel:
    return trainer(get_family("rack").sample_many("train", 5, 0), np.random.default_rng(0),
                   **TRAIN)


def test_only_slender_parts_stretch(mug_model, rack_model):
    # a peg's length varies more than 5 pegs warp; a handle's or a trunk's is warped well
    assert slender(rack_model.parts["branch"]) and not slender(rack_model.parts["trunk"])
    assert not any(slender(part) for part in mug_model.parts.values())


def test_a_peg_steeper_than_any_in_training_is_fitted_at_its_tilt(mug_model, rack_model):
    assert mug_model.tilting == ()  # a handle's axis does not vary between mugs
    racks, model = get_family("rack"), rack_model
    assert model.tilting == ("branch",)  # pegs 25-35 degrees steep in training
    errors = []
    for seed in range(3):
        steep = racks.sample("narrow", np.random.default_rng(seed))  # 50-65 degrees
        clouds = steep.sample_part_points(1500, np.random.default_rng(seed))
        fit = fit_object(model, clouds, mode="upright", rng=seed)
        axis = steep.frames["peg_tip"][:3, 3] - steep.frames["peg_base"][:3, 3]
        points = fit.fits["branch"].points(model.parts["branch"])
        main = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2][0]
        errors.append(np.degrees(np.arccos(abs(main @ axis) / np.linalg.norm(axis))))
    # measured 0.2-4.0 degrees; fitted upright (yaw only, no labels) the peg was 14-21 degrees off
    assert max(errors) < 6.0, errors


def test_category_model_round_trips_and_refuses_to_overwrite(mug_model, tmp_path):
    mug_model.save(tmp_path / "mug")
    loaded = CategoryModel.load(tmp_path / "mug")
    assert loaded.adjacency == mug_model.adjacency and loaded.part_names == mug_model.part_names
    for part, keyed in mug_model.labels.items():
        for key, labels in keyed.items():
            assert np.array_equal(loaded.labels[part][key], labels)
    assert np.array_equal(loaded.whole_parts, mug_model.whole_parts)
    with pytest.raises(FileExistsError):
        mug_model.save(tmp_path / "mug")
    (tmp_path / "mug" / "category.json").write_text('{"format": "partwarp.category", '
                                                     '"version": 99}')
    with pytest.raises(ValueError, match="newer"):
        CategoryModel.load(tmp_path / "mug")


def test_label_rules_and_adjacency():
    rng = np.random.default_rng(0)
    rack = get_family("rack").sample("train", rng)
    clouds = rack.sample_part_points(2000, rng)
    assert find_adjacency(clouds) == (("trunk", "branch"),)
    apart = {"a": clouds["trunk"], "b": clouds["branch"] + [1.0, 0.0, 0.0]}
    assert find_adjacency(apart) == ()
    for rule in (LabelRule(), LabelRule("reference", 0.6)):
        near = near_labels(clouds["branch"], clouds["trunk"], rule).astype(bool)
        # the branch's points near the trunk are at its root
        root = rack.frames["peg_base"][:3, 3]
        assert (np.linalg.norm(clouds["branch"][near] - root, axis=1).mean()
                < np.linalg.norm(clouds["branch"][~near] - root, axis=1).mean())
    with pytest.raises(ValueError, match="label rule"):
        LabelRule("closest")


def test_a_degenerate_part_cloud_is_refused_by_name_before_any_part_is_fitted(mug_model,
                                                                            monkeypatch):
    clouds = get_family("mug").sample("train", np.random.default_rng(4)).sample_points(
        600, np.random.default_rng(5))
    monkeypatch.setattr("partwarp.object_fit.fit_shape", None)  # no part may be fitted first
    with pytest.raises(ValueError, match="the mug's handle cloud is degenerate"):
        fit_object(mug_model, {**clouds, "handle": np.tile(clouds["handle"][:1], (50, 1))})
    with pytest.raises(ValueError, match="the mug's cup cloud spans .* millimetres"):
        fit_object(mug_model, {**clouds, "cup": clouds["cup"] * 1000.0})
