"""Cross-category transfer onto the observed category's own models: a skill learned on one
category (teapots) re-expressed on the part models of another (watering cans), whose parts a
:class:`~partwarp.skill.part_map.PartMap` names.

Fitted with a teapot's spout model, a watering can's spout (straight, twice as long) is
reconstructed with its tip 4-24 mm from the true one; fitted with the can's own spout model,
0.3-6 mm (seed 0, 8 `train` trials). So each child-side interaction point moves onto the
target category's unit model: the source unit's mean shape is put rigidly onto the target's in
the object frame both share (upright, origin at the base), a slender unit (a spout, a peg) by
its free end and the direction of its last ``END_M``, where the liquid leaves, any other by
its centroid; each virtual point is then anchored on its ``k`` nearest points of the target's
mean shape. The parent's side and the gaps stay as learned.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from partwarp.category import WHOLE, CategoryModel
from partwarp.geometry import make_pose, outward_axis, principal_axis, transform_points
from partwarp.skill.interaction import InteractionPoints, surface_points
from partwarp.skill.learned import Skill
from partwarp.skill.method import unit_models
from partwarp.skill.part_map import PartMap
from partwarp.warp import ShapeModel
from partwarp.warp.fit import slender

END_M = 0.03  # a slender part's free end: the direction of its last 3 cm
RIM_M = 0.005  # its tip: the centre of the points within 5 mm of its far end


def retarget(skill: Skill, model: CategoryModel, part_map: PartMap) -> Skill:
    """``skill`` on ``model``'s category, its child units given by ``part_map`` (learned part
    -> ``model``'s part; a whole-object method's one unit maps to the whole). Relations of
    learned parts the map leaves out (a teapot's lid) are dropped; ValueError if the map
    names a part ``model`` lacks, or leaves no relation."""
    lacking = [p for p in part_map.pairs.values() if p not in model.part_names]
    if lacking:
        raise ValueError(f"the part map names {', '.join(lacking)}, which the {model.category} "
                         f"model lacks (it has {', '.join(model.part_names)})")
    whole = skill.method.variant == WHOLE
    units: dict[str, str] = {WHOLE: WHOLE} if whole else dict(part_map.pairs)
    sources = unit_models(skill.child_model, skill.method)
    targets = unit_models(model, skill.method)
    carried = {c for c, _ in skill.interactions if c in units}
    carriers = {c: _Carrier(sources[c], targets[units[c]]) for c in carried}
    interactions = {(units[c], p): carriers[c].moved(ip, units[c], skill.k)
                    for (c, p), ip in skill.interactions.items() if c in units}
    kept = [i for i, (c, _) in enumerate(skill.relations) if c in units]
    relations = tuple((units[c], p) for c, p in (skill.relations[i] for i in kept))
    if not relations:
        raise ValueError(f"no relation of the skill ({skill.relations}) involves a part the "
                         f"part map carries over ({', '.join(part_map.pairs)})")
    return dataclasses.replace(
        skill, child_model=model, interactions=interactions, relations=relations,
        weights=tuple(skill.weights[i] for i in kept) if skill.weights else (),
        skipped=tuple((units[c], p) for c, p in skill.skipped if c in units), scores={},
        info={**skill.info, "retargeted_from": skill.child_model.category,
              "part_map": ",".join(f"{a}={b}" for a, b in part_map.pairs.items())})


class _Carrier:
    """Carries virtual points from one unit model's mean shape onto another's: put on each
    other once (:func:`_alignment`), then each point re-anchored on the target's points."""

    def __init__(self, source: ShapeModel, target: ShapeModel) -> None:
        self.old, self.new = surface_points(source, None), surface_points(target, None)
        self.move = _alignment(self.old, self.new, slender(source) and slender(target))
        self.tree = cKDTree(self.new)

    def moved(self, ip: InteractionPoints, unit: str, k: int) -> InteractionPoints:
        """``ip``'s virtual points on the target, as the child side of ``unit``."""
        local = (self.old[ip.anchors] + ip.offsets).mean(axis=1)
        moved = transform_points(self.move, local)
        _, anchors = self.tree.query(moved, k=min(k, len(self.new)))
        anchors = anchors.reshape(len(moved), -1)
        return dataclasses.replace(ip, child=unit, anchors=anchors.astype(np.int64),
                                   offsets=moved[:, None, :] - self.new[anchors])


def _alignment(old: np.ndarray, new: np.ndarray, by_end: bool) -> np.ndarray:
    """(4, 4) rigid move of the ``old`` points onto the ``new`` ones (model frames)."""
    if not by_end:
        return make_pose(None, new.mean(axis=0) - old.mean(axis=0))
    (old_tip, old_dir), (new_tip, new_dir) = free_end(old), free_end(new)
    turn, _ = Rotation.align_vectors(new_dir[None], old_dir[None])
    R = turn.as_matrix()
    return make_pose(R, new_tip - R @ old_tip)


def free_end(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A slender part's tip (3,) and the unit direction (3,) of its last ``END_M``, pointing
    out (its far end along the main axis is the one away from the object's origin); the tip
    is the centre of the points within ``RIM_M`` of the end along that direction."""
    axis = outward_axis(points)
    along = (points - points.mean(axis=0)) @ axis
    end = points[along > along.max() - END_M]
    direction, _ = principal_axis(end)
    direction = direction if direction @ axis >= 0 else -direction
    out = points @ direction  # a curved spout's rim is square to its end, not to its axis
    return points[out > out.max() - RIM_M].mean(axis=0), direction
