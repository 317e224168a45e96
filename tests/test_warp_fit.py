"""Fitting a shape model to clouds: recovers what it generated, beats the mean shape, is seeded."""

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from partwarp.geometry import (
    chamfer,
    check_cloud,
    make_pose,
    rotation_angle,
    skew,
    transform_points,
)
from partwarp.objects import FAMILIES, get_family
from partwarp.objects.rack import RackParams, build_rack
from partwarp.observation import Camera, fuse, orbit_camera
from partwarp.observe import observe
from partwarp.warp import FitOptions, fit_shape, train_shape_model
from partwarp.warp.coarse import NearestGrid, coarse_align, plane_step, start_poses
from partwarp.warp.evaluate import surface_chamfer
from partwarp.warp.refine import seen_from


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    objects = [get_family("mug").sample("train", rng) for _ in range(8)]
    model = train_shape_model([o.mesh() for o in objects[:5]], rng, n_points=800, cpd_points=150)
    return model, objects[5:]


def _pose(rng, upright: bool) -> np.ndarray:
    rot = (Rotation.from_rotvec([0.0, 0.0, rng.uniform(-np.pi, np.pi)]) if upright
           else Rotation.random(random_state=rng))
    return make_pose(rot, rng.uniform(-0.3, 0.3, size=3))


@pytest.mark.parametrize("mode", ["upright", "any"])
def test_a_cloud_generated_by_the_model_is_fitted_back(data, mode):
    model, _ = data
    rng = np.random.default_rng(1)
    latent = model.sample_latents(1, rng)[0]
    pose = _pose(rng, mode == "upright")
    cloud = transform_points(pose, model.generate_points(latent))
    fit = fit_shape(model, cloud, mode=mode, rng=0)
    assert np.linalg.norm(fit.pose[:3, 3] - pose[:3, 3]) < 2e-3
    assert np.degrees(rotation_angle(fit.pose[:3, :3], pose[:3, :3])) < 2.0
    assert chamfer(fit.points(model), cloud) < 5e-4


def test_on_held_out_shapes_the_latent_beats_the_mean_shape(data):
    model, objects = data
    rng = np.random.default_rng(2)
    frozen = FitOptions(prior_weight=1e6, fit_scale=False)  # latent pinned to the mean
    for obj in objects:
        truth = transform_points(_pose(rng, True), obj.sample_points(1500, rng)["cup"])
        full = fit_shape(model, truth, mode="upright", rng=0)
        mean_only = fit_shape(model, truth, mode="upright", rng=0, options=frozen)
        assert full.chamfer_m < mean_only.chamfer_m


def test_same_seed_same_fit_and_stray_points_are_tolerated(data):
    model, objects = data
    rng = np.random.default_rng(3)
    cloud = objects[0].mesh().sample(800, seed=4)
    strays = rng.uniform(-0.3, 0.3, size=(20, 3))
    noisy = np.concatenate([cloud, strays])
    a, b = (fit_shape(model, noisy, mode="upright", rng=7) for _ in range(2))
    np.testing.assert_array_equal(a.latent, b.latent)
    np.testing.assert_array_equal(a.pose, b.pose)
    clean = fit_shape(model, cloud, mode="upright", rng=7)
    assert np.linalg.norm(a.pose[:3, 3] - clean.pose[:3, 3]) < 3e-3


def test_label_groups_restrict_matches(data):
    model, objects = data
    cloud = objects[0].mesh().sample(600, seed=5)
    obs_labels = [(cloud[:, 2] > 0.05).astype(int)]
    mod_labels = [(model.generate_points()[:, 2] > 0.05).astype(int)]
    fit = fit_shape(model, cloud, mode="upright", rng=0, observed_labels=obs_labels,
                    model_labels=mod_labels)
    # consistent labels cost little accuracy (the model's 800 points are ~3 mm apart)
    assert fit.chamfer_m < 1.5 * fit_shape(model, cloud, mode="upright", rng=0).chamfer_m
    with pytest.raises(ValueError, match="label 2 has observed but no model points"):
        fit_shape(model, cloud, mode="upright", observed_labels=[obs_labels[0] * 2],
                  model_labels=mod_labels)


