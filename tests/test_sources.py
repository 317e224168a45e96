"""A folder of users' meshes: an object.json beside them gives their category, up axis and
units, arguments override it, and every object says which file or folder it came from."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from partwarp.objects import get_family
from partwarp.objects.importing import load_objects
from partwarp.objects.saved import save_object


@pytest.fixture(scope="module")
def mug():
    return get_family("mug").sample("train", np.random.default_rng(0))


def _write_y_up(mug, folder, factor: float) -> None:
    """The mug's parts as y-up files in units of ``1 / factor`` metres."""
    folder.mkdir(parents=True)
    for name, part in mug.parts.items():
        v = part.mesh.vertices
        # a y-up file holds (x, y, z)_file = (x, z, -y)_ours
        trimesh.Trimesh(v[:, [0, 2, 1]] * [1, 1, -1] / factor, part.mesh.faces).export(
            folder / f"{name}.obj")


def _height(obj) -> float:
    return float(np.ptp(obj.mesh().vertices[:, 2]))


def test_an_object_json_gives_the_category_up_axis_and_scale(tmp_path, mug):
    _write_y_up(mug, tmp_path / "mugs" / "a", 0.5)
    (tmp_path / "mugs" / "object.json").write_text(json.dumps(
        {"category": "mug", "up": "y", "scale": 0.5}))
    (obj,) = load_objects(tmp_path / "mugs", collision=False)
    assert obj.category == "mug" and _height(obj) == pytest.approx(_height(mug), abs=1e-9)
    assert {k: obj.params[k] for k in ("source", "up", "scale")} == {
        "source": "mugs/a", "up": "y", "scale": 0.5}
    assert obj.sizes["cup_height"] == pytest.approx(mug.sizes["cup_height"], abs=1e-6)


def test_an_objects_own_file_overrides_its_folders_and_arguments_override_both(tmp_path, mug):
    _write_y_up(mug, tmp_path / "mugs" / "a", 0.5)
    _write_y_up(mug, tmp_path / "mugs" / "b", 0.75)
    (tmp_path / "mugs" / "object.json").write_text(json.dumps({"up": "y", "scale": 0.5}))
    (tmp_path / "mugs" / "b" / "object.json").write_text(json.dumps({"scale": 0.75}))
    a, b = load_objects(tmp_path / "mugs", "mug", collision=False)
    assert _height(a) == pytest.approx(_height(mug)) and _height(b) == pytest.approx(_height(mug))
    assert b.params["scale"] == 0.75 and b.params["up"] == "y"  # the folder's up, its own scale
    a, b = load_objects(tmp_path / "mugs", "mug", scale=1.0, collision=False)
    assert _height(a) == pytest.approx(2 * _height(mug))
    assert _height(b) == pytest.approx(_height(mug) / 0.75)


def test_a_saved_objects_file_reads_as_upright_metres_of_its_category(tmp_path, mug):
    save_object(mug, tmp_path / "saved" / "mug_0")
    (obj,) = load_objects(tmp_path / "saved", collision=False)
    assert obj.category == "mug"
    assert {k: obj.params[k] for k in ("source", "up", "scale")} == {
        "source": "saved/mug_0", "up": "z", "scale": 1.0}
    assert np.allclose(obj.mesh().bounds, mug.mesh().bounds, atol=1e-9)


@pytest.mark.parametrize(("record", "problem"), [
    ({"category": "mug", "units": "mm"}, "unknown keys ['units']"),
    ({"scale": -2}, "'scale' must be a positive number, got -2"),
    ({"scale": "0.18"}, "'scale' must be a positive number, got '0.18'"),
    ({"up": 1}, "'up' must be a string, got 1"),
    ([1, 2], "must hold a JSON object"),
    ({"category": "bowl"}, "says category 'bowl', but 'mug' objects were asked for"),
])
def test_a_bad_object_json_is_named_with_what_is_wrong(tmp_path, mug, record, problem):
    _write_y_up(mug, tmp_path / "mugs" / "a", 1.0)
    (tmp_path / "mugs" / "object.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="object.json") as error:
        load_objects(tmp_path / "mugs", "mug", collision=False)
    assert problem in str(error.value)


def test_objects_without_a_category_anywhere_are_refused(tmp_path, mug):
    _write_y_up(mug, tmp_path / "mugs" / "a", 1.0)
    with pytest.raises(ValueError, match="no category given"):
        load_objects(tmp_path / "mugs", collision=False)
