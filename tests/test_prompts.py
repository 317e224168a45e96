"""Parts by prompts: clicks on one simulated image label the parts of every fused point of a mug
and a rack; the prompts file round-trips, and bad prompts or files are refused by name."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from partwarp.conventions import OutputExistsError
from partwarp.perception.frames import Frame
from partwarp.perception.grow import RegionGrowing
from partwarp.perception.prompts import (
    Prompts,
    PromptsError,
    best_prompt_frame,
    carry_labels,
    check_prompts,
    click_prompts,
    label_by_prompts,
    load_prompts,
    object_region,
    part_masks,
    prompted_object,
    save_prompts,
)
from partwarp.perception.scene import fuse_frames, objects_on_table

PARTS = {"child": ("cup", "handle"), "parent": ("trunk", "branch")}
# R-NDF's 640 x 480: at the simulator's default 320 x 240 a rack's branch is 3 pixels thick and
# its junction with the trunk 1-2 pixels, too few for the geometry (benchmarks/results/
# perception.md has both)
RESOLUTION = (640, 480)
# measured here: over all points 0.99 (mug) and 0.999 (rack); per part 0.83 at worst (the
# mug's handle, whose lower end, where it meets the cup, goes to the cup), the others >= 0.998
MIN_ACCURACY, MIN_PART_ACCURACY = 0.98, 0.8


@pytest.fixture(scope="module")
def scene():
    pytest.importorskip("pybullet", reason="the simulator renders the scene: partwarp[sim]")
    from scipy.spatial.transform import Rotation

    from partwarp.geometry import make_pose
    from partwarp.objects import get_family
    from partwarp.sim.cameras import render_frame, rndf_cameras
    from partwarp.sim.world import TABLE_Z, World

    world = World()
    mug = get_family("mug").sample("train", np.random.default_rng(0))
    rack = get_family("rack").sample("train", np.random.default_rng(1))
    bodies = {"child": world.spawn(mug, make_pose(Rotation.from_rotvec([0, 0, 0.6]),
                                                  [0.45, 0.1, TABLE_Z]), fixed=True),
              "parent": world.spawn(rack, make_pose(Rotation.identity(), [0.5, -0.15, TABLE_Z]),
                                    fixed=True)}
    frames = [render_frame(world, c, bodies, f"cam{i}")
              for i, c in enumerate(rndf_cameras(RESOLUTION))]
    return frames, objects_on_table(fuse_frames(frames))


def point_truth(frames, obj) -> np.ndarray:
    return np.array([frames[f].truth.ravel()[p] for f, p in zip(obj.frame, obj.pixel,
                                                                 strict=True)])


@pytest.mark.parametrize("name", ["child", "parent"])
def test_clicks_on_one_image_label_every_point_of_the_object(scene, name):
    frames, objects = scene
    parts = PARTS[name]
    prompted = best_prompt_frame(frames, {name: parts})
    clicks = click_prompts(frames[prompted], name, parts, k=3, rng=0)
    obj = objects[prompted_object(objects, prompted, clicks, frames[prompted])]
    segmenter = RegionGrowing()
    masks = segmenter.segment(frames[prompted], clicks, object_region(frames, obj, prompted))
    stack = np.stack(list(masks.values()))
    assert stack.sum(axis=0).max() <= 1
    assert not stack[:, ~object_region(frames, obj, prompted)].any()
    labels = carry_labels(frames, obj, prompted, masks)
    assert (labels >= 0).all()  # the far side too
    truth, names = point_truth(frames, obj), frames[0].truth_names
    index = np.array([names.index(f"{name}/{part}") for part in parts])
    assert (index[labels] == truth).mean() >= MIN_ACCURACY
    for i, part in enumerate(parts):
        mine = truth == index[i]
        assert (labels[mine] == i).mean() >= MIN_PART_ACCURACY, part
    assert np.array_equal(label_by_prompts(frames, obj, clicks, prompted, segmenter), labels)


def test_automatic_clicks_lie_inside_their_part_apart_and_skip_a_part_not_seen(scene):
    frames, _ = scene
    frame = frames[0]
    clicks = click_prompts(frame, "child", ["cup", "handle", "lid"], k=4, rng=1)
    assert set(clicks) <= {"cup", "handle"} and "lid" not in clicks
    truth = part_masks(frame, "child", ["cup", "handle"])
    for part, pixels in clicks.items():
        assert pixels.shape[1] == 2 and truth[part][pixels[:, 1], pixels[:, 0]].all()
        assert len(np.unique(pixels, axis=0)) == len(pixels)
    assert best_prompt_frame(frames, {"child": ["cup", "handle"]}) in range(len(frames))


def test_prompts_round_trip_through_their_file(scene, tmp_path):
    frames, _ = scene
    prompts = Prompts("cam1", {"mug": {"cup": [[10, 20], [30, 40]], "handle": [[5, 6]]}})
    path = save_prompts(tmp_path / "p.json", prompts)
    back = load_prompts(path)
    assert back.frame == "cam1" and list(back.objects["mug"]) == ["cup", "handle"]
    assert np.array_equal(back.objects["mug"]["cup"], [[10, 20], [30, 40]])
    assert check_prompts(back, frames) == 1
    with pytest.raises(OutputExistsError):
        save_prompts(path, prompts)
    save_prompts(path, prompts, overwrite=True)


def test_a_prompt_outside_the_image_an_unknown_frame_or_no_pixel_is_refused(scene):
    frames, objects = scene
    w, h = frames[0].size
    with pytest.raises(ValueError, match=rf"mug/cup.*\(u={w}, v=3\).*{w}x{h}"):
        check_prompts(Prompts("cam0", {"mug": {"cup": [[w, 3]]}}), frames)
    with pytest.raises(ValueError, match="'cam9', which is not among"):
        check_prompts(Prompts("cam9", {"mug": {"cup": [[1, 1]]}}), frames)
    with pytest.raises(ValueError, match="mug/handle: no pixel"):
        check_prompts(Prompts("cam0", {"mug": {"cup": [[1, 1]], "handle": []}}), frames)
    with pytest.raises(ValueError, match=r"handle.*\(u=-1, v=0\)"):
        label_by_prompts(frames, objects[0], {"handle": np.array([[-1, 0]])}, 0,
                         RegionGrowing())
    with pytest.raises(ValueError, match="integer array"):
        Prompts("cam0", {"mug": {"cup": [[1.5, 2.0]]}})


@pytest.mark.parametrize(("text", "match"), [
    ('{"format": "partwarp.prompts", "version": 1, "frame": "cam0", "obj', "not readable JSON"),
    ('{"format": "partwarp.frames", "version": 1}', "not a partwarp.prompts file"),
    ('{"format": "partwarp.prompts", "version": 9, "frame": "c", "objects": {}}', "newer"),
    ('{"format": "partwarp.prompts", "version": 1, "frame": "c", "objects": []}', "'objects'"),
    (json.dumps({"format": "partwarp.prompts", "version": 1, "frame": "c",
                 "objects": {"mug": {"cup": [[1, 2, 3]]}}}), "mug/cup"),
])
def test_a_damaged_or_foreign_prompts_file_is_refused_naming_it(tmp_path, text, match):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(PromptsError, match=match) as caught:
        load_prompts(path)
    assert str(path) in str(caught.value)
    with pytest.raises(PromptsError, match="no such prompts file"):
        load_prompts(tmp_path / "none.json")


def test_the_sam_segmenter_without_its_extra_says_how_to_install_it(tmp_path, monkeypatch):
    from partwarp.perception.sam import SamSegmenter

    checkpoint = tmp_path / "sam_vit_b.pth"
    checkpoint.write_bytes(b"")
    monkeypatch.setitem(sys.modules, "segment_anything", None)
    with pytest.raises(ImportError, match=r"pip install 'partwarp\[sam\]'"):
        SamSegmenter(checkpoint)


def test_a_segmenter_sees_only_the_region_and_a_frame_without_truth_gives_no_clicks():
    h, w = 20, 30
    depth = np.ones((h, w))
    frame = Frame(np.full((h, w, 3), 128, np.uint8), depth,
                  np.array([[30.0, 0, w / 2], [0, 30.0, h / 2], [0, 0, 1]]), np.eye(4))
    region = np.zeros((h, w), dtype=bool)
    region[2:10, 2:12] = region[12:18, 20:28] = True  # two pieces, only the first prompted
    masks = RegionGrowing().segment(frame, {"a": np.array([[3, 3]]),
                                            "b": np.array([[10, 8]])}, region)
    union = masks["a"] | masks["b"]
    assert union[2:10, 2:12].all() and not union[~region].any()
    assert not union[12:18, 20:28].any()  # no seed reaches it
    with pytest.raises(ValueError, match="no truth labels"):
        click_prompts(frame, "mug", ["cup"])