def _cups_and_model(n_points: int):
    """8 train cups and a shape model of the first 5 (the other 3 are new to it)."""
    cups = [o.parts["cup"].mesh for o in get_family("mug").sample_many("train", 8, seed=10)]
    return cups, train_shape_model(cups[:5], np.random.default_rng(0), n_points=n_points)


def test_a_train_cup_seen_from_one_side_is_reconstructed_within_2_5_mm():
    cups, model = _cups_and_model(3000)
    rng = np.random.default_rng(1)
    errors = []
    for cup in cups[5:]:
        pose = make_pose(Rotation.from_rotvec([0.0, 0.0, rng.uniform(-np.pi, np.pi)]),
                         [0.45, 0.0, 0.0])
        truth = cup.copy().apply_transform(pose)
        cam = orbit_camera(pose[:3, 3] + [0, 0, 0.05], 0.5, rng.uniform(0, 360), 25.0,
                           width=1280, height=960)  # the benchmark's camera
        seen = observe({"cup": truth}, cam, rng)
        fit = fit_shape(model, seen.clouds["cup"], rng=0, viewpoints=seen.viewpoints)
        errors.append(surface_chamfer(fit.mesh(model), truth, rng))
    # measured 0.8-1.9 mm (from the complete noise-free cloud: 0.5-0.9 mm)
    assert max(errors) < 2.5e-3, errors


def test_free_tilt_fits_a_peg_steeper_than_any_in_training():
    racks = get_family("rack")
    train = [r.parts["branch"].mesh for r in racks.sample_many("train", 5, 0)]  # 25-35 degrees
    model = train_shape_model(train, np.random.default_rng(0), n_points=800, cpd_points=150)
    steep = racks.sample("narrow", np.random.default_rng(1))  # 50-65 degrees
    cloud = steep.parts["branch"].mesh.sample(1000, seed=0)
    held, tilted = (fit_shape(model, cloud, mode="upright", rng=0,
                              options=FitOptions(free_tilt=free)) for free in (False, True))
    true_axis = steep.frames["peg_tip"][:3, 3] - steep.frames["peg_base"][:3, 3]
    errors = [np.degrees(np.arccos(abs(_peg_axis(f.points(model)) @ true_axis)
                                   / np.linalg.norm(true_axis))) for f in (held, tilted)]
    assert errors[1] < 3.0 and errors[1] < errors[0] / 2, errors
    assert tilted.chamfer_m < held.chamfer_m


def test_a_peg_far_steeper_than_in_training_is_tilted_to_its_cloud_axis():
    # from the upright start alone the refinement stopped up to 8.7 degrees short (measured
    # 0.1-0.2 degrees with the start turned onto the cloud's axis)
    racks = get_family("rack")
    train = [r.parts["branch"].mesh for r in racks.sample_many("train", 5, 0)]  # 25-35 degrees
    model = train_shape_model(train, np.random.default_rng(0), n_points=800, cpd_points=150)
    errors = []
    for steep in racks.sample_many("narrow", 6, 2):  # 50-65 degrees
        cloud = steep.parts["branch"].mesh.sample(1000, seed=0)
        fit = fit_shape(model, cloud, mode="upright", rng=0, options=FitOptions(free_tilt=True))
        true_axis = steep.frames["peg_tip"][:3, 3] - steep.frames["peg_base"][:3, 3]
        errors.append(np.degrees(np.arccos(abs(_peg_axis(fit.points(model)) @ true_axis)
                                           / np.linalg.norm(true_axis))))
    assert max(errors) < 2.0, errors


