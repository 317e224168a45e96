"""``partwarp models train`` and ``partwarp models fit``."""

import json

import numpy as np
import pytest

from partwarp.cli import main
from partwarp.clouds import save_cloud
from partwarp.objects import get_family

pytestmark = pytest.mark.xdist_group("cli-models")  # one worker sets the module's fixtures up


@pytest.fixture(scope="module")
def models_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("models")
    assert main(["models", "train", "mug", "--n", "2", "--seed", "0", "--out", str(out)]) == 0
    return out


def test_train_writes_one_model_per_part_and_whole(models_dir, capsys):
    assert sorted(p.name for p in models_dir.iterdir()) == [
        "category.json", "cup.npz", "handle.npz", "labels.npz", "whole.npz"]
    assert main(["models", "train", "mug", "--n", "2", "--out", str(models_dir)]) == 2
    assert "use --force" in capsys.readouterr().err


def test_fit_writes_json_and_reconstruction(models_dir, tmp_path, capsys):
    obj = get_family("mug").sample("train", np.random.default_rng(5))
    cloud = tmp_path / "handle.pcd"
    save_cloud(cloud, obj.sample_part_points(300, np.random.default_rng(0))["handle"])
    out = tmp_path / "fit.json"
    args = ["models", "fit", str(models_dir / "handle.npz"), "--cloud", str(cloud), "--out",
            str(out)]
    assert main(args) == 0
    record = json.loads(out.read_text())
    assert record["mode"] == "upright" and len(record["pose"]) == 4
    for name in ("fit.points.npy", "fit.points.ply", "fit.mesh.obj"):
        assert (tmp_path / name).is_file()
    assert main(args) == 2 and "already exist" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0


def test_bad_inputs_give_exit_code_2(models_dir, tmp_path, capsys):
    flat = tmp_path / "flat.npy"
    np.save(flat, np.zeros((30, 2)))
    assert main(["models", "fit", str(models_dir / "cup.npz"), "--cloud", str(flat), "--out",
                 str(tmp_path / "f.json")]) == 2
    assert "(n, 3)" in capsys.readouterr().err
    assert main(["models", "fit", str(tmp_path / "none.npz"), "--cloud", str(flat), "--out",
                 str(tmp_path / "f.json")]) == 2
    assert "none.npz: no such file" in capsys.readouterr().err
    assert main(["models", "train", "mug", "--n", "1", "--out", str(tmp_path / "m")]) == 2


@pytest.mark.parametrize(("points", "message"), [
    (np.full((500, 3), 0.05), "degenerate: 500 points, 1 distinct"),  # once a perfect fit
    (np.random.default_rng(0).normal(size=(500, 3)) * 40.0, "looks like millimetres"),
])
def test_a_cloud_no_object_in_metres_gives_is_refused_naming_the_file(models_dir, tmp_path,
                                                                      capsys, points, message):
    cloud = tmp_path / "odd.ply"
    save_cloud(cloud, points)
    out = tmp_path / "fit.json"
    assert main(["models", "fit", str(models_dir / "handle.npz"), "--cloud", str(cloud),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"partwarp: error: {cloud}") and message in err, err
    assert not out.exists()
