"""The shared file-format layer: damaged, foreign and newer files are refused by every format
with its own error naming the file; written files read back exactly."""

import importlib
import json
import warnings

import numpy as np
import pytest

from partwarp import fileformat
from partwarp.category import CategoryModel
from partwarp.cli import main
from partwarp.fileformat import FormatError, read_npz, write_npz
from partwarp.objects import convex
from partwarp.skill import demonstration
from partwarp.skill.demonstration import Demonstration, DemonstrationFileError
from partwarp.skill.learned import Skill, SkillFileError
from partwarp.warp import model
from partwarp.warp.model import ModelFileError, ShapeModel

learned = importlib.import_module("partwarp.skill.learned")


def _shape_model() -> ShapeModel:
    rng = np.random.default_rng(0)
    normals = rng.normal(size=(6, 3))
    return ShapeModel(rng.normal(size=(6, 3)), normals / np.linalg.norm(normals, axis=1)[:, None],
                      np.zeros((0, 3)), np.zeros((0, 3), np.int64), rng.normal(size=(6, 3)),
                      rng.normal(size=(1, 6, 3)), np.array([0.5]), rng.normal(size=(3, 1)),
                      {"category": "cup", "seed": 3})


def _demonstration() -> Demonstration:
    rng = np.random.default_rng(1)
    transform = np.eye(4)
    transform[:3, 3] = (0.1, -0.2, 0.3)
    return Demonstration("mug", "rack", {"cup": rng.normal(size=(20, 3)),
                                         "handle": rng.normal(size=(5, 3))},
                         {"peg": rng.normal(size=(7, 3))}, transform,
                         info={"source": "test", "weights": [0.1, 0.2]},
                         viewpoints=((1.0, 0.0, 1.0), (0.0, 1.0, 1.0)))


def _category() -> CategoryModel:
    part = _shape_model()
    return CategoryModel("cup", ("cup",), {"cup": part}, (),
                         {"cup": {"height": np.arange(6, dtype=np.int8) % 2}}, part,
                         np.zeros(6, np.int64), {"cup": {"height": 0.01}})