def test_stretch_fits_a_spout_twice_as_long_as_any_in_training():
    # teapot spouts are 8-10 cm, a watering can's 18-22 cm with the same bore: a scale would
    # fatten it, the warps of 5 teapot spouts cannot lengthen it
    train = [t.parts["spout"].mesh for t in get_family("teapot").sample_many("train", 5, 0)]
    model = train_shape_model(train, np.random.default_rng(0), n_points=800, cpd_points=150)
    can = get_family("watering_can").sample("train", np.random.default_rng(1))
    cloud = can.parts["spout"].mesh.sample(1000, seed=0)
    tip, base = can.frames["spout_tip"][:3, 3], can.frames["spout_base"][:3, 3]
    axis = (tip - base) / np.linalg.norm(tip - base)
    fits = [fit_shape(model, cloud, rng=0, options=FitOptions(free_tilt=True, stretch_std=std))
            for std in (None, 0.3)]
    errors = [np.linalg.norm(max(f.points(model), key=lambda p: p @ axis) - tip) for f in fits]
    # measured 21.5 mm held to the model's length, 3.7 mm stretched 1.9 times
    assert errors[1] < 0.008 and errors[1] < errors[0] / 2, errors
    assert fits[0].stretch == 1.0 and 1.6 < fits[1].stretch < 2.6, fits[1].stretch
    assert fits[1].chamfer_m < fits[0].chamfer_m
    local = model.generate_points(fits[1].latent)
    assert np.allclose(fits[1].to_model(fits[1].to_world(local)), local)
    # a teapot's spout, which the warps explain: the stretched fit, no clearly better, is not
    # kept (its stretch would be noise), and the rigid fit is the one without the option
    teapot = get_family("teapot").sample("train", np.random.default_rng(7)).parts["spout"]
    cloud = teapot.mesh.sample(1000, seed=0)
    rigid, kept = (fit_shape(model, cloud, rng=0, options=FitOptions(free_tilt=True,
                                                                      stretch_std=std))
                   for std in (None, 0.3))
    assert kept.stretch == 1.0 and np.array_equal(kept.latent, rigid.latent)


def test_free_space_pulls_back_a_peg_reconstructed_past_its_tip():
    # training pegs are 9-10.6 cm; the observed one is 6 cm. The one-sided Chamfer leaves the
    # model's longer peg unpunished beyond the tip; the cameras saw free space there
    racks = get_family("rack")
    train = [r.parts["branch"].mesh for r in racks.sample_many("train", 5, 0)]
    model = train_shape_model(train, np.random.default_rng(0), n_points=800, cpd_points=150)
    rack = build_rack(RackParams(peg_length=0.06, peg_azimuth=30.0)).transformed(
        make_pose(Rotation.from_rotvec([0.0, 0.0, 0.3]), [0.45, 0.0, 0.0]))
    cameras = [orbit_camera(rack.mesh().bounds.mean(axis=0), 0.9, yaw, 25.0)
               for yaw in (20.0, 160.0, 210.0, 330.0)]  # the benchmark's layout
    rng = np.random.default_rng(0)
    meshes = {n: p.mesh for n, p in rack.parts.items()}
    seen = fuse([observe(meshes, c, rng) for c in cameras])
    base, tip = rack.frames["peg_base"][:3, 3], rack.frames["peg_tip"][:3, 3]
    axis = (tip - base) / np.linalg.norm(tip - base)
    # the general visible weight and trim drop just the surface past the tip of a slender part
    general = {"slender_visible_weight": 1.0, "slender_visible_trim": 0.05}
    overshoot = []
    for views, extra in ((None, {}), (seen.viewpoints, general), (seen.viewpoints, {})):
        fit = fit_shape(model, seen.clouds["branch"], rng=0, viewpoints=views,
                        options=FitOptions(free_tilt=True, **extra))
        overshoot.append(((fit.points(model) - base) @ axis).max() - np.linalg.norm(tip - base))
    # measured 31 mm without the cameras, 19 mm with them, 11 mm weighted for a slender part
    assert overshoot[1] < overshoot[0] - 0.008, overshoot
    assert overshoot[2] < overshoot[1] - 0.005, overshoot


def _peg_axis(points: np.ndarray) -> np.ndarray:
    """Unit main axis of a peg's points."""
    return np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2][0]


