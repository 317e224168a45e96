"""Per-category units and axes on the command line: ``--up mug=y --scale mug=0.18`` for the
given objects of one category, a bare value for all, and ``models train --examples`` taking
them with ``--category``."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from partwarp.cli import main
from partwarp.cli.options import per_category, positive_number
from partwarp.objects import get_family


def test_a_categorys_own_value_beats_the_bare_one_and_others_keep_their_files():
    assert per_category(["y", "rack=z"], "--up", ["mug", "rack"], str) == {"mug": "y",
                                                                          "rack": "z"}
    assert per_category(["mug=auto"], "--up", ["mug", "rack"], str) == {"mug": "auto"}
    assert per_category([], "--up", ["mug"], str) == {}
    assert per_category(["0.18"], "--scale", ["mug"], positive_number) == {"mug": 0.18}


@pytest.mark.parametrize(("values", "message"), [
    (["mug=0"], "--scale mug=0: expected a positive number, got '0'"),
    (["mug=nan"], "expected a positive number, got 'nan'"),
    (["bowl=2"], "--scale bowl=2: no 'bowl' objects are given (given: mug)"),
    (["mug=2", "mug=3"], "--scale is given twice for 'mug'"),
    (["mug="], "--scale takes VALUE or CATEGORY=VALUE, got 'mug='"),
])
def test_bad_values_name_the_flag_and_what_is_wrong(values, message):
    with pytest.raises(ValueError) as error:
        per_category(values, "--scale", ["mug"], positive_number)
    assert message in str(error.value)


@pytest.fixture(scope="module")
def examples(tmp_path_factory):
    """Two mugs as y-up part folders in centimetres, in a folder not named after mugs."""
    folder = tmp_path_factory.mktemp("examples") / "my_things"
    for i, mug in enumerate(get_family("mug").sample_many("train", 2, 0)):
        (folder / f"m{i}").mkdir(parents=True)
        for name, part in mug.parts.items():
            v = part.mesh.vertices
            trimesh.Trimesh(v[:, [0, 2, 1]] * [1, 1, -1] * 100, part.mesh.faces).export(
                folder / f"m{i}" / f"{name}.obj")
    return folder


class _Captured(Exception):
    """Raised in place of training, with the objects it was given."""


@pytest.fixture
def captured(monkeypatch):
    def train(objects, *args, **kwargs):
        raise _Captured(objects)

    monkeypatch.setattr("partwarp.category.train_category", train)


def _examples_read(argv: list[str]) -> list:
    with pytest.raises(_Captured) as caught:
        main(["models", "train", *argv])
    return caught.value.args[0]


def test_training_examples_take_a_category_up_axis_and_scale(examples, tmp_path, captured):
    objects = _examples_read(["--examples", str(examples), "--category", "mug", "--up",
                              "mug=y", "--scale", "0.01", "--out", str(tmp_path / "model")])
    built = get_family("mug").sample_many("train", 2, 0)
    assert [o.category for o in objects] == ["mug", "mug"]
    for read, mug in zip(objects, built, strict=True):  # upright, in metres
        assert np.allclose(read.mesh().bounds, mug.mesh().bounds, atol=1e-6)
    assert {k: objects[0].params[k] for k in ("source", "up", "scale")} == {
        "source": "my_things/m0", "up": "y", "scale": 0.01}


def test_an_object_json_names_the_category_else_the_folders_name_does(examples, tmp_path,
                                                                       captured, capsys):
    argv = ["--examples", str(examples), "--up", "y", "--out", str(tmp_path / "model")]
    assert _examples_read(argv)[0].category == "my_things"
    (examples / "object.json").write_text(json.dumps({"category": "mug", "scale": 0.01}))
    try:
        objects = _examples_read(argv)
        assert objects[0].category == "mug" and objects[0].params["scale"] == 0.01
    finally:
        (examples / "object.json").unlink()
    assert main(["models", "train", "mug", "--scale", "2", "--out", str(tmp_path / "m")]) == 2
    assert "--category, --up and --scale are for --examples" in capsys.readouterr().err
