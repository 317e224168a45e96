"""Pouring: the liquid's level turns with the vessel; the expert's pour lands in the mug, one 10
cm to the side spills, a vessel inside the mug clips; a watering can takes a teapot skill
through a part map, and a map naming a part the can lacks is refused; bad drops are refused."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from partwarp.bench.oracle import oracle_placement
from partwarp.bench.pour import IN_MUG_SHARE, check_pour
from partwarp.geometry import make_pose, transform_points
from partwarp.objects import get_family
from partwarp.objects.base import Part
from partwarp.observation import Observation
from partwarp.skill import PartMap
from partwarp.tasks import get_task, sample_scene
from partwarp.tasks.liquid import FILL, Vessel

pytest.importorskip("pybullet")


@pytest.fixture(scope="module")
def world():
    from partwarp.sim.world import World

    with World() as w:
        yield w


def _scene(task_name: str, seed: int, dist: str = "train"):
    task = get_task(task_name)
    rng = np.random.default_rng([3, seed])
    return task, sample_scene(get_family(task.child).sample(dist, rng),
                              get_family(task.parent).sample(dist, rng), rng)


@pytest.mark.parametrize("family", ["teapot", "watering_can"])
def test_the_liquid_stays_in_short_of_the_tipping_angle_and_leaves_past_it(family):
    vessel = Vessel.of(get_family(family).sample("wide", np.random.default_rng(5)))
    upright = np.eye(4)
    angle = vessel.tipping_angle(upright)
    assert 5.0 < angle < 90.0
    assert vessel.room_below_tip(vessel.turned(upright, angle - 3.0)) > FILL
    assert vessel.room_below_tip(vessel.turned(upright, angle + 3.0)) < FILL
    tip = transform_points(upright, vessel.tip[None])[0]
    moved = vessel.turned(upright, angle)
    assert np.allclose(transform_points(moved, vessel.tip[None])[0], tip)  # turned about the tip
    assert transform_points(moved, vessel.interior).mean(axis=0)[2] > vessel.interior.mean(
        axis=0)[2]  # the body rose over the tip


def test_the_interior_of_a_closed_mesh_fills_its_volume():
    from partwarp.tasks.liquid import interior_grid

    box = trimesh.creation.box([0.1, 0.2, 0.3])
    points = interior_grid(box, 4000)
    assert 3000 < len(points) < 5000 and np.all(np.abs(points) < [0.05, 0.1, 0.15])
    assert np.allclose(points.mean(axis=0), 0.0, atol=0.01)


@pytest.mark.parametrize("task_name, seed", [("teapot-over-mug", 0), ("teapot-over-mug", 1),
                                             ("watering-can-over-mug", 0)])
def test_the_oracle_pours_into_the_mug(world, task_name, seed):
    task, scene = _scene(task_name, seed)
    outcome = check_pour(world, task, scene, oracle_placement(world, task, scene))
    assert outcome.success, outcome.failure
    assert outcome.poured > 0.2 and outcome.spilled <= 1 - IN_MUG_SHARE
    assert len(outcome.drops) == round(outcome.poured * 150)


def test_a_pour_ten_centimetres_to_the_side_spills(world):
    task, scene = _scene("teapot-over-mug", 0)
    placement = oracle_placement(world, task, scene)
    heading = Vessel.of(scene.child).heading((placement @ scene.child_pose)[:3, :3])
    side = np.cross([0.0, 0.0, 1.0], heading)
    outcome = check_pour(world, task, scene, make_pose(None, 0.10 * side) @ placement)
    assert not outcome.success and outcome.failure == "spilled" and outcome.spilled > 0.9


def test_a_vessel_inside_the_mug_clips(world):
    task, scene = _scene("teapot-over-mug", 0)
    placement = oracle_placement(world, task, scene)
    drop = -0.6 * scene.parent.sizes["cup_height"]
    outcome = check_pour(world, task, scene, make_pose(None, [0, 0, drop]) @ placement)
    assert not outcome.success and outcome.failure == "clipping"
    assert outcome.penetration_m > 0.002 and outcome.poured is None


def test_a_vessel_turned_back_pours_nothing(world):
    task, scene = _scene("teapot-over-mug", 0)
    vessel = Vessel.of(scene.child)
    back = vessel.turned(np.eye(4), -vessel.tipping_angle(np.eye(4)) - 40.0)  # 35 do not pour
    pose = make_pose(None, scene.parent_pose[:3, 3] + [0.0, -0.3, 0.3]) @ back
    outcome = check_pour(world, task, scene, pose @ np.linalg.inv(scene.child_pose))
    assert not outcome.success and outcome.failure == "no_pour" and outcome.poured == 0.0


@pytest.mark.parametrize("options, message", [
    ({"particles": 5}, "particles must be an integer of at least 20, got 5"),
    ({"particles": 100.5}, "particles must be an integer"),
    ({"radius": 0.01}, "particle radius must be in (0, 0.005] m, got 0.01"),
    ({"radius": 0.0}, "particle radius must be in (0, 0.005] m, got 0.0"),
])
def test_the_drops_count_and_radius_are_checked(world, options, message):
    task, scene = _scene("teapot-over-mug", 0)
    with pytest.raises(ValueError) as err:
        check_pour(world, task, scene, np.eye(4), **options)
    assert message in str(err.value)


def test_an_open_body_holds_its_liquid_in_its_hull_and_a_vessel_needs_a_spout():
    teapot = get_family("teapot").sample("train", np.random.default_rng(0))
    parts = dict(teapot.parts)
    body = parts["body"].mesh
    parts["body"] = Part("body", trimesh.Trimesh(body.vertices, body.faces[:-10]),
                         parts["body"].pieces)
    opened = Vessel.of(type(teapot)(teapot.category, parts, teapot.params, teapot.frames,
                                    teapot.sizes))
    closed = Vessel.of(teapot)
    assert abs(len(opened.interior) - len(closed.interior)) < 0.05 * len(closed.interior)
    assert abs(opened.tipping_angle(np.eye(4)) - closed.tipping_angle(np.eye(4))) <= 2.0
    mug = get_family("mug").sample("train", np.random.default_rng(0))
    with pytest.raises(ValueError, match="mug is not a pouring vessel: it lacks body, spout, "
                                         "frame spout_tip"):
        Vessel.of(mug)


def test_a_part_map_is_parsed_and_renames_the_observed_parts():
    seen = Observation({"body": np.zeros((5, 3)), "spout": np.ones((5, 3)),
                        "handle": np.full((5, 3), 2.0)})
    mapped = PartMap.parse("body=body, spout=spout,handle=handle").apply(
        seen, ("body", "spout", "handle", "lid"), category="watering_can")
    assert sorted(mapped.clouds) == ["body", "handle", "spout"]  # the lid: no counterpart
    assert np.all(mapped.clouds["spout"] == 1.0)


@pytest.mark.parametrize("text, message", [
    ("body=body,lid=lid", "the part map names 'lid' (for 'lid'), which the observed "
                          "watering_can lacks (it has body, handle, spout)"),
    ("body=body,nose=spout", "the part map names nose, which the skill's category lacks"),
    ("body", "part map item 'body' is not learned=observed"),
    ("body=body,spout=body", "gives observed part(s) body to more than one learned part"),
    ("", "a part map needs at least one pair"),
])
def test_a_bad_part_map_is_refused_naming_the_part(text, message):
    seen = Observation({n: np.zeros((5, 3)) for n in ("body", "spout", "handle")})
    with pytest.raises(ValueError) as err:
        PartMap.parse(text).apply(seen, ("body", "spout", "handle", "lid"),
                                  category="watering_can")
    assert message in str(err.value)


@pytest.fixture(scope="module")
def can_bench(trainer):
    from partwarp.bench import BenchConfig, prepare

    config = BenchConfig("watering-can-over-mug", methods=("psw",), trials=2, seed=0,
                         test_dist="train", n_train=3)
    return prepare(config, trainer=trainer, n_points=1000, cpd_points=200)


def test_a_teapot_skill_pours_from_watering_cans_through_the_part_map(can_bench, world):
    from partwarp.bench.trial import run_trial_details
    from partwarp.skill import learn_skill, transfer

    lesson = can_bench.lessons[0]
    skill = lesson.skills["psw"]  # learned on a teapot, retargeted onto the can's own models
    assert lesson.demo.child_category == "teapot"
    assert (skill.child_model.category, skill.info["retargeted_from"]) == ("watering_can",
                                                                           "teapot")
    assert all("lid" not in pair for pair in (*skill.interactions, *skill.relations))
    assert lesson.models["watering_can"] is skill.child_model  # perception by models uses it
    # the other way: the can fitted with the teapot's models, the lid left out
    task = get_task("watering-can-over-mug")
    teapot_skill = learn_skill(lesson.demo, lesson.models["teapot"], lesson.models["mug"],
                               self_trials=0, delta=task.interaction_m)
    for i in range(can_bench.config.trials):
        trial = run_trial_details(can_bench, i, world)
        assert trial.scene.child.category == "watering_can"
        psw, oracle = trial.rows["psw"], trial.rows["oracle"]
        assert oracle.result.success and psw.result.error is None, psw.result.error
        assert sorted(psw.transfer.child_fit.fits) == ["body", "handle", "spout"]
        assert psw.result.poured is not None and psw.result.offset_m is not None
        as_teapot = transfer(teapot_skill, trial.child_seen, trial.parent_seen,
                             part_map=task.part_map)
        assert "lid" in as_teapot.child_fit.missing  # no counterpart: not fitted, not used
        assert all("lid" not in pair for pair in as_teapot.relations)