def test_bad_clouds(data):
    model, _ = data
    with pytest.raises(ValueError, match="has 0 points"):
        fit_shape(model, np.zeros((0, 3)))
    with pytest.raises(ValueError, match="has 5 points, at least 10"):
        fit_shape(model, np.zeros((5, 3)))
    bad = np.ones((50, 3))
    bad[0, 0] = np.inf
    with pytest.raises(ValueError, match="NaN or inf"):
        fit_shape(model, bad)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        fit_shape(model, np.zeros((50, 2)))
    with pytest.raises(ValueError, match="mode must be"):
        fit_shape(model, np.ones((50, 3)), mode="sideways")
    rng = np.random.default_rng(0)
    from_points = train_shape_model([rng.normal(size=(60, 3)) * 0.05 for _ in range(2)], rng)
    with pytest.raises(ValueError, match="viewpoints needs outward normals"):
        fit_shape(from_points, rng.normal(size=(50, 3)) * 0.05, viewpoints=[(1.0, 0.0, 0.0)])


def test_identical_points_and_a_cloud_in_millimetres_are_refused(data):
    model, objects = data
    cloud = objects[0].sample_points(500, np.random.default_rng(0))["cup"]
    # once a perfect fit (chamfer 0.00 mm, cost 0.000) and a 20 m chamfer (confidence 0.00)
    with pytest.raises(ValueError, match="degenerate: 500 points, 1 distinct"):
        fit_shape(model, np.tile(cloud[:1], (500, 1)))
    with pytest.raises(ValueError, match="looks like millimetres; scale it to metres"):
        fit_shape(model, cloud * 1000.0)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_no_object_in_metres_is_refused_by_the_cloud_checks(family):
    """The thresholds leave every built-in object alone, its parts and the whole."""
    rng = np.random.default_rng(0)
    for obj in get_family(family).sample_many("wide", 5, seed=0):
        clouds = obj.sample_points(300, rng)
        for name, cloud in {**clouds, "whole": np.concatenate(list(clouds.values()))}.items():
            check_cloud(cloud, f"{family} {name}")


@pytest.mark.parametrize(("options", "message"), [
    ({"trim": 1.5}, r"trim is a fraction .* got 1\.5"),  # once a "perfect" fit, cost 0.0
    ({"n_refine": 0}, "n_refine must be an integer >= 1"),  # once "min() arg is an empty"
    ({"max_iterations": -3}, "max_iterations must be an integer >= 1"),  # once a TypeError
    ({"n_starts": 0}, "n_starts must be None or an integer >= 1"),
    ({"noise": 0.0}, "noise must be positive"),
    ({"prune_iterations": 40}, "exceeds max_iterations"),
    ({"slender_visible_trim": 1.0}, r"slender_visible_trim is a fraction"),
    ({"slender_visible_weight": -1.0}, "slender_visible_weight must be >= 0"),
    ({"facing_margin": -2.0}, r"facing_margin is a cosine in \(-1, 1\] or None"),
    ({"coarse_keep": 0}, "coarse_keep must be an integer >= 1"),
    ({"coarse_prune_iterations": -1}, "coarse_prune_iterations must be an integer >= 0"),
])
def test_bad_fit_options_are_refused_when_made(options, message):
    with pytest.raises(ValueError, match=message):
        FitOptions(**options)


def test_a_scale_per_axis_fits_a_stretched_shape_that_one_scale_cannot(data):
    model, _ = data
    stretch = np.array([1.15, 1.0, 0.9])
    pose = _pose(np.random.default_rng(6), True)
    cloud = transform_points(pose, stretch * model.generate_points(None))
    pinned = {"prior_weight": 1e6, "scale_std": 1e3}  # the mean shape: only scale stretches it
    per_axis = fit_shape(model, cloud, rng=0, options=FitOptions(axis_scale=True, **pinned))
    one = fit_shape(model, cloud, rng=0, options=FitOptions(**pinned))
    np.testing.assert_allclose(per_axis.scale, stretch, atol=0.01)
    assert per_axis.chamfer_m < 0.5 * one.chamfer_m


