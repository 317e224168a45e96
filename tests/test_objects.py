"""Procedural families: valid, watertight, attached, covered by their collision pieces, seeded."""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull, cKDTree

from partwarp.objects import FAMILIES, BowlParams, MugParams, RackParams, get_family
from partwarp.objects.base import PartObject

# Seeds per distribution. The draws cover each parameter's range, where a family's parts stop
# being watertight or come off at the ends: 50 cover a wide (or narrow) range; each train range
# lies inside the wide one and is at most 0.4 as long (some are fixed), so 20 draws sample it
# more densely than 50 sample the wide one
SEEDS = {"train": 20, "wide": 50, "narrow": 50}


def _cases(slow: frozenset = frozenset()) -> list:
    """(family, distribution) parameters; with --dist loadgroup one worker runs a family's tests
    and builds their objects once."""
    return [pytest.param(family, dist, marks=[_group(family)] + [pytest.mark.slow] * (
        (family, dist) in slow)) for family in FAMILIES for dist in FAMILIES[family].distributions]


def _group(family: str) -> pytest.MarkDecorator:
    return pytest.mark.xdist_group(f"objects-{family}")


# (host part, attached part, frames whose origins sit on the host's surface where they join)
ATTACHMENTS = {
    "mug": [("cup", "handle", ("handle_top", "handle_bottom"))],
    "rack": [("trunk", "branch", ("peg_base",))],
    "bowl": [],
    "teapot": [("body", "spout", ()), ("body", "handle", ("handle_top", "handle_bottom")),
               ("body", "lid", ())],
    "watering_can": [("body", "spout", ()),
                     ("body", "handle", ("handle_top", "handle_bottom"))],
}


@cache
def objects(family: str, dist: str) -> tuple[PartObject, ...]:
    return tuple(get_family(family).sample_many(dist, SEEDS[dist], seed=1234))


@pytest.mark.parametrize(("family", "dist"), _cases(slow=frozenset({("teapot", "wide"),
                                                                     ("watering_can", "wide")})))
def test_every_seed_gives_valid_attached_objects_in_range(family, dist):
    """Every part a watertight solid with convex pieces, parameters in their documented ranges,
    and attached parts running into their host without a gap but not grossly inside it."""
    ranges = FAMILIES[family].distributions[dist]
    for obj in objects(family, dist):
        assert obj.part_names == FAMILIES[family].part_names
        for key, r in ranges.items():
            assert r.contains(obj.params[key]), f"{family}/{dist} {key}={obj.params[key]}"
        for name, part in obj.parts.items():
            assert part.mesh.is_watertight, f"{family}/{dist} {name} not watertight"
            assert part.mesh.volume > 1e-7, f"{family}/{dist} {name} has no volume"
            assert part.pieces, f"{name} has no collision pieces"
            for piece in part.pieces:
                assert piece.is_watertight and _is_convex(piece), f"{name} piece not convex"
        for host, attached, joints in ATTACHMENTS[family]:
            _assert_attached(obj, host, attached, joints)


def _is_convex(mesh: trimesh.Trimesh) -> bool:
    """A watertight mesh is convex iff it encloses as much volume as the hull of its vertices."""
    hull = ConvexHull(mesh.vertices)
    return mesh.volume > 0 and abs(hull.volume - mesh.volume) <= 1e-6 * hull.volume


def _assert_attached(obj: PartObject, host: str, attached: str, joints: tuple[str, ...]):
    a, b = obj.parts[host].mesh, obj.parts[attached].mesh
    shared = trimesh.boolean.intersection([a, b]).volume
    if attached == "lid":  # the lid rests on the body's flat top: touching faces, no overlap
        assert abs(b.bounds[0, 2] - a.bounds[1, 2]) < 1e-3 and shared < 0.01 * b.volume
        return
    # Anchored ends: the attached part runs into its host (no gap) but mostly stays outside.
    assert 0 < shared < 0.45 * min(a.volume, b.volume), (
        f"{obj.category}: {attached} shares {shared / b.volume:.0%} of its volume with {host}")
    if joints:
        origins = np.array([obj.frames[j][:3, 3] for j in joints])
        gap = _surface_distance(a, origins)
        assert gap.max() < 1e-3, f"{attached} joint {gap.max() * 1e3:.2f} mm off {host}"


