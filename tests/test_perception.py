"""Perception from RGB-D frames: the frames format, the table and the objects, parts by models."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from partwarp.geometry import make_pose
from partwarp.objects import get_family
from partwarp.perception import Frame, FramesError, load_frames, save_frames
from partwarp.perception.by_models import (
    EXPLAINED_M,
    SLIDES,
    TURN_STEP_DEG,
    _search,
    label_by_models,
    match_categories,
    place_small_parts,
)
from partwarp.perception.perceive import perceive, score, true_labels
from partwarp.perception.scene import find_table, fuse_frames, objects_on_table
from partwarp.sim.cameras import render_frame, rndf_cameras
from partwarp.sim.world import TABLE_Z, World

pytestmark = pytest.mark.xdist_group("perception")  # one worker renders the scene, once


@pytest.fixture(scope="module")
def frames() -> list[Frame]:
    """A train-range mug and rack on the table, as the benchmark's four cameras see them."""
    rng = np.random.default_rng(5)
    mug, rack = get_family("mug").sample("train", rng), get_family("rack").sample("train", rng)
    with World() as world:
        bodies = {"child": world.spawn(mug, make_pose(translation=[0.45, -0.25, TABLE_Z]), True),
                  "parent": world.spawn(rack, make_pose(translation=[0.45, 0.12, TABLE_Z]), True)}
        return [render_frame(world, camera, bodies, f"cam{i}")
                for i, camera in enumerate(rndf_cameras())]


@pytest.fixture(scope="module")
def models(trainer):
    rng = np.random.default_rng(0)
    return {c: trainer(get_family(c).sample_many("train", 5, seed=0), rng)
            for c in ("mug", "rack")}


def test_frames_round_trip_in_both_depth_formats(frames, tmp_path):
    for depth_format in ("png", "npy"):
        folder = save_frames(tmp_path / depth_format, frames, depth_format=depth_format)
        back = load_frames(folder)
        assert [f.name for f in back] == [f.name for f in frames]
        for a, b in zip(frames, back, strict=True):
            assert np.array_equal(a.color, b.color) and np.array_equal(a.truth, b.truth)
            assert np.abs(a.depth - b.depth).max() < 6e-4  # millimetre PNG: half a mm at most
            assert np.allclose(a.intrinsics, b.intrinsics)
            assert np.allclose(a.camera_to_world, b.camera_to_world)
    with pytest.raises(FileExistsError):
        save_frames(tmp_path / "png", frames)  # nothing saved is overwritten unasked


def test_a_pixel_unprojects_and_projects_back(frames):
    frame = frames[0]
    v, u = np.nonzero(frame.valid)
    points = frame.world_points()[v, u]
    pixels, z = frame.project(points)
    assert np.array_equal(pixels, np.column_stack([u, v]))
    assert np.allclose(z, frame.depth[v, u])


def test_bad_frames_are_refused_with_what_is_wrong(frames):
    f = frames[0]
    with pytest.raises(FramesError, match="depth is 320x239 pixels but colour is 320x240"):
        Frame(f.color, f.depth[:-1], f.intrinsics, f.camera_to_world)
    with pytest.raises(FramesError, match="all zero"):
        Frame(f.color, np.zeros_like(f.depth), f.intrinsics, f.camera_to_world)
    with pytest.raises(FramesError, match="NaN"):
        Frame(f.color, np.where(f.valid, np.nan, 0.0), f.intrinsics, f.camera_to_world)
    with pytest.raises(FramesError, match="metres"):
        Frame(f.color, f.depth * 1000, f.intrinsics, f.camera_to_world)
    scaled = f.camera_to_world.copy()
    scaled[:3, :3] *= 1.1
    with pytest.raises(FramesError, match="not a rigid transform"):
        Frame(f.color, f.depth, f.intrinsics, scaled)


def test_bad_frame_folders_are_refused_naming_the_file(frames, tmp_path):
    with pytest.raises(FramesError, match="no such frames folder"):
        load_frames(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FramesError, match="no camera folders"):
        load_frames(tmp_path / "empty")
    folder = save_frames(tmp_path / "frames", frames[:1])
    camera = folder / "cam0" / "camera.json"
    meta = json.loads(camera.read_text())
    camera.write_text(json.dumps({**meta, "width": 640}))
    with pytest.raises(FramesError, match="colour is 320x240 pixels but camera.json says 640x240"):
        load_frames(folder)
    camera.write_text(json.dumps({**meta, "camera_to_world": np.diag([2, 1, 1, 1]).tolist()}))
    with pytest.raises(FramesError, match="camera.json: camera_to_world is not a rigid"):
        load_frames(folder)
    camera.write_text(json.dumps(meta))
    (folder / "cam0" / "depth.png").write_bytes(b"not a png")
    with pytest.raises(FramesError, match="depth.png: not a readable PNG"):
        load_frames(folder)


def test_the_table_is_removed_and_each_object_is_one_cluster(frames):
    scene = fuse_frames(frames)
    table = find_table(scene.points)
    # within 2 mm: the renderer interpolates depth across the table's two big triangles
    assert abs(table.offset - TABLE_Z) < 2e-3 and table.normal[2] > 0.999
    found = objects_on_table(scene)
    assert len(found) == 2
    for obj in found:
        truth = true_labels(obj, frames)
        owner = truth[0].split("/")[0]
        assert np.mean([t.startswith(owner + "/") for t in truth]) == 1.0  # nothing else
        # and nearly all of that object (its lowest 3 mm went with the table)
        total = sum(np.isin(f.truth, [i for i, n in enumerate(f.truth_names)
                                      if n.startswith(owner + "/")]).sum() for f in frames)
        assert len(obj) > 0.95 * total


