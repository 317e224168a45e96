"""Skill transfer claims: a demonstration taught once places the same objects anywhere, the
handle-on-peg relation is the one kept, and parts carry the skill to a mug whose handle moved."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from partwarp.fileformat import read_npz, write_npz
from partwarp.geometry import (
    invert_pose,
    line_distance,
    make_pose,
    nearest_distances,
    transform_points,
    yaw_matrix,
)
from partwarp.objects import MugParams, build_mug, get_family
from partwarp.skill import (
    Demonstration,
    DemonstrationFileError,
    Skill,
    SkillFileError,
    learn_skill,
    load_rndf,
    transfer,
)
from partwarp.skill.interaction import Contact, parent_surface_points, surface_points
from partwarp.skill.placement import (
    RESTING_M,
    SETTLE_STANDOFF_M,
    Clearance,
    ends_resting,
    fit_placement,
    free_travel,
    relative_pose_error,
    settle,
)
from partwarp.skill.selection import describe, select_relations
from partwarp.tasks import get_task
from partwarp.warp import ShapeModel

hang_mug = get_task("mug-on-rack").demonstrate
bowl_on_mug = get_task("bowl-on-mug").demonstrate

pytestmark = pytest.mark.xdist_group("skill")  # one worker sets the module's fixtures up


def _pose(yaw: float, x: float, y: float) -> np.ndarray:
    return make_pose(yaw_matrix(yaw), [x, y, 0.0])


@pytest.fixture(scope="module")
def objects():
    return get_family("mug").sample_many("train", 5, 0), get_family("rack").sample_many(
        "train", 5, 0)


@pytest.fixture(scope="module")
def models(objects, trainer):
    rng = np.random.default_rng(0)
    return tuple(trainer(objs, rng, n_points=1000, cpd_points=200) for objs in objects)


@pytest.fixture(scope="module")
def demo(objects):
    mugs, racks = objects
    return hang_mug(mugs[1], racks[1], _pose(0.5, 0.0, -0.3), _pose(2.0, 0.1, 0.2),
                    np.random.default_rng(1))


@pytest.fixture(scope="module")
def skills(demo, models):
    return {m: learn_skill(demo, *models, method=m, rng=0) for m in ("psw", "iw")}


def _peg_distance(point: np.ndarray, rack_frames: dict) -> float:
    """Distance of a point to the peg's axis (m)."""
    base, tip = rack_frames["peg_base"][:3, 3], rack_frames["peg_tip"][:3, 3]
    return float(line_distance(point, base, tip - base)[0])


def test_expert_hangs_the_mug_on_the_peg_clear_of_rack(objects, demo):
    mugs, racks = objects
    mug = mugs[1].transformed(demo.transform @ _pose(0.5, 0.0, -0.3))
    rack = racks[1].transformed(_pose(2.0, 0.1, 0.2))
    assert _peg_distance(mug.frames["handle_opening"][:3, 3], rack.frames) < 0.003
    mug_pts, rack_pts = (o.sample_part_points(4000, np.random.default_rng(0)) for o in (mug, rack))
    for part in ("cup", "handle"):
        for other in ("trunk", "branch"):
            assert nearest_distances(mug_pts[part], rack_pts[other]).min() > 0.001


def test_bowl_rests_centred_on_the_rim():
    bowl = get_family("bowl").sample("train", np.random.default_rng(0))
    mug = get_family("mug").sample("train", np.random.default_rng(1))
    d = bowl_on_mug(bowl, mug, _pose(0.0, 0.0, -0.3), _pose(1.0, 0.2, 0.1),
                    np.random.default_rng(0))
    placed = transform_points(d.transform, d.child["bowl"])
    rim = transform_points(_pose(1.0, 0.2, 0.1), mug.frames["rim"][:3, 3][None])[0]
    assert np.allclose(placed[:, :2].mean(axis=0), rim[:2], atol=0.003)
    below = placed[placed[:, 2] < rim[2]]
    assert len(below) > 0  # it sits in the rim, not hovering over it
    assert np.linalg.norm(below[:, :2] - rim[:2], axis=1).max() < mug.sizes["rim_radius"] + 1e-3


def _box_points(centre, half, n: int = 4000) -> np.ndarray:
    import trimesh

    return trimesh.creation.box(extents=2 * np.asarray(half)).sample(n, seed=0) + centre