def test_a_cup_in_any_pose_seen_from_above_is_not_fitted_upside_down():
    # looking into a cup, its inner wall can be matched to the outside of an upside-down
    # cup's far wall; the camera sees only surface facing it, which the right way up does
    cups, model = _cups_and_model(1500)
    rng = np.random.default_rng(5)
    errors = []
    for cup in cups[5:]:
        pose = make_pose(Rotation.random(random_state=rng), [0.45, 0.0, 0.2])
        up = pose[:3, 2]
        side = np.cross(up, rng.normal(size=3))
        direction = up + side / np.linalg.norm(side)  # 45 degrees off the cup's axis
        centre = pose[:3, 3] + 0.05 * up
        cam = Camera.look_at(centre + 0.5 * direction / np.linalg.norm(direction), centre,
                             width=1280, height=960)
        seen = observe({"cup": cup.copy().apply_transform(pose)}, cam, rng)
        fit = fit_shape(model, seen.clouds["cup"], mode="any", rng=0,
                        viewpoints=seen.viewpoints)
        errors.append(np.degrees(np.arccos(np.clip(fit.pose[:3, 2] @ up, -1.0, 1.0))))
    assert max(errors) < 20.0, errors


def test_any_pose_starts_turn_a_tilted_mug_30_degrees_towards_its_pose():
    # 30 degrees is about the icosahedral starts' largest gap. In its 8 steps point-to-point ICP
    # slid along the cup's walls and ended 12-25 degrees off on these tilts; the point-to-plane
    # steps end 0-8.4 degrees off, where the refinement takes over
    mug = get_family("mug").sample("train", np.random.default_rng(3)).mesh()
    points, faces = trimesh.sample.sample_surface(mug, 3000, seed=0)
    normals = mug.face_normals[faces]
    rng = np.random.default_rng(4)
    for _ in range(4):
        azimuth = rng.uniform(0, 2 * np.pi)
        axis = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])  # a tilt
        turn = Rotation.from_rotvec(np.radians(30.0) * axis).as_matrix()
        seen = points[points[:, 0] > -0.01] @ turn.T + [0.4, 0.0, 0.2]  # one side of the mug
        x = seen[rng.permutation(len(seen))[:150]]
        R, _, _ = coarse_align(points, normals, x, [(np.arange(150), np.arange(len(points)))],
                               np.eye(3)[None], x.mean(0, keepdims=True) - points.mean(0),
                               "any", FitOptions())
        assert np.degrees(rotation_angle(R[0], turn)) < 10.0


def test_model_points_behind_another_part_are_not_asked_to_be_seen():
    # a square facing a camera at the origin, 0.5 m away; a wall of other observed points at
    # 0.3 m hides its left half: only the right half was seen (free space or not)
    g = np.linspace(-0.05, 0.05, 21)
    square = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    points = np.column_stack([square, np.full(len(square), 0.5)])
    normals = np.tile([0.0, 0.0, -1.0], (len(points), 1))
    wall = 0.6 * points[points[:, 0] < -0.01]  # on the same rays, nearer the camera
    camera = np.zeros(3)
    spacing = 0.005
    everything = seen_from(points, normals, camera, spacing)
    hidden_left = seen_from(points, normals, camera, spacing, wall)
    behind = seen_from(points, normals, camera, spacing, 2.5 * wall)
    assert len(everything) > 0.2 * len(points)
    assert set(behind) == set(everything)  # points behind the square hide nothing
    assert set(hidden_left) < set(everything)
    assert (points[hidden_left, 0] > -0.02).all()
    assert (points[hidden_left, 0] > 0.01).sum() == (points[everything, 0] > 0.01).sum()


def test_the_batched_coarse_step_is_the_gauss_newton_step_of_its_residual_rows():
    # plane_step sums the point-to-point rows in closed form; here they are written out
    rng = np.random.default_rng(3)
    S, m, weight = 4, 30, 0.1
    y, x = rng.normal(size=(S, m, 3)), rng.normal(size=(S, m, 3))
    n0 = rng.normal(size=(S, m, 3))
    n0 /= np.linalg.norm(n0, axis=2, keepdims=True)
    w = rng.uniform(0.5, 1.5, m)
    w /= w.sum()
    R, t = Rotation.random(S, random_state=rng).as_matrix(), rng.normal(size=(S, 3))
    R_new, t_new = plane_step(y, n0, x, w, R, t, weight)
    for s in range(S):
        p, n = y[s] @ R[s].T + t[s], n0[s] @ R[s].T
        centre = w @ x[s]
        q, r = p - centre, p - x[s]
        J = np.concatenate([np.concatenate([np.cross(q, n), n], 1)[:, None],
                            np.sqrt(weight) * np.concatenate(
                                [-skew(q), np.broadcast_to(np.eye(3), (m, 3, 3))], 2)], 1)
        res = np.concatenate([(n * r).sum(1)[:, None], np.sqrt(weight) * r], 1)
        H = np.einsum("m,mik,mil->kl", w, J, J) + 1e-9 * np.eye(6)
        step = -np.linalg.solve(H, np.einsum("m,mik,mi->k", w, J, res))
        turn = Rotation.from_rotvec(step[:3]).as_matrix()
        assert np.allclose(R_new[s], turn @ R[s], atol=1e-10)
        assert np.allclose(t_new[s], turn @ (t[s] - centre) + centre + step[3:], atol=1e-10)


