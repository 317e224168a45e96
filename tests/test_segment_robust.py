"""The mug segmenter on meshes as users bring them: low-poly facets, duplicated faces, a handle
in its own shell, open cups; and a split that looks wrong is reported."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from partwarp.objects import FAMILIES
from partwarp.objects.plausible import segmentation_warnings
from partwarp.objects.segment import label_faces, segment_mesh, segment_stats

RADIUS, HEIGHT, WALL, FLOOR = 0.045, 0.095, 0.004, 0.006


def prism(bottom: float, top: float, z0: float, z1: float, sides: int) -> trimesh.Trimesh:
    """A solid with ``sides``-gon cross-sections (circumradius ``bottom`` to ``top``)."""
    angle = np.pi / sides + 2 * np.pi * np.arange(sides) / sides  # a face, not a corner, at +x
    ring = [np.column_stack([r * np.cos(angle), r * np.sin(angle), np.full(sides, z)])
            for r, z in ((bottom, z0), (top, z1))]
    return trimesh.convex.convex_hull(np.vstack(ring))


def low_poly_cup(sides: int, taper: float = 0.0) -> trimesh.Trimesh:
    bottom = RADIUS * (1 - taper)
    return trimesh.boolean.difference(
        [prism(bottom, RADIUS, 0.0, HEIGHT, sides),
         prism(bottom - WALL, RADIUS - WALL, FLOOR, HEIGHT + 0.01, sides)], engine="manifold")


def torus_handle(wall_radius: float) -> trimesh.Trimesh:
    """A round loop in the xz plane standing out of a wall at ``wall_radius`` (+x), its inner
    side buried in the wall."""
    major = 0.02
    loop = trimesh.creation.torus(major_radius=major, minor_radius=0.004, major_sections=32,
                                  minor_sections=12)
    loop.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    loop.apply_translation([wall_radius + major, 0.0, 0.55 * HEIGHT])
    return loop


def outside(mesh: trimesh.Trimesh, solid: trimesh.Trimesh) -> np.ndarray:
    """(F,) bool: faces of ``mesh`` whose centroid is off the surface of ``solid`` and not in it."""
    centers = mesh.triangles_center
    distance = trimesh.proximity.signed_distance(solid, centers)  # > 0 inside
    return distance < -1e-5


@pytest.mark.parametrize(("sides", "taper"), [(12, 0.0), (12, 0.2), (8, 0.0)])
def test_low_poly_cup_keeps_its_facets_and_its_handle_is_what_protrudes(sides, taper):
    cup = low_poly_cup(sides, taper)
    handle = torus_handle(RADIUS * (1 - taper / 2) * np.cos(np.pi / sides))
    mug = trimesh.boolean.union([cup, handle], engine="manifold")
    mask = label_faces(mug, "mug")
    truth = outside(mug, cup)
    area = mug.area_faces
    assert area[mask & ~truth].sum() <= 0.002 * area.sum()  # no wall facet is handle
    assert area[truth & ~mask].sum() <= 0.1 * area[truth].sum()  # the handle is found


def test_duplicated_faces_get_the_labels_of_their_originals():
    mug = trimesh.boolean.union([low_poly_cup(12), torus_handle(RADIUS * np.cos(np.pi / 12))],
                                engine="manifold")
    twice = trimesh.Trimesh(mug.vertices, np.vstack([mug.faces, mug.faces[:, ::-1]]),
                            process=False)  # a double-sided export: every face twice
    mask = label_faces(twice, "mug")
    once = label_faces(mug, "mug")
    half, area = len(mug.faces), mug.area_faces
    assert area[mask[:half] != mask[half:]].sum() <= 0.002 * area.sum()
    assert area[mask[:half] != once].sum() <= 0.002 * area.sum()


@pytest.mark.parametrize("cup_kind", ["no bottom", "open rim", "inner wall apart"])
def test_a_handle_in_its_own_shell_on_an_open_cup_is_found_whole(cup_kind):
    if cup_kind == "no bottom":  # a tube: no floor, both ends open
        cup = trimesh.creation.annulus(r_min=RADIUS - WALL, r_max=RADIUS, height=HEIGHT)
        cup.apply_translation([0, 0, HEIGHT / 2])
    elif cup_kind == "inner wall apart":  # outer and inner surfaces as two closed shells
        outer = trimesh.creation.cylinder(radius=RADIUS, height=HEIGHT, sections=64)
        inner = trimesh.creation.cylinder(radius=RADIUS - WALL, height=HEIGHT - FLOOR,
                                          sections=64)
        outer.apply_translation([0, 0, HEIGHT / 2])
        inner.apply_translation([0, 0, FLOOR + (HEIGHT - FLOOR) / 2])
        inner.invert()
        cup = trimesh.util.concatenate([outer, inner])
    else:  # a single-sided cup: one surface, open at the rim
        profile = np.array([[0.0, 0.0], [RADIUS, 0.0], [RADIUS, HEIGHT]])
        cup = trimesh.creation.revolve(profile, sections=48)
    handle = torus_handle(RADIUS)
    mug = trimesh.util.concatenate([cup, handle])  # two shells, the handle's ends in the wall
    mask = label_faces(mug, "mug")
    is_handle = np.r_[np.zeros(len(cup.faces), bool), np.ones(len(handle.faces), bool)]
    assert np.array_equal(mask, is_handle)


def test_several_components_of_a_handle_are_one_handle():
    handle = torus_handle(RADIUS)
    high = handle.triangles_center[:, 2] > 0.55 * HEIGHT  # two open halves, apart
    upper, lower = (handle.submesh([np.flatnonzero(f)], append=True) for f in (high, ~high))
    cup = low_poly_cup(48)
    mug = trimesh.util.concatenate([cup, upper, lower])
    mask = label_faces(mug, "mug")
    assert not mask[:len(cup.faces)].any() and mask[len(cup.faces):].all()
    stats = segment_stats(segment_mesh(mug, "mug"), "mug")
    assert stats.protruding_share > 0.8 and not segmentation_warnings(stats, "mug")


def test_a_split_that_took_a_wall_facet_for_a_handle_is_reported():
    mug = FAMILIES["mug"].sample("train", np.random.default_rng(0))
    right = segment_stats({k: p.mesh for k, p in mug.parts.items()}, "mug")
    assert not segmentation_warnings(right, "mug")
    cup = low_poly_cup(12)
    facet = np.abs(cup.face_normals[:, 0] - 1.0) < 1e-6  # the outer facet facing +x
    wrong = {"cup": cup.submesh([np.flatnonzero(~facet)], append=True),
             "handle": cup.submesh([np.flatnonzero(facet)], append=True)}
    lines = segmentation_warnings(segment_stats(wrong, "mug"), "mug")
    assert any("protruding share" in line for line in lines)