def test_no_table_without_a_horizontal_plane():
    rng = np.random.default_rng(0)
    wall = np.column_stack([np.zeros(500), rng.uniform(0, 1, (500, 2))])
    with pytest.raises(ValueError, match="no table found"):
        find_table(wall)


def test_the_models_name_the_objects_and_label_their_parts(frames, models):
    found = perceive(frames, {"child": models["mug"], "parent": models["rack"]})
    scored = score(found, frames)
    assert set(scored.accuracy) == {"child/cup", "child/handle", "parent/trunk",
                                    "parent/branch"}
    assert min(scored.accuracy.values()) > 0.95, scored.accuracy
    assert not scored.needs_reprompt
    assert set(found.observation("child").clouds) == {"cup", "handle"}
    assert len(found.observation("child").viewpoints) == 4


def test_a_box_names_the_object_inside_it(frames, models):
    # the mug stands at y = -0.25, the rack at 0.12: a box round the mug, the mug model
    box = np.array([[0.3, -0.4, TABLE_Z], [0.6, -0.1, TABLE_Z + 0.3]])
    found = perceive(frames, {"child": models["mug"]}, boxes={"child": box})
    truth = true_labels(found.objects["child"].points, frames)
    assert all(t.startswith("child/") for t in truth)
    with pytest.raises(ValueError, match="no object's points lie in the box of 'child'"):
        perceive(frames, {"child": models["mug"]}, boxes={"child": box + [0, 2, 0]})
    with pytest.raises(ValueError, match="need their category's model"):
        perceive(frames, {"child": models["mug"]}, boxes={"parent": box})


def test_refits_label_the_handle_better_than_the_whole_object_fit_alone(frames, models):
    mug = next(o for o in objects_on_table(fuse_frames(frames))
               if true_labels(o, frames)[0].startswith("child/"))
    handle = true_labels(mug, frames) == "child/handle"
    views = np.array([f.position for f in frames])
    shares = [np.mean(label_by_models(models["mug"], mug.points, views, rounds=r)[handle] == 1)
              for r in (0, 2)]
    assert shares[1] >= shares[0] and shares[1] > 0.95, shares


def test_a_small_part_is_moved_to_the_points_the_main_part_leaves():
    rng = np.random.default_rng(0)
    angle, height = rng.uniform(0, 2 * np.pi, 3000), rng.uniform(0, 0.1, 3000)
    cup = np.column_stack([0.04 * np.cos(angle), 0.04 * np.sin(angle), height])
    handle = rng.normal(0, 0.004, (200, 3)) + [0.055, 0.0, 0.05]
    up = np.array([0.0, 0.0, 1.0])
    # seen: the handle 100 degrees round the cup and 2 cm lower than the fit put it
    turn = np.array([[np.cos(1.745), -np.sin(1.745), 0], [np.sin(1.745), np.cos(1.745), 0],
                     [0, 0, 1]])
    seen = np.concatenate([cup, handle @ turn.T - [0, 0, 0.02]])
    placed = place_small_parts(cup, handle, up, seen)
    assert np.linalg.norm(placed.mean(0) - (handle @ turn.T - [0, 0, 0.02]).mean(0)) < 0.008
    # a small part already where the points are stays
    kept = place_small_parts(cup, handle, up, np.concatenate([cup, handle]))
    assert np.linalg.norm(kept.mean(0) - handle.mean(0)) < 1e-6


def test_the_placement_search_picks_the_cheapest_placement_of_the_moved_part():
    # scoring the points left against the part moved back must equal moving the part itself
    rng = np.random.default_rng(1)
    up, centre, slides = np.array([0.0, 0.6, 0.8]), np.array([0.01, -0.02, 0.03]), SLIDES * 0.1
    probe = rng.normal(0, 0.02, (60, 3)) + [0.03, 0.0, 0.0]
    # the points left: the part 75 degrees round and 3 slides up, with noise and strays
    true_turn = Rotation.from_rotvec(np.radians(75.0) * up).as_matrix()
    left = np.concatenate([probe @ true_turn.T + centre + slides[11] * up
                           + rng.normal(0, 0.002, probe.shape), rng.normal(0, 0.04, (20, 3))])
    cap, seen = np.full(len(left), 1.0), cKDTree(left)  # uncapped: a wrong turn costs
    turn, slide = _search(probe, left, cap, seen, centre, up, slides)
    costs = {}
    for angle in np.radians(np.arange(0.0, 360.0, TURN_STEP_DEG)):
        rot = Rotation.from_rotvec(angle * up).as_matrix()
        for shift in slides:
            moved = probe @ rot.T + centre + shift * up
            costs[angle, shift] = (np.minimum(cKDTree(moved).query(left)[0], cap).mean()
                                   + np.minimum(seen.query(moved)[0], EXPLAINED_M).mean())
    angle, shift = min(costs, key=costs.get)
    assert np.allclose(turn, Rotation.from_rotvec(angle * up).as_matrix())
    assert slide == pytest.approx(shift)
    assert np.allclose(turn, true_turn) and slide == pytest.approx(slides[11])


def test_a_model_that_fits_nothing_on_the_table_is_refused(models):
    blob = np.random.default_rng(0).uniform(-0.15, 0.15, (800, 3)) + [0.45, 0, TABLE_Z + 0.2]
    with pytest.raises(ValueError, match="the mug model fits nothing on the table"):
        match_categories([blob], {"mug": models["mug"]}, np.zeros((0, 3)))
    with pytest.raises(ValueError, match="2 objects .* but 1 were found"):
        match_categories([blob], models, np.zeros((0, 3)))
