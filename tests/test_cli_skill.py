"""``partwarp skill demo | learn | transfer`` as a robot user with saved clouds runs them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from partwarp.cli import main
from partwarp.clouds import save_cloud
from partwarp.fileformat import load_arrays
from partwarp.geometry import make_pose
from partwarp.objects import get_family
from partwarp.perception import save_frames
from partwarp.perception.prompts import Prompts, best_prompt_frame, click_prompts, save_prompts
from partwarp.sim.cameras import render_frame, rndf_cameras
from partwarp.sim.world import TABLE_Z, World
from partwarp.skill import Demonstration

pytestmark = pytest.mark.xdist_group("cli-skill")  # one worker sets the module's fixtures up


@pytest.fixture(scope="module")
def workspace(tmp_path_factory, trainer):
    root = tmp_path_factory.mktemp("skill_cli")
    rng = np.random.default_rng(0)
    for category in ("mug", "rack"):  # test_skill's models
        objects = get_family(category).sample_many("train", 5, seed=0)
        trainer(objects, rng, n_points=1000, cpd_points=200).save(root / "models" / category)
    assert main(["skill", "demo", "--task", "mug-on-rack", "--out", str(root / "demo.npz")]) == 0
    assert main(["skill", "learn", "--demo", str(root / "demo.npz"), "--models",
                 str(root / "models"), "--out", str(root / "skill.npz")]) == 0
    return root


def test_learn_then_transfer_from_saved_clouds(workspace, capsys):
    rng = np.random.default_rng(3)
    mug = get_family("mug").sample("train", rng).transformed(make_pose(translation=[0.4, -0.3, 0]))
    rack = get_family("rack").sample("train", rng).transformed(make_pose(translation=[0.4, 0.1, 0]))
    for name, cloud in mug.sample_points(1200, rng).items():
        save_cloud(workspace / f"mug_{name}.ply", cloud)
    np.savez(workspace / "rack.npz", **rack.sample_points(1200, rng))
    out = workspace / "placement.json"
    argv = ["skill", "transfer", str(workspace / "skill.npz"), "--child",
            f"cup={workspace / 'mug_cup.ply'}", f"handle={workspace / 'mug_handle.ply'}",
            "--parent", str(workspace / "rack.npz"), "--out", str(out)]
    assert main(argv) == 0
    record = json.loads(out.read_text())
    T = np.array(record["placement"])
    assert T.shape == (4, 4) and np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6)
    assert ["handle", "branch"] in record["relations"] and 0 < record["confidence"] <= 1
    # the placed handle opening sits on the peg: the skill did its job
    opening = T @ mug.frames["handle_opening"][:, 3]
    base, tip = rack.frames["peg_base"][:3, 3], rack.frames["peg_tip"][:3, 3]
    axis = (tip - base) / np.linalg.norm(tip - base)
    offset = opening[:3] - base
    assert np.linalg.norm(offset - (offset @ axis) * axis) < 0.02
    assert "placement" in capsys.readouterr().out
    assert main(argv) == 2  # the placement file exists: not overwritten without --force


def test_a_demonstration_seen_by_cameras_keeps_their_positions(workspace, tmp_path):
    out = tmp_path / "seen.npz"
    assert main(["skill", "demo", "--seen", "--out", str(out)]) == 0
    seen, complete = Demonstration.load(out), Demonstration.load(workspace / "demo.npz")
    assert seen.viewpoints.shape == (4, 3) and complete.viewpoints.shape == (0, 3)
    assert np.allclose(seen.transform, complete.transform)  # the same scene and placement

    def on_table(demo):  # share of the mug's points on its underside (it stands on the table)
        return np.mean(np.concatenate(list(demo.child.values()))[:, 2] < TABLE_Z + 0.001)

    assert on_table(seen) < 0.01 < on_table(complete)


def test_transfer_from_clouds_perceived_in_rgbd_frames(workspace, tmp_path, capsys):
    rng = np.random.default_rng(4)
    mug, rack = get_family("mug").sample("train", rng), get_family("rack").sample("train", rng)
    mug_pose = make_pose(translation=[0.45, -0.25, TABLE_Z])
    rack_pose = make_pose(translation=[0.45, 0.12, TABLE_Z])
    with World() as world:
        bodies = {"mug": world.spawn(mug, mug_pose, True),
                  "rack": world.spawn(rack, rack_pose, True)}
        save_frames(tmp_path / "frames", [render_frame(world, camera, bodies, f"cam{i}")
                                          for i, camera in enumerate(rndf_cameras())])
    assert main(["perceive", str(tmp_path / "frames"), "--category", "mug", "--category",
                 "rack", "--models", str(workspace / "models"), "--out",
                 str(tmp_path / "clouds")]) == 0
    assert "wrote" in capsys.readouterr().out
    out = tmp_path / "placement.json"
    assert main(["skill", "transfer", str(workspace / "skill.npz"), "--child",
                 str(tmp_path / "clouds" / "mug.npz"), "--parent",
                 str(tmp_path / "clouds" / "rack.npz"), "--cameras-from",
                 str(tmp_path / "frames"), "--out", str(out)]) == 0
    T = np.array(json.loads(out.read_text())["placement"])
    # the placed handle opening sits on the peg (objects at their poses in the world)
    opening = T @ mug_pose @ mug.frames["handle_opening"][:, 3]
    base, tip = ((rack_pose @ rack.frames[f])[:3, 3] for f in ("peg_base", "peg_tip"))
    axis = (tip - base) / np.linalg.norm(tip - base)
    offset = opening[:3] - base
    assert np.linalg.norm(offset - (offset @ axis) * axis) < 0.02
    assert main(["perceive", str(tmp_path / "frames"), "--category", "mug", "--models",
                 str(workspace / "models"), "--out", str(tmp_path / "clouds")]) == 2
    assert "exists" in capsys.readouterr().err  # nothing perceived before is overwritten


def test_perceive_by_clicks_on_one_frame(tmp_path, capsys):
    rng = np.random.default_rng(4)
    mug = get_family("mug").sample("train", rng)
    with World() as world:
        body = world.spawn(mug, make_pose(translation=[0.45, -0.2, TABLE_Z]), True)
        frames = [render_frame(world, camera, {"mug": body}, f"cam{i}")
                  for i, camera in enumerate(rndf_cameras())]
    save_frames(tmp_path / "frames", frames)
    best = best_prompt_frame(frames, {"mug": ["cup", "handle"]})
    clicks = click_prompts(frames[best], "mug", ["cup", "handle"], k=3, rng=0)
    save_prompts(tmp_path / "prompts.json", Prompts(frames[best].name, {"mug": clicks}))
    argv = ["perceive", str(tmp_path / "frames"), "--prompts", str(tmp_path / "prompts.json"),
            "--out", str(tmp_path / "clouds")]
    assert main([*argv, "--view", str(tmp_path / "view.html")]) == 0
    assert "mug: the same points by their true parts" in (tmp_path / "view.html").read_text()
    clouds = load_arrays(tmp_path / "clouds" / "mug.npz")
    assert set(clouds) == {"cup", "handle"} and len(clouds["handle"]) > 20
    assert "mug.npz" in capsys.readouterr().out
    far = Prompts(frames[best].name, {"mug": {"cup": np.array([[9999, 5]])}})
    save_prompts(tmp_path / "far.json", far)
    assert main([*argv[:3], str(tmp_path / "far.json"), "--out", str(tmp_path / "c2")]) == 2
    assert "pixel (u=9999, v=5) lies outside frame" in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "message"), [
    (["skill", "learn", "--demo", "none.npz", "--models", "m", "--out", "s.npz"],
     "does not exist"),
    (["skill", "transfer", "SKILL", "--child", "cup", "--parent", "PARENT", "--out", "p.json"],
     "PART=FILE"),
    (["skill", "transfer", "SKILL", "--child", "cup=c.ply", "--parent", "PARENT", "--camera",
      "1,2", "--out", "p.json"], "--camera takes X,Y,Z"),
    (["skill", "transfer", "SKILL", "--child", "cup=c.ply", "--parent", "PARENT", "--part-map",
      "cup", "--out", "p.json"], "part map item 'cup' is not learned=observed"),
    (["skill", "transfer", "SKILL", "--child", "cup=c.ply", "--parent", "PARENT",
      "--child-category", "watering_can", "--out", "p.json"], "--child-category needs --part-map"),
    (["skill", "learn", "--demo", "demo.npz", "--models", "models", "--camera", "1,2,x",
      "--out", "s.npz"], "--camera takes X,Y,Z"),
])
def test_bad_arguments_are_named(workspace, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(workspace)
    argv = [a.replace("SKILL", "skill.npz").replace("PARENT", "rack.npz") for a in argv]
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_learning_needs_the_models_of_both_categories(workspace, tmp_path, capsys):
    assert main(["skill", "learn", "--demo", str(workspace / "demo.npz"), "--models",
                 str(tmp_path), "--out", str(tmp_path / "s.npz")]) == 2
    assert "no mug model" in capsys.readouterr().err


@pytest.mark.parametrize(("command", "file"), [("learn", "demo.npz"), ("transfer", "skill.npz")])
def test_a_truncated_demonstration_or_skill_gets_one_line(workspace, tmp_path, capsys, command,
                                                         file):
    cut = tmp_path / file  # half of the file: its zip directory is gone (once a BadZipFile)
    data = (workspace / file).read_bytes()
    cut.write_bytes(data[:len(data) // 2])
    argv = (["skill", "learn", "--demo", str(cut), "--models", str(workspace / "models")]
            if command == "learn" else
            ["skill", "transfer", str(cut), "--child", f"cup={workspace / 'mug_cup.ply'}",
             "--parent", str(workspace / "rack.npz")])
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"partwarp: error: {cut}: not a readable") and err.count("\n") == 1
    assert "damaged or truncated" in err and not (tmp_path / "out").exists()
