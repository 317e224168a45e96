"""Import checks: the up axis found from the geometry in any of six axes, sizes implausible for
the category refused with a scale that fixes them, a contradicting up axis refused, empty,
degenerate and flat meshes and incomplete part folders refused, and nothing written on error."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import trimesh

from partwarp.cli import main
from partwarp.objects import FAMILIES
from partwarp.objects.importing import import_mesh, load_mesh, load_part_folder
from partwarp.objects.plausible import SIZE_RANGES_M, ImplausibleSizeError
from partwarp.objects.upright import AXES, UpAxisError, resolve_up, up_rotation


def in_file_frame(mesh: trimesh.Trimesh, up: str) -> trimesh.Trimesh:
    """``mesh`` (ours: +z up) as a file whose up axis is ``up`` holds it."""
    return trimesh.Trimesh(up_rotation(up).inv().apply(mesh.vertices), mesh.faces.copy())


@pytest.mark.parametrize(("family", "dist"), [("mug", "wide"), ("bowl", "wide"),
                                               ("rack", "wide"), ("rack", "narrow")])
def test_up_axis_of_one_mesh_is_found_in_all_six_axes(family, dist):
    whole = FAMILIES[family].sample(dist, np.random.default_rng(3)).mesh()
    for up in AXES:
        found = resolve_up({"mesh": in_file_frame(whole, up)}, family)
        assert found.detected and found.up == up, f"{family} {up}: {found}"


@pytest.mark.parametrize("family", ["teapot", "watering_can"])
def test_up_axis_of_a_part_folder_is_the_lid_or_spout_side(family):
    vessel = FAMILIES[family].sample("wide", np.random.default_rng(1))
    for up in ("y", "-x", "-z"):
        parts = {name: in_file_frame(p.mesh, up) for name, p in vessel.parts.items()}
        assert resolve_up(parts, family).up == up


def test_auto_import_of_a_y_up_file_comes_back_upright(tmp_path):
    mug = FAMILIES["mug"].sample("train", np.random.default_rng(0))
    in_file_frame(mug.mesh(), "y").export(tmp_path / "mug.obj")
    obj = import_mesh(tmp_path / "mug.obj", "mug", collision=False)
    assert obj.params["up"] == "y" and obj.params["up_detected"]
    height = mug.mesh().extents[2]
    assert obj.params["size_cm"][2] == pytest.approx(100 * height, abs=0.01)
    assert obj.params["segmentation"]["part"] == "handle"


def test_a_given_up_axis_the_geometry_contradicts_is_refused(tmp_path):
    mug = FAMILIES["mug"].sample("train", np.random.default_rng(0))
    in_file_frame(mug.mesh(), "y").export(tmp_path / "mug.obj")
    with pytest.raises(UpAxisError, match="disagrees with the geometry") as info:
        import_mesh(tmp_path / "mug.obj", "mug", up="z", collision=False)
    assert info.value.detected == "y"
    with pytest.raises(UpAxisError, match="upside down"):
        import_mesh(tmp_path / "mug.obj", "mug", up="-y", collision=False)
    assert import_mesh(tmp_path / "mug.obj", "mug", up="y", collision=False).params["up"] == "y"


@pytest.mark.parametrize(("factor", "expected"), [(1000.0, 0.001), (100.0, 0.01)])
def test_wrong_units_are_refused_with_the_scale_that_fixes_them(tmp_path, factor, expected):
    mug = FAMILIES["mug"].sample("train", np.random.default_rng(0)).mesh()
    trimesh.Trimesh(mug.vertices * factor, mug.faces).export(tmp_path / "mug.stl")
    with pytest.raises(ImplausibleSizeError, match="implausible") as info:
        import_mesh(tmp_path / "mug.stl", "mug", collision=False)
    assert info.value.factor == expected
    lo, hi = SIZE_RANGES_M["mug"]
    assert lo <= mug.extents.max() * factor * info.value.factor <= hi


def test_a_unit_normalised_mesh_gets_a_scale_to_a_typical_size(tmp_path):
    mug = FAMILIES["mug"].sample("train", np.random.default_rng(0)).mesh()
    unit = mug.vertices / np.linalg.norm(mug.extents)  # ShapeNet: unit bounding-box diagonal
    trimesh.Trimesh(unit, mug.faces).export(tmp_path / "mug.obj")
    with pytest.raises(ImplausibleSizeError) as info:
        import_mesh(tmp_path / "mug.obj", "mug", collision=False)
    lo, hi = SIZE_RANGES_M["mug"]
    assert lo <= np.ptp(unit, axis=0).max() * info.value.factor <= hi


@pytest.mark.parametrize(("mesh", "problem"), [
    (trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], [[0, 1, 2]]), "zero area"),
    (trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0]],
                     [[0, 1, 2], [1, 3, 2]]), "flat mesh"),
])
def test_degenerate_and_flat_meshes_are_refused(tmp_path, mesh, problem):
    mesh.export(tmp_path / "bad.ply")
    with pytest.raises(ValueError, match=problem):
        load_mesh(tmp_path / "bad.ply")


def test_inconsistent_winding_is_repaired(tmp_path):
    cylinder = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=32)
    faces = cylinder.faces.copy()
    faces[::3] = faces[::3, ::-1]  # every third face turned inside out
    flipped = trimesh.Trimesh(cylinder.vertices, faces, process=False)
    assert not flipped.is_winding_consistent
    flipped.export(tmp_path / "flipped.obj")
    loaded = load_mesh(tmp_path / "flipped.obj")
    assert loaded.is_winding_consistent and loaded.is_watertight
    assert loaded.volume == pytest.approx(cylinder.volume, rel=1e-6)  # outward, not inside out


def test_what_the_import_path_needs_is_declared():
    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    declared = {d.split(">")[0].split("=")[0].strip() for d in
                project["project"]["dependencies"]}
    # trimesh's optional imports on the import path: winding repair, graphs, proximity, booleans
    assert {"trimesh", "networkx", "scipy", "rtree", "manifold3d"} <= declared


def test_cli_errors_are_one_line_and_leave_nothing_written(tmp_path, capsys):
    mug = FAMILIES["mug"].sample("train", np.random.default_rng(0))
    in_file_frame(mug.mesh(), "y").export(tmp_path / "mug.obj")
    trimesh.Trimesh(mug.mesh().vertices * 1000, mug.mesh().faces).export(tmp_path / "mm.obj")
    (tmp_path / "half").mkdir()
    mug.parts["cup"].mesh.export(tmp_path / "half" / "cup.obj")
    out = tmp_path / "out"
    for source, extra, hint in [("mug.obj", ["--up", "z"], "pass --up y"),
                                ("mm.obj", [], "pass --scale 0.001"),
                                ("half", [], "missing ['handle']")]:
        argv = ["objects", "import", str(tmp_path / source), "--category", "mug",
                "--no-collision", "--out", str(out), *extra]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert hint in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()


def test_cli_prints_size_up_axis_and_the_handle(tmp_path, capsys):
    mug = FAMILIES["mug"].sample("train", np.random.default_rng(0))
    in_file_frame(mug.mesh(), "-x").export(tmp_path / "mug.obj")
    assert main(["objects", "import", str(tmp_path / "mug.obj"), "--category", "mug",
                 "--no-collision", "--out", str(tmp_path / "out")]) == 0
    text = capsys.readouterr().out
    assert "the file's up axis: -x (detected" in text and "handle:" in text
    assert f"x {100 * mug.mesh().extents[2]:.1f} cm" in text


def test_part_folder_missing_a_part_is_refused_before_reading(tmp_path):
    teapot = FAMILIES["teapot"].sample("train", np.random.default_rng(0))
    for name in ("body", "spout", "lid"):
        teapot.parts[name].mesh.export(tmp_path / f"{name}.obj")
    with pytest.raises(ValueError, match=r"missing \['handle'\]"):
        load_part_folder(tmp_path, "teapot", collision=False)