def test_settle_releases_a_sunk_child_just_short_of_first_contact_and_leaves_a_clear_way_alone():
    parent = _box_points([0.0, 0.0, 0.05], [0.05, 0.05, 0.05])  # top face at z = 0.1
    sunk = _box_points([0.0, 0.0, 0.11], [0.03, 0.03, 0.02])  # bottom 1 cm into the parent
    placement = make_pose(None, [0.0, 0.0, 0.0])
    settled, stop = settle(placement, sunk, parent, np.array([0.0, 0.0, -1.0]))
    # released the stand-off before touching
    assert stop == pytest.approx(0.01 + SETTLE_STANDOFF_M, abs=0.002)
    assert settled[2, 3] == pytest.approx(stop)
    deep = sunk - [0.0, 0.0, 0.05]  # 6 cm in, as raw placements of narrow bowls come
    assert settle(placement, deep, parent, np.array([0.0, 0.0, -1.0]))[1] == pytest.approx(
        0.06 + SETTLE_STANDOFF_M, abs=0.002)
    beside = sunk + [0.2, 0.0, 0.0]  # nothing in its way
    assert settle(placement, beside, parent, np.array([0.0, 0.0, -1.0]))[1] == 0.0
    # parent points behind the child are not in its way: lifting off, it is free
    above = sunk + [0.0, 0.0, 0.02]
    assert free_travel(above, parent, np.array([0.0, 0.0, 1.0]), 0.03) == 0.03


def test_a_handle_round_a_peg_slides_along_it_until_the_trunk():
    rng = np.random.default_rng(0)
    angle, along = rng.uniform(0, 2 * np.pi, 3000), rng.uniform(0.0, 0.1, 3000)
    peg = np.column_stack([0.006 * np.cos(angle), 0.006 * np.sin(angle), along])
    trunk = _box_points([0.0, 0.0, -0.005], [0.03, 0.03, 0.005])  # its face at z = 0
    # a handle 0.5 mm clear of the peg, 8 cm out: closer than the points' sideways width
    ring = np.column_stack([0.0065 * np.cos(angle[:500]), 0.0065 * np.sin(angle[:500]),
                            0.08 + 0.01 * rng.random(500)])
    towards_trunk = np.array([0.0, 0.0, -1.0])
    assert free_travel(ring, peg, towards_trunk, 0.05) == 0.05
    assert free_travel(ring, np.concatenate([peg, trunk]), towards_trunk, 0.1) == pytest.approx(
        0.08, abs=0.002)


def test_clearance_moves_a_handle_pulled_against_its_peg_back_round_it():
    rng = np.random.default_rng(0)
    angle, along = rng.uniform(0, 2 * np.pi, 600), rng.uniform(-0.01, 0.01, 600)
    peg = np.column_stack([0.004 * np.cos(angle), along, 0.004 * np.sin(angle)])  # along y
    hole = np.column_stack([0.010 * np.cos(angle), along / 2, 0.010 * np.sin(angle)])
    gaps = np.full(len(peg), 0.006)  # the demonstration hung the hole centred on the peg
    # the relation's points put the hole 4 mm to the side: 2 mm clear on one side
    off = make_pose(None, [0.004, 0.0, 0.0])
    relation = (hole[:50], transform_points(off, hole[:50]))
    observed, targets = {"handle": hole}, {"handle": transform_points(off, hole)}
    shifts = [np.linalg.norm(fit_placement(observed, targets, [relation], [off], rng,
                                           clearance=clearance).transform[:3, 3])
              for clearance in (None, Clearance(hole, peg, gaps))]
    assert shifts[0] == pytest.approx(0.004, abs=2e-4)
    assert shifts[1] < 0.0025, shifts  # measured 1.9 mm
    # parent points at least their gaps away are left alone
    assert len(Clearance(hole, peg, gaps).matches(np.eye(4))[0]) == 0


def test_the_settle_decision_is_the_same_for_every_demonstration():
    rng = np.random.default_rng(3)
    clearances = []
    for i in range(8):
        mug = get_family("mug").sample("train", np.random.default_rng([7, i]))
        rack = get_family("rack").sample("train", np.random.default_rng([8, i]))
        bowl = get_family("bowl").sample("train", np.random.default_rng([9, i]))
        clearances.append(min(mug.sizes["handle_opening_width"],
                              mug.sizes["handle_opening_height"]) / 2 - rack.sizes["peg_radius"])
        for d, rests in ((hang_mug(mug, rack, _pose(0.5, 0.0, -0.3), _pose(2.0, 0.1, 0.2), rng),
                          False),
                         (bowl_on_mug(bowl, mug, _pose(0.0, 0.0, -0.3), _pose(1.0, 0.2, 0.1),
                                      rng), True)):
            final = transform_points(d.transform, np.concatenate(list(d.child.values())))
            parent = np.concatenate(list(d.parent.values()))
            assert ends_resting(final, parent, np.asarray(d.approach)) is rests, (i, d.info)
    assert min(clearances) < 0.002  # handles that fit the peg closer than the points' width