def _surface_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Distance from a few points to a mesh's surface, exactly: to the nearest point of every
    triangle (for two points, cheaper than the rtree trimesh.proximity builds per mesh)."""
    triangles = np.tile(mesh.triangles, (len(points), 1, 1))
    repeated = np.repeat(points, len(mesh.faces), axis=0)
    nearest = trimesh.triangles.closest_point(triangles, repeated)
    return np.linalg.norm(nearest - repeated, axis=1).reshape(len(points), -1).min(axis=1)


def _distance_to_pieces(points: np.ndarray, pieces) -> np.ndarray:
    """Distance from points to the union of convex pieces: 0 inside one, else an upper bound
    (the nearest of dense samples on the pieces' surfaces), so coverage is never overstated."""
    outside = np.ones(len(points), dtype=bool)
    for piece in pieces:
        normals = piece.face_normals
        offsets = np.einsum("ij,ij->i", normals, piece.triangles[:, 0])
        outside &= ~np.all(points @ normals.T - offsets <= 1e-6, axis=1)
    samples = np.vstack([trimesh.sample.sample_surface_even(q, 2000, seed=0)[0]
                         for q in pieces])
    dist = np.zeros(len(points))
    dist[outside] = cKDTree(samples).query(points[outside])[0]
    return dist


@pytest.mark.parametrize(("family", "dist"), _cases())
def test_collision_pieces_cover_the_part(family, dist):
    rng = np.random.default_rng(0)
    for obj in objects(family, dist)[:4]:
        for name, part in obj.parts.items():
            points = trimesh.sample.sample_surface(part.mesh, 400, seed=rng)[0]
            covered = (_distance_to_pieces(points, part.pieces) <= 2e-3).mean()
            assert covered >= 0.95, f"{family}/{dist} {name}: pieces cover {covered:.1%}"


@pytest.mark.parametrize("family", [pytest.param(f, marks=_group(f)) for f in FAMILIES])
def test_wide_goes_outside_train(family):
    train = FAMILIES[family].distributions["train"]
    defaults = {f.name: f.default for f in dataclasses.fields(FAMILIES[family].params_type)}
    outside = 0
    for obj in objects(family, "wide"):
        out = [k for k, v in obj.params.items()
               if not (train[k].contains(v) if k in train else np.isclose(v, defaults[k]))]
        outside += bool(out)
    seeds = SEEDS["wide"]
    assert outside >= 0.8 * seeds, f"only {outside}/{seeds} wide {family}s leave train"


@_group("mug")
def test_mug_geometry_matches_its_parameters():
    for obj in objects("mug", "wide")[:10]:
        p = MugParams(**obj.params)
        lo, hi = obj.parts["cup"].mesh.bounds
        assert hi[2] == pytest.approx(p.cup_height, abs=1e-9)
        assert hi[0] == pytest.approx(p.cup_radius, rel=0.01)
        top, bottom = p.handle_heights()
        outermost = obj.parts["handle"].mesh.bounds[1, 0]
        wall = p.wall_radius(np.linspace(bottom, top, 50))
        assert wall.min() + p.handle_reach - 1e-3 < outermost < wall.max() + p.handle_reach


@_group("mug")
def test_handle_opening_frame_runs_through_the_hole():
    for obj in objects("mug", "wide")[:10]:
        frame = obj.frames["handle_opening"]
        origin, axis = frame[:3, 3], frame[:3, 2]
        mesh = obj.mesh()
        locations, _, _ = mesh.ray.intersects_location([origin - 0.05 * axis], [axis])
        assert len(locations) == 0, "the axis through the handle's hole hits the mug"
        # and the hole is closed: a ray sideways from the centre hits the handle
        hit = obj.parts["handle"].mesh.ray.intersects_any([origin], [[1.0, 0.0, 0.0]])
        assert hit.all()


@_group("rack")
def test_rack_peg_frames_follow_the_branch():
    for obj in objects("rack", "wide")[:10]:
        p = RackParams(**obj.params)
        base, tip = obj.frames["peg_base"], obj.frames["peg_tip"]
        assert np.allclose(base[:3, 2], p.peg_axis()) and np.allclose(tip[:3, 2], p.peg_axis())
        assert np.linalg.norm(tip[:3, 3] - base[:3, 3]) == pytest.approx(p.peg_length)
        d = trimesh.proximity.closest_point(obj.parts["branch"].mesh, [tip[:3, 3]])[1]
        assert d[0] < 1e-6, "peg tip frame is not on the branch's end"


@_group("rack")
def test_narrow_racks_have_steep_pegs_close_to_the_trunk():
    for obj in objects("rack", "narrow"):
        assert obj.params["peg_angle"] >= 50
        tip = obj.frames["peg_tip"][:3, 3]
        assert np.hypot(tip[0], tip[1]) < 0.085  # the tip stands less than 8.5 cm off the axis


@_group("teapot")
def test_bowl_and_spout_frames():
    for obj in objects("bowl", "wide")[:5]:
        p = BowlParams(**obj.params)
        _, hi = obj.parts["bowl"].mesh.bounds
        assert hi[2] == pytest.approx(obj.frames["rim"][2, 3], abs=1e-9)
        assert obj.sizes["rim_radius"] == p.radius
    for obj in objects("teapot", "wide")[:5]:
        tip = obj.frames["spout_tip"][:3, 3]
        d = trimesh.proximity.closest_point(obj.parts["spout"].mesh, [tip])[1]
        assert d[0] < 1e-6 and obj.frames["spout_tip"][2, 2] > 0  # pours upward-outward


def test_same_seed_same_object_and_series_is_prefix_stable():
    fam = get_family("teapot")
    a, b = fam.sample_many("wide", 3, seed=7), fam.sample_many("wide", 5, seed=7)
    for x, y in zip(a, b[:3], strict=True):
        for name in x.parts:
            assert np.array_equal(x.parts[name].mesh.vertices, y.parts[name].mesh.vertices)
    assert not np.array_equal(a[0].parts["body"].mesh.vertices, a[1].parts["body"].mesh.vertices)


@_group("mug")
def test_sampled_points_lie_on_parts_and_follow_area():
    obj = objects("mug", "train")[0]
    clouds = obj.sample_points(3000, np.random.default_rng(5))
    again = obj.sample_points(3000, np.random.default_rng(5))
    assert sum(len(c) for c in clouds.values()) == 3000
    areas = {n: p.mesh.area for n, p in obj.parts.items()}
    for name, cloud in clouds.items():
        assert np.array_equal(cloud, again[name])
        assert len(cloud) / 3000 == pytest.approx(areas[name] / sum(areas.values()), abs=1e-3)
        d = trimesh.proximity.closest_point(obj.parts[name].mesh, cloud[:200])[1]
        assert d.max() < 1e-9


@pytest.mark.parametrize(("build", "params", "message"), [
    ("mug", {"cup_radius": -0.04}, "cup_radius"),
    ("mug", {"cup_radius": float("nan")}, "cup_radius"),
    ("mug", {"handle_reach": 0.01, "handle_thickness": 0.01}, "cannot reach"),
    ("mug", {"handle_center": 0.9}, "outside the cup"),
    ("rack", {"peg_radius": 0.02}, "peg_radius"),
    ("rack", {"peg_height": 1.5}, "off the trunk"),
    ("bowl", {"wall": 0.03}, "too thick"),
    ("teapot", {"spout_tip_radius": 0.05}, "tip radius"),
    ("teapot", {"handle_top": 0.2}, "handle attachments"),
    ("watering_can", {"body_radius": 0.0}, "body_radius"),
])
def test_impossible_parameters_are_refused_by_name(build, params, message):
    family = get_family(build)
    with pytest.raises(ValueError, match=message):
        family.build(family.params_type(**params))


def test_unknown_family_and_distribution_are_named():
    with pytest.raises(ValueError, match="unknown object family 'cat'.*mug"):
        get_family("cat")
    with pytest.raises(ValueError, match="unknown distribution 'huge'"):
        get_family("mug").sample("huge", np.random.default_rng(0))


def test_sample_takes_a_seed_or_a_generator_alike():
    mugs = get_family("mug")
    by_seed = mugs.sample("train", rng=3)
    assert by_seed.params == mugs.sample("train", np.random.default_rng(3)).params
    with pytest.raises(TypeError, match="rng must be a numpy Generator, an integer seed or None"):
        mugs.sample("train", rng=0.5)
