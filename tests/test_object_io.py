"""Part-labelled objects save to documented files and load back exactly; bad files are named."""

from __future__ import annotations

import json

import numpy as np
import pytest

from partwarp.objects import FAMILIES
from partwarp.objects.saved import FORMAT_VERSION, load_object, save_object


@pytest.fixture(scope="module")
def mug():
    return FAMILIES["mug"].sample("wide", np.random.default_rng(3))


def test_round_trip_is_exact(tmp_path, mug):
    save_object(mug, tmp_path / "mug")
    back = load_object(tmp_path / "mug")
    assert back.category == mug.category and back.part_names == mug.part_names
    assert dict(back.params) == dict(mug.params) and dict(back.sizes) == dict(mug.sizes)
    assert back.frames.keys() == mug.frames.keys()
    assert all(np.array_equal(back.frames[k], f) for k, f in mug.frames.items())
    for name, part in mug.parts.items():
        loaded = back.parts[name]
        assert np.array_equal(loaded.mesh.vertices, part.mesh.vertices)
        assert np.array_equal(loaded.mesh.faces, part.mesh.faces)
        assert len(loaded.pieces) == len(part.pieces)
        for a, b in zip(loaded.pieces, part.pieces, strict=True):
            assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


def test_non_empty_directory_is_not_overwritten_without_asking(tmp_path, mug):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not empty"):
        save_object(mug, tmp_path)
    save_object(mug, tmp_path, overwrite=True)
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert load_object(tmp_path).part_names == ("cup", "handle")


def test_missing_newer_and_corrupt_files_are_named(tmp_path, mug):
    save_object(mug, tmp_path / "a")
    header = json.loads((tmp_path / "a" / "object.json").read_text())

    (tmp_path / "a" / "handle.obj").unlink()
    with pytest.raises(ValueError, match=r"handle\.obj: missing"):
        load_object(tmp_path / "a")

    save_object(mug, tmp_path / "b")
    (tmp_path / "b" / "collision.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match=r"collision\.npz: not a readable npz"):
        load_object(tmp_path / "b")

    save_object(mug, tmp_path / "c")
    (tmp_path / "c" / "object.json").write_text(json.dumps({**header,
                                                            "version": FORMAT_VERSION + 1}))
    with pytest.raises(ValueError, match=r"object\.json: format version .* not supported"):
        load_object(tmp_path / "c")

    (tmp_path / "c" / "object.json").write_text(json.dumps({**header, "format": "other"}))
    with pytest.raises(ValueError, match="not a partwarp.object file"):
        load_object(tmp_path / "c")

    with pytest.raises(ValueError, match=r"object\.json: missing"):
        load_object(tmp_path / "nowhere")
