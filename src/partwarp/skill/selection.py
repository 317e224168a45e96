"""Salient relations: which (child part, parent part) pairs a skill should satisfy (PSW III-C).

A relation set is scored by a caller-given function (in :mod:`partwarp.skill.learn`: the pose
error of transferring the demonstration onto itself in new poses). Up to ``MAX_EXHAUSTIVE``
pairs every non-empty subset is scored (2^n - 1 sets); beyond that a greedy forward search adds
the pair that helps most until no pair helps (at most n^2 / 2 sets).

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
wall: both are candidates, and the scores choose between them. This departs from the paper,
which scores every pair within the interaction distance.

A child that touched nothing (its closest pair more than ``HOVER_M`` apart: a vessel held over
a mug to pour) is placed by its closest pair alone (and the pairs holding the parent from the
other side): "about as close" means nothing for parts that are all far. A watering can's spout
came 25.7-31.2 mm from the mug's cup, its body 41.3-44.2 mm, a ratio (1.4-1.6) that straddles
``CONTACT_RATIO`` (4 demonstrations, seed 1000). Where the body's relation was chosen (one of 4
demonstrations, seed 1001), it held the spout's tip 38-63 mm off the cup's centre on 5 new cans
(no pour reached the cup); the spout's relation alone, 2-24 mm (3 of 5 poured into it).

Among the candidates, the sets scoring within ``SCORE_TOLERANCE`` of the best count as tied and
the largest of them wins (then the one whose pairs lie closest, then the lowest score): a set
is given up only for one that transfers the demonstration onto itself clearly better. Measured
with the paper's surface-only final fit, where small score differences came from the fits of
the demonstration's own objects: on mug on rack, both relations scored up to 1.4 times the
handle's alone, and still hung `wide` mugs better (40 against 36 of 45 trials on 3 such
demonstrations). With the final fit of :mod:`partwarp.skill.placement`, the handle's relation
alone self-transfers 3-7 times better than both on most mug demonstrations and is kept there;
keeping both regardless did worse (84 against 94 of 100 `wide` trials, seed 1000).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from itertools import combinations

from partwarp.skill.interaction import Contact

Pair = tuple[str, str]
RelationSet = tuple[Pair, ...]
MAX_EXHAUSTIVE = 6
SCORE_TOLERANCE = 0.5  # relative: sets scoring within 1.5 times the best count as tied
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


def exhaustive_search(pairs: Sequence[Pair], score: Callable[[RelationSet], float]
                      ) -> dict[RelationSet, float]:
    """Score of every non-empty subset of ``pairs``."""
    return {s: score(s) for r in range(1, len(pairs) + 1) for s in combinations(pairs, r)}


def greedy_search(pairs: Sequence[Pair], score: Callable[[RelationSet], float]
                  ) -> dict[RelationSet, float]:
    """Scores of the sets visited by greedy forward selection."""
    scores: dict[RelationSet, float] = {}
    chosen: RelationSet = ()
    best = float("inf")
    while len(chosen) < len(pairs):
        candidates = [tuple(p for p in pairs if p in chosen or p == q)
                      for q in pairs if q not in chosen]
        for s in candidates:
            scores[s] = score(s)
        step = min(candidates, key=scores.__getitem__)
        if scores[step] >= best:
            break
        chosen, best = step, scores[step]
    return scores


def select_relations(pairs: Sequence[Pair], score: Callable[[RelationSet], float],
                     contacts: Mapping[Pair, Contact], max_exhaustive: int = MAX_EXHAUSTIVE
                     ) -> tuple[RelationSet, dict[RelationSet, float]]:
    """The chosen relation set (module docstring) and the scores of every set tried (none when
    one candidate is left)."""
    if not pairs:
        raise ValueError("no part pairs to select from")
    pairs = touching_pairs(pairs, contacts)
    if len(pairs) == 1:
        return (pairs[0],), {}
    search = exhaustive_search if len(pairs) <= max_exhaustive else greedy_search
    scores = search(pairs, score)
    best = min(scores.values())
    tied = [s for s, v in scores.items() if v <= best * (1.0 + SCORE_TOLERANCE)]
    # every relation that holds the child; then the parts in closest contact
    return min(tied, key=lambda s: (-len(s), sum(contacts[p].gap_m for p in s) / len(s),
                                    scores[s])), scores


def touching_pairs(pairs: Sequence[Pair], contacts: Mapping[Pair, Contact]) -> list[Pair]:
    """The pairs whose parts touched (module docstring), in ``pairs`` order."""
    closest = min(pairs, key=lambda p: contacts[p].gap_m)
    gap = contacts[closest].gap_m
    near = gap if gap > HOVER_M else CONTACT_RATIO * (gap + CONTACT_SLACK_M)
    return [p for p in pairs if contacts[p].gap_m <= near
            or (p[1] == closest[1]
                and float(contacts[p].side @ contacts[closest].side) <= OPPOSITE_COS)]
