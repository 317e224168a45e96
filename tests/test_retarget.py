"""Retargeting a skill onto another category's models: a slender part's free end is found on
built-in spouts, a point keeps its place beyond the spout's tip, the learned parts left out of
the map drop out, the retargeted skill's file loads with the target's models, and a map
naming a part the target model lacks is refused."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from partwarp.objects import get_family
from partwarp.skill import InteractionPoints, PartMap, Skill, SkillFileError
from partwarp.skill.interaction import surface_points
from partwarp.skill.method import get_method
from partwarp.skill.retarget import free_end, retarget
from partwarp.tasks.pouring import PART_MAP


@pytest.fixture(scope="module")
def models(trainer):
    def train(family: str):
        objects = get_family(family).sample_many("train", 3, 7)
        return objects, trainer(objects, np.random.default_rng(0), n_points=1000,
                                cpd_points=200)

    return {family: train(family) for family in ("teapot", "watering_can")}


@pytest.mark.parametrize("family", ["teapot", "watering_can"])
def test_the_free_end_of_a_spout_is_its_tip(models, family):
    objects, model = models[family]
    spout = model.parts["spout"]
    tip, direction = free_end(spout.points)  # the canonical: one training object's spout
    truth = objects[spout.metadata["canonical_index"]].frames["spout_tip"]
    assert np.linalg.norm(tip - truth[:3, 3]) < 0.003
    # the direction of its last 3 cm: a teapot's spout still bends there
    assert np.degrees(np.arccos(direction @ truth[:3, 2])) < 6.0


def _skill(model, pairs: dict[tuple[str, str], np.ndarray]) -> Skill:
    """A skill on ``model`` whose pairs hold one virtual point each, at the given (3,) spots of
    the child part's mean shape."""
    interactions = {}
    for (child, parent), spot in pairs.items():
        points = surface_points(model.parts[child], None)
        anchors = cKDTree(points).query(spot[None], k=10)[1].reshape(1, -1)
        interactions[(child, parent)] = InteractionPoints(child, parent, np.array([0]), anchors,
                                                          spot - points[anchors])
    return Skill(get_method("psw"), model, model, interactions, tuple(pairs), (), {},
                 np.array([0.0, 0.0, -1.0]))


def _virtual(skill: Skill, pair: tuple[str, str]) -> np.ndarray:
    ip = skill.interactions[pair]
    points = surface_points(skill.child_model.parts[pair[0]], None)
    return (points[ip.anchors] + ip.offsets).mean(axis=1)[0]


def test_a_point_beyond_the_teapot_spout_tip_stays_beyond_the_can_spout_tip(models):
    teapot, can = models["teapot"][1], models["watering_can"][1]
    tip, direction = free_end(surface_points(teapot.parts["spout"], None))
    lid = surface_points(teapot.parts["lid"], None).mean(axis=0)
    skill = _skill(teapot, {("spout", "cup"): tip + 0.03 * direction, ("lid", "cup"): lid})
    moved = retarget(skill, can, PART_MAP)
    can_tip, can_direction = free_end(surface_points(can.parts["spout"], None))
    assert np.linalg.norm(can_tip - tip) > 0.05  # the can's spout is elsewhere and longer
    assert np.allclose(_virtual(moved, ("spout", "cup")), can_tip + 0.03 * can_direction,
                       atol=1e-9)
    assert moved.child_model is can and moved.relations == (("spout", "cup"),)
    assert list(moved.interactions) == [("spout", "cup")]  # the lid has no counterpart
    assert moved.info["retargeted_from"] == "teapot"


def test_a_retargeted_skill_saves_and_loads_with_the_targets_models(models, tmp_path):
    teapot, can = models["teapot"][1], models["watering_can"][1]
    tip, direction = free_end(surface_points(teapot.parts["spout"], None))
    moved = retarget(_skill(teapot, {("spout", "cup"): tip + 0.03 * direction}), can, PART_MAP)
    loaded = Skill.load(moved.save(tmp_path / "can.npz"), can, teapot)
    assert loaded.child_model.category == "watering_can"
    assert loaded.info["retargeted_from"] == "teapot"
    assert np.allclose(_virtual(loaded, ("spout", "cup")), _virtual(moved, ("spout", "cup")))
    with pytest.raises(SkillFileError, match="skill for watering_can on teapot"):
        Skill.load(tmp_path / "can.npz", teapot, teapot)


def test_a_map_onto_a_part_the_target_lacks_is_refused(models):
    teapot, can = models["teapot"][1], models["watering_can"][1]
    skill = _skill(teapot, {("spout", "cup"): np.zeros(3)})
    with pytest.raises(ValueError, match="the part map names lid, which the watering_can model "
                                         "lacks"):
        retarget(skill, can, PartMap({"spout": "spout", "body": "lid"}))
    with pytest.raises(ValueError, match="no relation of the skill"):
        retarget(skill, can, PartMap({"body": "body"}))
