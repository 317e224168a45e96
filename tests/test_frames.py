"""Task frames measured on meshes: on built-in objects they agree with the frames the objects'
parameters give, on real meshes they are where a peg or a bowl can go."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

from partwarp.geometry import line_distance, make_pose, transform_points, yaw_matrix
from partwarp.objects import MugParams, get_family
from partwarp.objects.base import PartObject
from partwarp.objects.frames import measure_frames
from partwarp.tasks import get_task

REAL = Path(os.environ.get("PARTWARP_REAL_MESHES",
                           Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"))
_skip_without_real = pytest.mark.skipif(
    not REAL.is_dir(), reason=f"no real meshes at {REAL} (set PARTWARP_REAL_MESHES to the "
    "folder of mugs/, racks/, ...)")


def needs_real(test):
    """A test on the real meshes: skipped without them, slow (it imports every one)."""
    return pytest.mark.slow(_skip_without_real(test))


def _measured(obj: PartObject) -> tuple[dict, dict]:
    return measure_frames(obj.category, {name: p.mesh for name, p in obj.parts.items()})


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b),
                                              -1.0, 1.0))))


def _assert_frame(measured: np.ndarray, analytic: np.ndarray, mm: float, degrees: float) -> None:
    assert np.linalg.norm(measured[:3, 3] - analytic[:3, 3]) < mm * 1e-3
    assert _angle_deg(measured[:3, 2], analytic[:3, 2]) < degrees


@pytest.mark.parametrize(("dist", "seed", "yaw"), [("train", 0, 0.0), ("wide", 1, 0.0),
                                                   ("wide", 3, 2.1)])
def test_a_mugs_rim_and_handle_hole_are_found_from_its_meshes(dist, seed, yaw):
    built = get_family("mug").sample(dist, np.random.default_rng(seed))
    mug = built.transformed(make_pose(yaw_matrix(yaw)))  # the handle at any azimuth
    frames, sizes = _measured(mug)
    p = MugParams(**built.params)
    for name in ("rim", "handle_top", "handle_bottom"):
        _assert_frame(frames[name], mug.frames[name], 1.0, 1.0)
    for name in ("rim_radius", "rim_inner_radius", "cup_height"):
        assert sizes[name] == pytest.approx(mug.sizes[name], abs=5e-4)
    assert sizes["handle_thickness"] == pytest.approx(p.handle_thickness, abs=5e-4)
    # the hole runs from the wall to the handle's inner surface, reach - thickness at
    # mid-height (the built-in frame takes reach - 1.5 thickness, so it sits a quarter of the
    # thickness nearer the wall): its middle, on the analytic frame's axis and height
    zc = p.handle_center * p.cup_height
    width = p.handle_reach - p.handle_thickness
    middle = transform_points(make_pose(yaw_matrix(yaw)),
                              np.array([[float(p.wall_radius(zc)) + width / 2, 0.0, zc]]))[0]
    opening = frames["handle_opening"]
    assert np.linalg.norm(opening[:3, 3] - middle) < 1e-3
    assert _angle_deg(opening[:3, 2], mug.frames["handle_opening"][:3, 2]) < 1.0
    assert np.allclose(opening[:3, 0], mug.frames["handle_opening"][:3, 0], atol=0.02)  # to cup
    assert sizes["handle_opening_width"] == pytest.approx(width, abs=1e-3)
    # the height is the free vertical chord through the centre: cast rays up and down
    hits = [trimesh.ray.ray_triangle.RayMeshIntersector(mug.parts["handle"].mesh)
            .intersects_location([opening[:3, 3]], [direction])[0] for direction in
            ([0, 0, 1.0], [0, 0, -1.0])]
    chord = sum(np.linalg.norm(h - opening[:3, 3], axis=1).min() for h in hits)
    assert sizes["handle_opening_height"] == pytest.approx(chord, abs=1e-3)


def test_a_handle_without_a_hole_gets_no_opening_but_the_mug_keeps_its_rim():
    mug = get_family("mug").sample("train", np.random.default_rng(2))
    cup = mug.parts["cup"].mesh
    stub = trimesh.creation.box([0.02, 0.01, 0.03])  # a solid lug on the wall
    stub.apply_translation([float(cup.vertices[:, 0].max()) + 0.008, 0.0, 0.05])
    frames, sizes = measure_frames("mug", {"cup": cup, "handle": stub})
    assert "handle_opening" not in frames and "handle_opening_width" not in sizes
    assert "rim" in frames and sizes["rim_radius"] == pytest.approx(mug.sizes["rim_radius"],
                                                                    abs=5e-4)


def test_a_mesh_too_unlike_its_kind_gets_no_frames_and_a_warning():
    ring = trimesh.creation.torus(0.05, 0.01)  # a "bowl" with nothing near its axis
    ring.apply_translation([0.0, 0.0, 0.01])
    with pytest.warns(UserWarning, match="task frames of this bowl could not be measured"):
        assert measure_frames("bowl", {"bowl": ring}) == ({}, {})


RACK = (("peg_base", "peg_tip", "trunk_top"),
                 ("peg_radius", "peg_length", "trunk_radius", "trunk_height"), 5e-4)
BOWL = (("base", "rim", "inside_bottom"), ("rim_radius", "outer_radius", "height", "foot_radius"),
        1e-3)


@pytest.mark.parametrize(("family", "dist", "seed", "expected"), [
    ("rack", "train", 0, RACK), ("rack", "wide", 2, RACK),
    ("rack", "narrow", 1, RACK), ("bowl", "train", 0, BOWL), ("bowl", "wide", 1, BOWL)])
def test_a_racks_peg_and_a_bowls_rim_are_found_from_their_meshes(family, dist, seed, expected):
    obj = get_family(family).sample(dist, np.random.default_rng(seed))
    frames, sizes = _measured(obj)
    frame_names, size_names, size_tolerance = expected
    for name in frame_names:
        _assert_frame(frames[name], obj.frames[name], 1.0, 1.0)
    for name in size_names:
        assert sizes[name] == pytest.approx(obj.sizes[name], abs=size_tolerance)


def test_a_teapots_spout_lid_and_handle_are_found_from_its_meshes():
    teapot = get_family("teapot").sample("train", np.random.default_rng(1))
    frames, sizes = _measured(teapot)
    assert set(frames) == set(teapot.frames)
    for name in ("spout_tip", "spout_base", "lid_knob", "top"):
        _assert_frame(frames[name], teapot.frames[name], 2.0, 5.0)
    for name in ("handle_top", "handle_bottom"):
        _assert_frame(frames[name], teapot.frames[name], 2.0, 1.0)
    # the hole's middle: on the built-in frame's axis, a quarter thickness farther out
    opening, analytic = frames["handle_opening"], teapot.frames["handle_opening"]
    assert _angle_deg(opening[:3, 2], analytic[:3, 2]) < 1.0
    assert line_distance(opening[None, :3, 3], analytic[:3, 3], analytic[:3, 0])[0] < 2e-3
    for name in ("body_radius", "body_height"):
        assert sizes[name] == pytest.approx(teapot.sizes[name], abs=5e-4)


# ---------------------------------------------------------------------------------------------
# Real meshes


@pytest.fixture(scope="module")
def real_mugs():
    from partwarp.objects.importing import load_objects

    # up detected: one ShapeNet mug of the set is modelled upside down (-y up)
    return load_objects(REAL / "mugs", "mug", scale=0.18, collision=False)


@pytest.fixture(scope="module")
def real_racks():
    from partwarp.objects.importing import load_objects

    return load_objects(REAL / "racks", "rack", up="z", scale=0.3, collision=False)


@needs_real
def test_every_real_mugs_hole_centre_is_clear_of_the_handle_and_the_cup(real_mugs):
    for mug in real_mugs:
        opening = mug.frames["handle_opening"]
        center, axis = opening[:3, 3], opening[:3, 2]
        assert abs(axis[2]) < 0.05, mug.params  # the hole's axis is horizontal
        for name in ("cup", "handle"):
            points = trimesh.sample.sample_surface(mug.parts[name].mesh, 20000, seed=0)[0]
            clearance = np.linalg.norm(points - center, axis=1).min()
            assert clearance > 0.25 * mug.sizes["handle_opening_width"], (mug.params, name)
        rim = mug.frames["rim"][:3, 3]
        assert np.linalg.norm(center[:2] - rim[:2]) > mug.sizes["rim_radius"], mug.params
        assert 0 < center[2] < mug.sizes["cup_height"]


@needs_real
def test_a_real_peg_goes_through_a_real_handle_exactly_when_the_pair_is_solvable(real_mugs,
                                                                                 real_racks):
    """The expert hangs the mug centred on the peg: on pairs the task calls solvable the
    mug's surface stays clear of the peg by nearly the 2 mm asked, on the others it does not
    have much more room than that."""
    task = get_task("mug-on-rack")
    verdicts = set()
    for mug in real_mugs:
        points = trimesh.sample.sample_surface(mug.mesh(), 20000, seed=0)[0]
        for rack in real_racks:
            placed = transform_points(task.expert_pose(mug, rack), points)
            base, tip = rack.frames["peg_base"][:3, 3], rack.frames["peg_tip"][:3, 3]
            along = (placed - base) @ (tip - base) / np.linalg.norm(tip - base)
            beside = placed[(along > 0) & (along < np.linalg.norm(tip - base))]
            room = line_distance(beside, base, tip - base).min() - rack.sizes["peg_radius"]
            solvable = task.solvable(mug, rack)
            verdicts.add(solvable)
            assert room > 1.5e-3 if solvable else room < 3e-3, (mug.params, rack.params, room)
    assert verdicts == {True, False}  # the set has pairs of both kinds


@needs_real
def test_real_bowls_and_kettles_get_their_frames():
    from partwarp.objects.importing import load_objects, load_part_folder

    for bowl in load_objects(REAL / "bowls", "bowl", up="y", scale=0.22, collision=False):
        assert bowl.sizes["outer_radius"] >= bowl.sizes["rim_radius"] > 0.5 * bowl.sizes[
            "outer_radius"]
        assert bowl.frames["rim"][2, 3] == pytest.approx(bowl.sizes["height"])
        assert 0 <= bowl.frames["inside_bottom"][2, 3] < 0.5 * bowl.sizes["height"]
    for folder in sorted((REAL / "kettles").iterdir()):
        kettle = load_part_folder(folder, "teapot", up="y", scale=0.3, collision=False)
        assert set(kettle.frames) == set(get_family("teapot").sample("train", 0).frames)
        body = kettle.frames["top"][:2, 3]
        spout, handle = kettle.frames["spout_tip"][:3, 3], kettle.frames["handle_opening"][:3, 3]
        # spout and handle on opposite sides of the body, the spout pointing away from it
        assert (spout[:2] - body) @ (handle[:2] - body) < 0
        assert (spout[:2] - body) @ kettle.frames["spout_tip"][:2, 2] > 0
