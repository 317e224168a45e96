"""Collision pieces of users' meshes: open surfaces become closed shells, the quality measure
catches a bridged handle, parts decompose side by side, and a real mug's pieces pass."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

from partwarp.objects import FAMILIES, convex
from partwarp.objects.collision_quality import collision_quality, handle_gap_point
from partwarp.objects.convex import convex_pieces, part_pieces, progress_shown
from partwarp.objects.importing import import_mesh
from partwarp.objects.primitives import convex_hull
from partwarp.objects.shell import closed_solid

FAST_COACD = {"resolution": 200, "mcts_iterations": 8, "mcts_nodes": 6}
REAL = Path(os.environ.get("PARTWARP_REAL_DATA",
                           Path(__file__).resolve().parents[1].parent / "shared/data/real"))
# ShapeNet, y-up, x0.18 a real size: the cheapest mug whose cup is open and non-manifold (a
# cheaper one is watertight, which needs no closed_solid)
REAL_MUG = "4b7888feea81219ab5f4a9188bfa0ef6.obj"


@pytest.fixture(scope="module")
def mug():
    return FAMILIES["mug"].sample("train", np.random.default_rng(0))


def _open_cup(sections: int = 24) -> trimesh.Trimesh:
    """A single-sided cup: a cylinder's wall and bottom, no top, no thickness."""
    cylinder = trimesh.creation.cylinder(0.04, 0.1, sections=sections)
    cylinder.apply_translation([0, 0, 0.05])
    keep = cylinder.face_normals[:, 2] < 0.5
    return trimesh.Trimesh(cylinder.vertices, cylinder.faces[keep])


def test_the_gap_point_is_the_handle_opening(mug):
    point = handle_gap_point(mug.parts["cup"].mesh, mug.parts["handle"].mesh)
    assert np.linalg.norm(point - mug.frames["handle_opening"][:3, 3]) < 3e-3


def test_quality_catches_one_hull_bridging_the_handle(mug):
    handle = mug.parts["handle"]
    free = handle_gap_point(mug.parts["cup"].mesh, handle.mesh)[None]
    proper = collision_quality(handle.mesh, handle.pieces, free, samples=1000)
    bridged = collision_quality(handle.mesh, [convex_hull(handle.mesh.vertices)], free,
                                samples=1000)
    assert proper.meets(min_coverage=0.99, max_excess_p95_m=1e-3), proper
    assert bridged.coverage == 1.0 and bridged.blocked == 1  # covers, but fills the hole
    assert bridged.excess_p95_m > 5e-3 and not bridged.meets(min_coverage=0.99,
                                                             max_excess_p95_m=5e-3)


@pytest.mark.parametrize("surface", ["open cup", "non-manifold"])
def test_a_closed_solid_is_watertight_and_as_thick_as_asked(surface):
    sheet = _open_cup()
    points = sheet.sample(200, seed=0)
    wall = points[(points[:, 2] > 0.01) & (points[:, 2] < 0.09)] * [0.99, 0.99, 1]  # 0.4 mm in
    if surface == "non-manifold":  # a fin on the bottom, on an edge of its fan: three faces
        sheet = trimesh.util.concatenate([sheet, trimesh.Trimesh(
            [[0, 0, 0], [0.04, 0, 0], [0.02, 0, 0.02]], [[0, 1, 2]])])
        sheet.merge_vertices()
        assert np.unique(sheet.edges_sorted, axis=0, return_counts=True)[1].max() == 3
    assert not sheet.is_watertight
    shell = closed_solid(sheet, thickness=2e-3)
    assert shell.is_watertight and shell.is_winding_consistent
    # the wall and the bottom meet at a right angle, where the shell is a little thinner
    assert 0.8 * sheet.area * 2e-3 < shell.volume < sheet.area * 2e-3
    assert shell.contains(wall).all()


def test_an_open_cup_gets_pieces_on_its_wall_and_an_empty_inside(tmp_path):
    cup = _open_cup(sections=16)
    pieces = convex_pieces(cup, cache_dir=tmp_path, **FAST_COACD)
    inside = np.array([[0.0, 0.0, 0.05], [0.02, 0.0, 0.08]])
    quality = collision_quality(cup, pieces, inside, samples=1000)
    assert quality.meets(min_coverage=0.99, max_excess_p95_m=5e-3), quality


def _boxes_crossing(union: bool) -> trimesh.Trimesh:
    boxes = [trimesh.creation.box([0.1, 0.02, 0.02]), trimesh.creation.box([0.02, 0.1, 0.02])]
    return (trimesh.boolean.union(boxes, engine="manifold") if union
            else trimesh.util.concatenate(boxes))


def test_parts_decompose_side_by_side_as_one_by_one(tmp_path, capsys):
    meshes = {"cup": _open_cup(sections=12), "cross": _boxes_crossing(union=True)}  # concave
    together = part_pieces(meshes, tmp_path / "a")
    assert capsys.readouterr().err == ""  # a library call is quiet
    for name, mesh in meshes.items():
        alone = convex_pieces(mesh, cache_dir=tmp_path / "b")
        assert len(together[name]) >= 2
        assert [p.vertices.tolist() for p in together[name]] == [p.vertices.tolist()
                                                                   for p in alone]
    with progress_shown():
        part_pieces(meshes, tmp_path / "c")
    assert "convex pieces" in capsys.readouterr().err


@pytest.mark.skipif(not (REAL / "mugs" / REAL_MUG).is_file(),
                    reason=f"no real meshes at {REAL} (set PARTWARP_REAL_DATA)")
def test_a_real_mug_imports_with_pieces_that_cover_it_and_leave_the_handle_open(tmp_path):
    mug = import_mesh(REAL / "mugs" / REAL_MUG, "mug", up="y", scale=0.18,
                      cache_dir=tmp_path)
    free = handle_gap_point(mug.parts["cup"].mesh, mug.parts["handle"].mesh)[None]
    for name, part in mug.parts.items():
        quality = collision_quality(part.mesh, part.pieces, free, samples=1500)
        assert quality.meets(min_coverage=0.99, max_excess_p95_m=4e-3), (name, quality)


def test_boxes_passing_through_each_other_are_united_first(tmp_path):
    cross = _boxes_crossing(union=False)  # watertight, but CoACD unremeshed crashes on it
    solid = closed_solid(cross)
    assert solid.is_watertight and np.isclose(solid.volume, _boxes_crossing(union=True).volume)
    pieces = convex_pieces(cross, cache_dir=tmp_path, **FAST_COACD)
    assert collision_quality(cross, pieces, samples=1000).meets(min_coverage=0.99,
                                                                max_excess_p95_m=1e-3)


def test_a_crash_of_coacd_is_survived_by_remeshing_first(tmp_path, monkeypatch):
    crash_unless_remeshing = ("import json, os, signal, sys\n"
                              "if json.loads(sys.argv[2])['preprocess_mode'] == 'off':\n"
                              "    os.kill(os.getpid(), signal.SIGSEGV)\n" + convex._COACD)
    monkeypatch.setattr(convex, "_COACD", crash_unless_remeshing)
    pieces = convex_pieces(trimesh.creation.box([0.02, 0.02, 0.02]), cache_dir=tmp_path,
                           preprocess_resolution=15, **FAST_COACD)
    assert len(pieces) == 1 and np.isclose(pieces[0].volume, 0.02 ** 3, rtol=0.05)
