"""Salient relations: which (child part, parent part) pairs a skill should satisfy (PSW III-C).

A relation is scored by a caller-given function (in :mod:`partwarp.skill.learn`: the placement
error of transferring the demonstration onto itself in new poses by that relation alone).

The candidates are the pairs whose parts touched in the demonstration (the caller's
``contacts``: per pair, how close the reconstructed parts came and on which side of the parent
part the child part lay): the closest pair, the pairs about as close (at most
``CONTACT_RATIO`` times its gap, plus ``CONTACT_SLACK_M`` for the reconstructions' error), and
the pairs that hold the closest pair's parent part from the other side (the child parts on
either side of it; ``OPPOSITE_COS``). Sides are compared for one parent part only: a bowl over a
mug's rim and the mug's handle, which the bowl merely came near, are different parent parts,
and the side of a contact between two nearly touching reconstructions turns with small changes
of the fits (a seed-0 bowl's rim contact, seen by the cameras, turned from up and out to
sideways, opposite the handle's, when the free-space term's occluders changed the fits). A
relation to a part the child was merely near, on the same side (a mug's handle, 7-17 mm below
a bowl resting on its rim), says where the child was, not what held it:
self-transfers of the demonstration's own objects cannot tell it from the real one, while on
new mugs it moves the bowl off the rim's centre (median 9-14 mm, against 1.4-1.9 mm by the cup
alone; 15 trials on each of 4 demonstrations, 3 for the cup alone). A peg through a mug's
handle, on the other hand, lies between the handle and the cup's wall, often further from the
wall: both are candidates, and their scores weigh them. This departs from the paper,
which scores every pair within the interaction distance.

A child that touched nothing (its closest pair more than ``HOVER_M`` apart: a vessel held over
a mug to pour) is placed by its closest pair alone (and the pairs holding the parent from the
other side): "about as close" means nothing for parts that are all far. A watering can's spout
came 25.7-31.2 mm from the mug's cup, its body 41.3-44.2 mm, a ratio (1.4-1.6) that straddles
``CONTACT_RATIO`` (4 demonstrations, seed 1000). Where the body's relation was chosen (one of 4
demonstrations, seed 1001), it held the spout's tip 38-63 mm off the cup's centre on 5 new cans
(no pour reached the cup); the spout's relation alone, 2-24 mm (3 of 5 poured into it).

Every candidate is kept, weighted by how well it transfers the demonstration onto its own
objects alone: weights proportional to ``1 / score**2`` (the inverse of the relation's own
squared self-transfer error, as estimates of one pose are weighed by their variances), summing
to 1. This departs from the paper, which keeps the lowest-scoring set. Keeping or dropping a
relation by comparing scores was a coin flip: a hung mug's relation sets scored within 1.5
times of each other on most demonstrations in any pose, the scores moving with the fits of the
demonstration's own objects (10 seed-1000 demonstrations relearnt from 4 draws each: 4 of 10
upright and 3 of 10 in any pose chose differently between draws; with every set scored over 3
fits of the demonstration, still 3 of 8 and 3 of 7). Weights move with the scores by degrees:
the handle's relation, 2-4 times as precise as the cup's upright, weighs 0.78-0.94 there; in
any pose, where the two score alike, 0.51-0.94.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

from partwarp.skill.interaction import Contact

Pair = tuple[str, str]
RelationSet = tuple[Pair, ...]
SCORE_FLOOR_M = 1e-4  # scores below this (0.1 mm) count as this: no relation weighs all
CONTACT_RATIO = 1.5  # pairs no further apart than this times the closest pair's gap (plus
# the slack) touched. Seen by the cameras (30 demonstrations, seeds 0, 1000, 1001), a bowl's
# mug handle came 1.9-56 times as far as the rim; a hung mug's cup wall up to 5 times as far as
# its handle, but always on the other side of the peg
CONTACT_SLACK_M = 0.001
HOVER_M = 0.015  # closest pair further apart than this: the child touched nothing. Touching
# children came 0.3-5 mm close (bowls on mugs, mugs on pegs), pouring vessels 25-32 mm
OPPOSITE_COS = -0.75  # sides at least this opposed (cosine) hold the parent part between them:
# a mug's wall and handle about a peg -0.91 to -1.0, a bowl over a mug's rim and handle -0.58
# to 0.95 (same 30 demonstrations)


def select_relations(pairs: Sequence[Pair], score: Callable[[RelationSet], float],
                     contacts: Mapping[Pair, Contact]
                     ) -> tuple[RelationSet, tuple[float, ...], dict[RelationSet, float]]:
    """The relations (the pairs that touched), their weights and the score of each relation
    alone (none when one relation is left), as in the module docstring."""
    if not pairs:
        raise ValueError("no part pairs to select from")
    relations = tuple(touching_pairs(pairs, contacts))
    if len(relations) == 1:
        return relations, (1.0,), {}
    scores: dict[RelationSet, float] = {(p,): score((p,)) for p in relations}
    inverse = [max(scores[(p,)], SCORE_FLOOR_M) ** -2 for p in relations]
    return relations, tuple(w / sum(inverse) for w in inverse), scores


def describe(relations: Sequence[Sequence[str]], weights: Sequence[float] = ()) -> str:
    """``cup-branch 0.08 + handle-branch 0.92``: relations with their weights where there are
    several (the names alone without weights, as in skills before them)."""
    shown = weights if len(weights) > 1 else [None] * len(relations)
    return " + ".join(f"{c}-{p}" + ("" if w is None else f" {w:.2f}")
                      for (c, p), w in zip(relations, shown, strict=True))


def touching_pairs(pairs: Sequence[Pair], contacts: Mapping[Pair, Contact]) -> list[Pair]:
    """The pairs whose parts touched (module docstring), in ``pairs`` order."""
    closest = min(pairs, key=lambda p: contacts[p].gap_m)
    gap = contacts[closest].gap_m
    near = gap if gap > HOVER_M else CONTACT_RATIO * (gap + CONTACT_SLACK_M)
    return [p for p in pairs if contacts[p].gap_m <= near
            or (p[1] == closest[1]
                and float(contacts[p].side @ contacts[closest].side) <= OPPOSITE_COS)]
