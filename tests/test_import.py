"""Users' meshes import upright, in metres, repaired, and split into parts; bad files are named."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from partwarp.objects import FAMILIES
from partwarp.objects.convex import convex_pieces
from partwarp.objects.importing import import_mesh, load_mesh, load_part_folder

FAST_COACD = {"resolution": 200, "mcts_iterations": 8, "mcts_nodes": 6, "threshold": 0.2}


@pytest.fixture(scope="module")
def mug():
    return FAMILIES["mug"].sample("train", np.random.default_rng(0))


def test_y_up_file_comes_back_upright(tmp_path, mug):
    cup = mug.parts["cup"].mesh
    # a y-up file holds (x, y, z)_file = (x, z, -y)_ours
    y_up = trimesh.Trimesh(cup.vertices[:, [0, 2, 1]] * [1, 1, -1], cup.faces)
    y_up.export(tmp_path / "cup.ply")
    loaded = load_mesh(tmp_path / "cup.ply", up="y")
    assert np.allclose(loaded.bounds, cup.bounds, atol=1e-9)
    assert loaded.is_watertight and np.isclose(loaded.volume, cup.volume, rtol=1e-6)


def test_scale_converts_millimetres(tmp_path, mug):
    handle = mug.parts["handle"].mesh
    trimesh.Trimesh(handle.vertices * 1000, handle.faces).export(tmp_path / "handle.stl")
    loaded = load_mesh(tmp_path / "handle.stl", scale=0.001)
    assert np.allclose(loaded.bounds, handle.bounds, atol=1e-6)


def test_open_mesh_with_stray_faces_imports(tmp_path, mug):
    cup = mug.parts["cup"].mesh.subdivide_to_size(0.01)  # small faces, so small holes
    open_cup = cup.submesh([np.arange(len(cup.faces)) % 50 != 0], append=True)
    speck = trimesh.creation.box([1e-3, 1e-3, 1e-3])
    speck.apply_translation([0.3, 0.0, 0.0])
    trimesh.util.concatenate([open_cup, speck]).export(tmp_path / "open.obj")
    loaded = load_mesh(tmp_path / "open.obj")
    assert loaded.bounds[1, 0] < 0.1  # the speck is gone
    assert loaded.is_watertight  # the small holes were closed


def test_single_sided_cup_is_kept_open_at_the_rim(tmp_path):
    profile = np.array([[0.0, 0.0], [0.04, 0.0], [0.045, 0.1]])
    shell = trimesh.creation.revolve(profile, sections=32)  # no top: open at the rim
    shell.export(tmp_path / "shell.obj")
    loaded = load_mesh(tmp_path / "shell.obj")
    assert not loaded.is_watertight and len(loaded.faces) == len(shell.faces)


@pytest.mark.parametrize(("content", "problem"), [
    (b"hello, I am a text file\n", "without faces"),
    (b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or inf"),
])
def test_bad_files_are_named(tmp_path, content, problem):
    path = tmp_path / "thing.obj"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=problem) as info:
        load_mesh(path)
    assert "thing.obj" in str(info.value)


def test_missing_file_unknown_format_and_bad_options(tmp_path):
    with pytest.raises(ValueError, match="no such mesh file"):
        load_mesh(tmp_path / "nothing.obj")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(ValueError, match="unsupported mesh format"):
        load_mesh(tmp_path / "notes.txt")
    with pytest.raises(ValueError, match="up must be one of"):
        load_mesh(tmp_path / "notes.txt", up="w")


def test_part_folder_needs_every_part(tmp_path, mug):
    mug.parts["cup"].mesh.export(tmp_path / "cup.obj")
    with pytest.raises(ValueError, match=r"missing \['handle'\].*found mesh files for \['cup'\]"):
        load_part_folder(tmp_path, category="mug", collision=False)


def test_part_folder_round_trip_with_shared_recentring(tmp_path, mug):
    moved = mug.transformed(np.array([[1, 0, 0, 0.2], [0, 1, 0, -0.1], [0, 0, 1, 0.05],
                                      [0, 0, 0, 1.0]]))
    for name, part in moved.parts.items():
        part.mesh.export(tmp_path / f"{name}.obj")
    (tmp_path / "extra.obj").write_bytes(b"")
    with pytest.warns(UserWarning, match="ignoring mesh files"):
        obj = load_part_folder(tmp_path, category="mug", collision=False)
    assert obj.part_names == ("cup", "handle")
    for name, part in mug.parts.items():  # recentred back to the cup's base centre
        assert np.allclose(obj.parts[name].mesh.bounds, part.mesh.bounds, atol=1e-6)


def test_unknown_category_folder_takes_file_stems(tmp_path, mug):
    for name in ("body", "spout"):
        mug.parts["cup" if name == "body" else "handle"].mesh.export(tmp_path / f"{name}.ply")
    obj = load_part_folder(tmp_path, category="kettle", collision=False)
    assert obj.category == "kettle" and obj.part_names == ("body", "spout")


def test_import_without_segmenter_is_refused(tmp_path, mug):
    mug.mesh().export(tmp_path / "pot.obj")
    with pytest.raises(ValueError, match="no geometric segmenter for category 'teapot'"):
        import_mesh(tmp_path / "pot.obj", "teapot")


def test_import_recentres_on_the_cup_base(tmp_path, mug):
    moved = mug.transformed(np.array([[0, -1, 0, 0.3], [1, 0, 0, 0.1], [0, 0, 1, 0.2],
                                      [0, 0, 0, 1.0]]))
    moved.mesh().export(tmp_path / "mug.glb")
    obj = import_mesh(tmp_path / "mug.glb", "mug", collision=False)
    assert np.allclose(obj.parts["cup"].mesh.bounds, mug.parts["cup"].mesh.bounds, atol=1e-6)


def test_folder_import_builds_cached_collision_pieces(tmp_path):
    (tmp_path / "block").mkdir()
    trimesh.creation.box([0.04, 0.03, 0.02]).export(tmp_path / "block" / "body.obj")
    obj = load_part_folder(tmp_path / "block", cache_dir=tmp_path / "cache")
    (piece,) = obj.parts["body"].pieces  # a box is one convex piece
    assert piece.is_convex and np.isclose(piece.volume, 0.04 * 0.03 * 0.02)
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 1


def test_convex_pieces_are_cached_and_convex(tmp_path, monkeypatch):
    ell = trimesh.boolean.union([trimesh.creation.box([0.1, 0.02, 0.02]),
                                 trimesh.creation.box([0.02, 0.1, 0.02],
                                                      trimesh.transformations.translation_matrix(
                                                          [0.04, 0.04, 0.0]))],
                                engine="manifold")
    first = convex_pieces(ell, cache_dir=tmp_path, **FAST_COACD)
    assert len(list(tmp_path.glob("*.npz"))) == 1

    def refuse(*args, **kwargs):
        raise AssertionError("CoACD ran again")

    monkeypatch.setattr("partwarp.objects.convex._run_coacd", refuse)  # read from the cache
    second = convex_pieces(ell, cache_dir=tmp_path, **FAST_COACD)
    monkeypatch.undo()
    assert len(first) == len(second) >= 2  # an L is not convex
    for a, b in zip(first, second, strict=True):
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
        assert a.is_convex and a.is_watertight
    samples = ell.sample(500, seed=np.random.default_rng(0))
    covered = np.min([np.maximum(-trimesh.proximity.signed_distance(p, samples), 0.0)
                      for p in first], axis=0)
    assert (covered <= 0.002).mean() >= 0.95
    with pytest.raises(ValueError, match="unknown CoACD options"):
        convex_pieces(ell, cache_dir=tmp_path, resolutoin=100)


def test_corrupt_cache_file_is_recomputed(tmp_path):
    box = trimesh.creation.box([0.05, 0.05, 0.05])
    convex_pieces(box, cache_dir=tmp_path, **FAST_COACD)
    (cache_file,) = tmp_path.glob("*.npz")
    cache_file.write_bytes(b"garbage")
    with pytest.warns(UserWarning, match="recomputing"):
        pieces = convex_pieces(box, cache_dir=tmp_path, **FAST_COACD)
    assert pieces and all(p.is_convex for p in pieces)