def _truncate(path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _skill_file(path, version: int = learned.FORMAT_VERSION) -> None:
    write_npz(path, {"format": learned.FORMAT_NAME, "version": version},
              {"pair/cup/peg/anchors": np.zeros((2, 3), np.int64)})


def test_every_format_error_is_a_format_error():
    for error in (ModelFileError, DemonstrationFileError, SkillFileError):
        assert issubclass(error, FormatError) and issubclass(error, ValueError)


@pytest.mark.parametrize("name, write, load, error", [
    ("model.npz", lambda p: _shape_model().save(p), ShapeModel.load, ModelFileError),
    ("demo.npz", lambda p: _demonstration().save(p), Demonstration.load,
     DemonstrationFileError),
    ("skill.npz", _skill_file, lambda p: Skill.load(p, None, None), SkillFileError),
])
def test_a_truncated_file_is_refused_with_its_format_error(tmp_path, name, write, load, error):
    path = tmp_path / name
    write(path)
    _truncate(path)
    with pytest.raises(error, match=rf"{name}: not a readable .* damaged or truncated"):
        load(path)


def test_truncated_category_labels_are_refused_naming_the_file(tmp_path):
    _category().save(tmp_path / "cup")
    _truncate(tmp_path / "cup" / "labels.npz")
    with pytest.raises(ModelFileError, match=r"labels\.npz: not a readable .* truncated"):
        CategoryModel.load(tmp_path / "cup")


def test_a_truncated_convex_cache_is_recomputed_with_a_warning(tmp_path):
    path = tmp_path / "pieces.npz"
    cube = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    convex._write_cache(path, convex._hull_arrays([cube]))
    assert np.array_equal(convex._read_cache(path)[0][0], convex._hull_arrays([cube])[0][0])
    _truncate(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert convex._read_cache(path) is None
    assert "pieces.npz" in str(caught[0].message)


def test_the_cli_names_a_truncated_demonstration(tmp_path, capsys):
    path = tmp_path / "demo.npz"
    _demonstration().save(path)
    _truncate(path)
    assert main(["skill", "learn", "--demo", str(path), "--models", str(tmp_path), "--out",
                 str(tmp_path / "skill.npz")]) == 2
    assert "demo.npz: not a readable npz file; damaged or truncated" in capsys.readouterr().err


@pytest.mark.parametrize("module, load, error, header_key", [
    (model, ShapeModel.load, ModelFileError, "metadata"),
    (demonstration, Demonstration.load, DemonstrationFileError, "meta"),
    (learned, lambda p: Skill.load(p, None, None), SkillFileError, "meta"),
])
def test_a_foreign_or_newer_file_is_refused(tmp_path, module, load, error, header_key):
    foreign = tmp_path / "foreign.npz"
    write_npz(foreign, {"format": "partwarp.other", "version": 1}, {}, header_key=header_key)
    with pytest.raises(error, match=rf"foreign\.npz: not a {module.FORMAT_NAME} file"):
        load(foreign)
    newer = tmp_path / "newer.npz"
    write_npz(newer, {"format": module.FORMAT_NAME, "version": module.FORMAT_VERSION + 1}, {},
              header_key=header_key)
    with pytest.raises(error, match=r"newer\.npz: format version \d+ is newer than"):
        load(newer)
    with pytest.raises(error, match=r"missing\.npz: no such file"):
        load(tmp_path / "missing.npz")


def test_a_file_without_its_header_is_refused(tmp_path):
    path = tmp_path / "bare.npz"
    fileformat.write_arrays(path, {"x": np.zeros(3)})
    with pytest.raises(FormatError, match=r"bare\.npz: not a f file \(no readable 'meta' header"):
        read_npz(path, "f", 1)
    write_npz(path, {"format": "f", "version": 1}, {}, header_key="metadata")
    with pytest.raises(FormatError, match="no readable 'meta' header"):
        read_npz(path, "f", 1)
    assert read_npz(path, "f", 1, header_key="metadata")[0] == {"format": "f", "version": 1}


def test_a_round_trip_keeps_arrays_and_meta_exactly(tmp_path):
    rng = np.random.default_rng(2)
    arrays = {"f64": rng.normal(size=(50, 3)), "i8": np.arange(-5, 5, dtype=np.int8),
              "i64": np.zeros((0, 3), np.int64), "scalar": np.array(np.pi),
              "nested/name": rng.normal(size=(2, 3, 4)).astype(np.float32)}
    meta = {"format": "f", "version": 3, "x": 0.1 + 0.2, "list": [1, [2.5, "a"]],
            "info": {"none": None, "flag": True}}
    path = tmp_path / "data.bin"  # not .npz: written at exactly this name
    write_npz(path, meta, arrays)
    assert [p.name for p in tmp_path.iterdir()] == ["data.bin"]
    read_meta, read_arrays = read_npz(path, "f", 3)
    assert read_meta == meta and list(read_arrays) == list(arrays)
    for key, value in arrays.items():
        assert read_arrays[key].dtype == value.dtype
        np.testing.assert_array_equal(read_arrays[key], value)


def test_demonstration_and_model_round_trips_are_exact(tmp_path):
    demo = _demonstration()
    back = Demonstration.load(demo.save(tmp_path / "demo.npz"))
    assert (back.child_category, back.parent_category, back.approach, back.info) == (
        demo.child_category, demo.parent_category, demo.approach, demo.info)
    np.testing.assert_array_equal(back.viewpoints, demo.viewpoints)
    for side in ("child", "parent"):
        assert list(getattr(back, side)) == list(getattr(demo, side))
        for name, cloud in getattr(demo, side).items():
            np.testing.assert_array_equal(getattr(back, side)[name], cloud)
    np.testing.assert_array_equal(back.transform, demo.transform)
    shape = _shape_model()
    shape.save(tmp_path / "m.npz")
    loaded = ShapeModel.load(tmp_path / "m.npz")
    for name in model._ARRAYS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(shape, name))
    assert loaded.metadata == shape.metadata


def test_files_written_before_the_shared_writer_still_load(tmp_path):
    demo = _demonstration()
    meta = {"format": demonstration.FORMAT_NAME, "version": demonstration.FORMAT_VERSION,
            "child_category": "mug", "parent_category": "rack",
            "approach": list(demo.approach), "info": dict(demo.info)}
    path = tmp_path / "old.npz"
    with path.open("wb") as f:  # the old writer's order: transform, then the header
        np.savez_compressed(f, transform=demo.transform, meta=np.array(json.dumps(meta)),
                            **{f"child/{n}": c for n, c in demo.child.items()},
                            **{f"parent/{n}": c for n, c in demo.parent.items()})
    back = Demonstration.load(path)
    np.testing.assert_array_equal(back.child["cup"], demo.child["cup"])
    assert back.viewpoints.shape == (0, 3)