def test_the_coarse_grid_finds_the_nearest_model_point_of_queries_near_the_surface():
    mug = get_family("mug").sample("train", np.random.default_rng(5)).mesh()
    points = trimesh.sample.sample_surface(mug, 5000, seed=0)[0]
    rng = np.random.default_rng(6)
    near = points[rng.integers(0, len(points), 3000)] + rng.normal(0, 0.003, (3000, 3))
    far = rng.uniform(points.min(0) - 0.1, points.max(0) + 0.1, (1000, 3))  # outside the box
    exact_d, exact_j = cKDTree(points).query(np.concatenate([near, far]))
    d, j = NearestGrid(points).query(np.concatenate([near, far]))
    assert np.allclose(d, np.linalg.norm(points[j] - np.concatenate([near, far]), axis=1))
    assert (d >= exact_d - 1e-6).all()  # a real point: never nearer than the nearest
    assert np.mean(j[:3000] == exact_j[:3000]) > 0.9
    assert np.mean(d[:3000] - exact_d[:3000]) < 1e-4  # 0.1 mm
    assert np.median(d[3000:] / exact_d[3000:]) < 1.2  # far queries: a point about as near


def test_any_pose_starts_put_the_shape_on_and_beside_a_one_sided_cloud():
    shape = np.random.default_rng(0).normal(size=(500, 3)) * 0.03
    side = np.random.default_rng(1).uniform(-0.05, 0.05, (300, 3)) * [1.0, 1.0, 0.05]  # a slab
    R, t = start_poses("any", None, np.random.default_rng(2), shape, side)
    assert len(R) == len(t) == 3 * 60  # the icosahedral group, on the centroid and either side
    centres = np.einsum("sij,j->si", R, shape.mean(0)) + t
    offsets = centres - side.mean(0)
    assert np.allclose(offsets[:60], 0.0)
    assert np.allclose(offsets[60:, :2], 0.0, atol=1e-3)  # along the slab's thin axis, z
    assert np.allclose(np.abs(offsets[60:, 2]), 0.5 * np.sqrt((shape.var(0)).sum()), rtol=0.01)
    R, t = start_poses("upright", None, np.random.default_rng(2), shape, side)
    assert len(R) == 12 and np.allclose(np.einsum("sij,j->si", R, shape.mean(0)) + t,
                                        side.mean(0))


def test_the_coarse_stage_keeps_only_its_cheapest_starts_after_pruning():
    mug = get_family("mug").sample("train", np.random.default_rng(3)).mesh()
    points, faces = trimesh.sample.sample_surface(mug, 2000, seed=0)
    x = points[np.random.default_rng(4).permutation(len(points))[:150]] + [0.1, 0.0, 0.0]
    R0, t0 = start_poses("any", None, np.random.default_rng(5), points, x)
    groups = [(np.arange(150), np.arange(len(points)))]
    options = FitOptions(coarse_keep=10, coarse_prune_iterations=2)
    R, t, cost = coarse_align(points, mug.face_normals[faces], x, groups, R0, t0, "any", options)
    assert R.shape == (10, 3, 3) and t.shape == (10, 3) and cost.shape == (10,)
    assert np.sqrt(cost.min()) < 0.002  # the starts that went on include the right one
    wider = FitOptions(coarse_keep=10, coarse_prune_iterations=2, n_refine=15)
    assert len(coarse_align(points, mug.face_normals[faces], x, groups, R0, t0, "any",
                            wider)[0]) == 15  # never fewer than the refinement takes