def test_a_hung_mug_does_not_settle_and_a_set_down_bowl_does(skills):
    assert not skills["psw"].settle and not skills["iw"].settle  # it could slide on the peg
    bowl = get_family("bowl").sample("train", np.random.default_rng(0))
    mug = get_family("mug").sample("train", np.random.default_rng(1))
    d = bowl_on_mug(bowl, mug, _pose(0.0, 0.0, -0.3), _pose(1.0, 0.2, 0.1),
                    np.random.default_rng(0))
    final = transform_points(d.transform, np.concatenate(list(d.child.values())))
    parent = np.concatenate(list(d.parent.values()))
    assert free_travel(final, parent, np.asarray(d.approach), 0.03) <= RESTING_M


def test_pairs_without_contact_are_recorded_and_skipped(skills):
    skill = skills["psw"]
    assert ("handle", "trunk") in skill.skipped
    assert all(pair not in skill.interactions for pair in skill.skipped)


def test_relation_selection_keeps_handle_on_branch(skills):
    assert ("handle", "branch") in skills["psw"].relations
    assert skills["iw"].relations == (("whole", "whole"),)


UP, DOWN_AND_OUT, OUT, IN = ([0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [1.0, 0.0, 0.0],
                             [-1.0, 0.0, 0.0])
BOWL = (("bowl", "cup"), ("bowl", "handle"))  # one child part near two parent parts
MUG = (("cup", "branch"), ("handle", "branch"))  # two child parts about one parent part


@pytest.mark.parametrize(("pairs", "scores", "contacts", "chosen"), [
    # bowl on mug as measured: self-transfers cannot tell the sets apart; the mug's handle,
    # 11-13 mm below the bowl, on the same side as the rim, never touched it, so its relation is
    # no candidate whatever it scores, and the one pair left needs no scoring
    (BOWL, {(0,): 3.07, (1,): 3.76, (0, 1): 3.18}, ((0.0003, UP), (0.0127, DOWN_AND_OUT)), (0,)),
    (BOWL, {(0,): 4.09, (1,): 3.37, (0, 1): 3.94}, ((0.0003, UP), (0.0113, UP)), (0,)),
    # a seed-0 bowl whose rim contact came out sideways, opposite the handle's side (14.6 mm
    # off): the handle is another parent part, it does not hold the rim from the other side
    (BOWL, {(0,): 3.68, (1,): 3.67, (0, 1): 3.74},
     ((0.00023, [-0.378, -0.897, 0.229]), (0.0146, [-0.052, 0.996, -0.071])), (0,)),
    # mug on rack: the peg lies between the cup's wall and the handle, and both hold it, even
    # with the wall five times as far as the handle
    (MUG, {(0,): 3.99, (1,): 0.97, (0, 1): 1.36}, ((0.0104, IN), (0.0011, OUT)), (0, 1)),
    (MUG, {(0,): 4.16, (1,): 1.56, (0, 1): 1.58}, ((0.0051, IN), (0.0046, OUT)), (0, 1)),
    # held over a mug to pour, the child touches nothing (as a watering can's spout and body,
    # 1.45 times as far): only the closest pair places it, whatever the scores
    ((("spout", "cup"), ("body", "cup")), {(0,): 1.0, (1,): 3.0, (0, 1): 1.1},
     ((0.0285, UP), (0.0413, UP)), (0,)),
])
def test_relation_selection_keeps_every_relation_that_holds_the_child(pairs, scores, contacts,
                                                                      chosen):
    contact = {p: Contact(gap, np.asarray(side)) for p, (gap, side) in zip(pairs, contacts,
                                                                           strict=True)}
    named = {tuple(pairs[i] for i in key): v for key, v in scores.items()}
    relations, weights, tried = select_relations(pairs, named.__getitem__, contact)
    assert relations == tuple(pairs[i] for i in chosen)
    if chosen == (0,):  # the only candidate: nothing to score
        assert weights == (1.0,) and tried == {}
    else:  # each relation scored alone, weighed by the inverse of its squared score
        assert tried == {(p,): named[(p,)] for p in relations}
        inverse = np.array([named[(p,)] for p in relations]) ** -2.0
        np.testing.assert_allclose(weights, inverse / inverse.sum())
        assert weights[1] > 0.85  # the handle's, four times as precise as the wall's


def test_relation_weights_change_with_the_scores_by_degrees():
    contact = {MUG[0]: Contact(0.0051, np.asarray(IN)), MUG[1]: Contact(0.0046, np.asarray(OUT))}
    handle = [select_relations(MUG, {(MUG[0],): 2.0, (MUG[1],): h}.__getitem__, contact)[1][1]
              for h in (1.25, 1.3, 1.35, 1.4, 1.45, 2.0)]
    # where the score ratio once crossed a tolerance (1.5) and dropped the wall, the weights
    # just slide
    assert all(a > b for a, b in zip(handle, handle[1:], strict=False))
    assert np.max(np.abs(np.diff(handle[:5]))) < 0.03
    assert handle[-1] == pytest.approx(0.5)
    assert describe(MUG, (0.25, 0.75)) == "cup-branch 0.25 + handle-branch 0.75"
    assert describe(MUG[:1], (1.0,)) == describe(MUG[:1]) == "cup-branch"


def _peg_model() -> ShapeModel:
    """A 10 cm peg, 6 mm thick, 30 degrees steep, with two warps: one slides its points 60
    degrees round its axis (as CPD may match a cylinder's points), one makes it 2 cm longer."""
    rng = np.random.default_rng(0)
    along, turn = rng.uniform(0.0, 0.1, 600), rng.uniform(-np.pi, np.pi, 600)
    c, s = np.cos(-np.pi / 3), np.sin(-np.pi / 3)
    tilt = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # its axis 30 degrees up

    def peg(length: float, shift: float) -> np.ndarray:
        local = np.column_stack([0.006 * np.cos(turn + shift), 0.006 * np.sin(turn + shift),
                                 along * length / 0.1])
        return local @ tilt.T + [0.0, 0.0, 0.2]

    points = peg(0.1, 0.0)
    warps = np.stack([peg(0.1, np.pi / 3) - points, peg(0.12, 0.0) - points])
    return ShapeModel(points, np.zeros_like(points), np.zeros((0, 3)), np.zeros((0, 3), int),
                      np.zeros_like(points), warps, np.ones(2), np.zeros((2, 2)))


def test_a_pegs_points_keep_their_turn_about_its_axis():
    model = _peg_model()
    mean = surface_points(model, None)
    slid, longer = (np.array(v, dtype=float) for v in ([1.0, 0.0], [0.0, 1.0]))
    # the slide, unseen by any cloud (the same cylinder), no longer moves the points round
    assert np.abs(surface_points(model, slid) - mean).max() > 0.005
    assert np.abs(parent_surface_points(model, slid) - mean).max() < 2e-4
    # a warp along the axis is kept
    np.testing.assert_allclose(parent_surface_points(model, longer), surface_points(model, longer),
                               atol=2e-4)
    # a part that is not slender keeps its warped points
    blob = dataclasses.replace(model, points=np.random.default_rng(1).normal(0.0, 0.02, (600, 3)))
    np.testing.assert_array_equal(parent_surface_points(blob, slid), surface_points(blob, slid))


def test_the_final_pose_follows_the_relations_weights():
    rng = np.random.default_rng(0)
    points = rng.normal(0.0, 0.02, (30, 3))
    near, far = make_pose(None, [0.0, 0.0, 0.0]), make_pose(None, [0.01, 0.0, 0.0])
    # the same points, one relation saying "stay", the other "move 1 cm along x"
    relations = [(points, points), (points, transform_points(far, points))]
    surface = {"cup": points}, {"cup": points}  # unused by the Kabsch fit (surface weight 0)
    for weights, expected in (((1.0, 1.0), 0.005), ((0.9, 0.1), 0.001), ((0.0, 1.0), 0.01)):
        placed = fit_placement(*surface, relations, [near], rng, weights=weights,
                               surface_weight=0)
        assert placed.transform[:3, 3] == pytest.approx([expected, 0.0, 0.0], abs=1e-9)
    for bad in ((1.0,), (1.0, -0.5), (0.0, 0.0)):
        with pytest.raises(ValueError, match="one non-negative weight per relation"):
            fit_placement(*surface, relations, [near], rng, weights=bad, surface_weight=0)


def test_transfer_to_own_objects_in_new_poses_reproduces_demo(demo, skills):
    rng = np.random.default_rng(5)
    errors = []
    for i in range(3):
        moves = [_pose(rng.uniform(-np.pi, np.pi), *rng.uniform(-0.1, 0.1, 2)) for _ in range(2)]
        child = {n: transform_points(moves[0], c) for n, c in demo.child.items()}
        # a seed unlike learning's: the fits see other subsets of the clouds
        result = transfer(skills["psw"], child, {n: transform_points(moves[1], c)
                                                 for n, c in demo.parent.items()}, rng=i + 1)
        expected = moves[1] @ demo.transform @ invert_pose(moves[0])
        distance, angle = relative_pose_error(result.placement, expected,
                                              np.concatenate(list(child.values())))
        errors.append((distance, np.degrees(angle)))
        assert 0.0 < result.confidence <= 1.0
        assert result.timings["total_s"] > 0
    errors = np.array(errors)
    # the child's pose relative to the parent: within 5 mm (at its centroid); the rotation within
    # 12 degrees, since the cup's relation weighs as much as the handle's in the final fit, and
    # the cup's yaw, which its clouds hardly show, tilts the mug by up to 11 degrees on one of
    # these poses (1.2 and 3.8 on the others; the price of centring pegs in wide handles)
    assert errors[:, 0].max() < 0.005 and errors[:, 1].max() < 12.0, errors
    assert np.median(errors[:, 1]) < 4.0, errors


def test_psw_hangs_a_higher_handle_on_the_peg_nearer_than_iw(skills, record_property):
    # the demo mug's handle centre is at 0.5-0.58 of the height; this one's at 0.7
    mug = build_mug(MugParams(handle_center=0.7, handle_span=0.4))
    rack = get_family("rack").sample_many("train", 5, 0)[1]
    rng = np.random.default_rng(3)
    mug_start, rack_pose = _pose(-1.0, 0.0, -0.3), _pose(0.3, 0.1, 0.2)
    clouds = mug.sample_part_points(1500, rng)
    child = {n: transform_points(mug_start, c) for n, c in clouds.items()}
    parent = rack.transformed(rack_pose)
    distances = {}
    for method, skill in skills.items():
        result = transfer(skill, child, parent.sample_part_points(1500, rng), rng=0)
        opening = (result.placement @ mug_start @ mug.frames["handle_opening"])[:3, 3]
        distances[method] = _peg_distance(opening, parent.frames)
        record_property(f"{method}_opening_to_peg_axis_m", distances[method])
    peg_radius = parent.sizes["peg_radius"]
    # PSW: the handle's opening (half width about 9 mm) stays threaded on the peg
    assert distances["psw"] < peg_radius + 0.005, distances
    # IW warps the whole mug and misses where the handle moved: with these test-size models
    # measured 9.4 mm against PSW's 6.3 mm
    assert distances["psw"] < distances["iw"] - 0.002, distances


def test_demonstration_round_trips_through_its_file(demo, tmp_path):
    path = demo.save(tmp_path / "demo.npz")
    back = Demonstration.load(path)
    assert (back.child_category, back.parent_category) == ("mug", "rack")
    assert np.array_equal(back.transform, demo.transform)
    assert all(np.array_equal(back.child[n], demo.child[n]) for n in demo.child)
    assert np.allclose(back.approach, demo.approach)
    assert back.viewpoints.shape == (0, 3)  # complete clouds: no cameras
    cameras = np.array([[0.5, 1.0, 1.2], [0.5, -1.0, 1.2]])
    seen = dataclasses.replace(demo, viewpoints=cameras)
    np.testing.assert_array_equal(seen.viewpoints, cameras)
    np.testing.assert_array_equal(Demonstration.load(seen.save(tmp_path / "seen.npz")).viewpoints,
                                  cameras)


def test_skill_round_trips_and_transfers_the_same(demo, models, skills, tmp_path):
    skill = skills["psw"]
    back = Skill.load(skill.save(tmp_path / "skill.npz"), *models)
    assert back.relations == skill.relations and back.skipped == skill.skipped
    assert back.scores == pytest.approx(skill.scores)
    assert back.weights == pytest.approx(skill.weights) and len(skill.weights) == len(
        skill.relations)
    a, b = (transfer(s, demo.child, demo.parent, rng=0) for s in (skill, back))
    assert np.allclose(a.placement, b.placement)
    with pytest.raises(SkillFileError, match="skill for mug on rack"):
        Skill.load(tmp_path / "skill.npz", models[1], models[0])
    tilted = dataclasses.replace(skill, mode="any")  # the child comes tilted, the parent stands
    assert Skill.load(tilted.save(tmp_path / "tilted.npz"), *models).parent_mode == "upright"
    meta, arrays = read_npz(tmp_path / "tilted.npz", "partwarp.skill", 5)
    write_npz(tmp_path / "bad.npz", {**meta, "weights": [1.0] * (len(skill.relations) + 1)},
              arrays)
    with pytest.raises(SkillFileError, match=r"bad\.npz: \d relation weights for \d relations"):
        Skill.load(tmp_path / "bad.npz", *models)
    del meta["weights"]  # a version-4 file: its relations weigh the same
    write_npz(tmp_path / "v4.npz", {**meta, "version": 4}, arrays)
    assert Skill.load(tmp_path / "v4.npz", *models).weights == ()
    assert all(ip.gaps is not None for ip in back.interactions.values())
    older = {k: v for k, v in arrays.items() if not k.endswith("/gaps")}
    write_npz(tmp_path / "v3.npz", {**meta, "version": 3}, older)  # before the gaps
    assert all(ip.gaps is None for ip in Skill.load(tmp_path / "v3.npz",
                                                    *models).interactions.values())
    del meta["parent_mode"]  # a version-2 file: its parent was fitted as its child
    write_npz(tmp_path / "v2.npz", {**meta, "version": 2}, older)
    assert Skill.load(tmp_path / "v2.npz", *models).parent_mode == "any"


def test_bad_files_are_refused_with_reasons(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(DemonstrationFileError, match=r"junk\.npz: not a readable .* damaged"):
        Demonstration.load(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(DemonstrationFileError, match="no readable 'meta'"):
        Demonstration.load(tmp_path / "other.npz")


def test_rndf_file_imports_with_segmented_clouds(demo, tmp_path):
    from scipy.spatial.transform import Rotation

    start = _pose(0.4, 0.0, -0.3)
    final = demo.transform @ start

    def pq(T):
        return np.concatenate([T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_quat()])

    child = np.concatenate(list(demo.child.values()))
    parent = np.concatenate(list(demo.parent.values()))
    path = tmp_path / "rndf_demo.npz"
    np.savez(path, multi_obj_start_pcd={"child": child, "parent": parent},
             multi_obj_final_pcd={"child": transform_points(demo.transform, child),
                                  "parent": parent},
             multi_obj_start_obj_pose={"child": pq(start), "parent": pq(np.eye(4))},
             multi_obj_final_obj_pose={"child": pq(final), "parent": pq(np.eye(4))})
    imported = load_rndf(path, "mug", "rack")
    assert np.allclose(imported.transform, demo.transform, atol=1e-9)
    assert set(imported.child) == {"cup", "handle"} and set(imported.parent) == {"trunk", "branch"}
    # the segmenter finds (nearly) the demonstration's handle
    assert abs(len(imported.child["handle"]) - len(demo.child["handle"])) < 0.1 * len(child)


def test_bad_demonstrations_give_clear_errors(demo, models):
    with pytest.raises(ValueError, match="identity"):
        Demonstration("mug", "rack", demo.child, demo.parent, np.eye(4))
    with pytest.raises(ValueError, match="viewpoints contains 1 points with NaN"):
        dataclasses.replace(demo, viewpoints=[[0.0, 1.0, np.nan]])
    lacking = Demonstration("mug", "rack", {"cup": demo.child["cup"]}, demo.parent,
                            demo.transform)
    with pytest.raises(ValueError, match=r"lacks part\(s\) \['handle'\]"):
        learn_skill(lacking, *models)
    far = Demonstration("mug", "rack", demo.child, demo.parent,
                        make_pose(None, [2.0, 0.0, 0.0]) @ demo.transform)
    with pytest.raises(ValueError, match="never come within"):
        learn_skill(far, *models, method="iw")
    with pytest.raises(ValueError, match="demo_fits must be at least 1, got 0"):
        learn_skill(demo, *models, demo_fits=0)
