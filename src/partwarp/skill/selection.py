"""Salient relations: which (child part, parent part) pairs a skill should satisfy (PSW III-C).

A relation set is scored by a caller-given function (in :mod:`partwarp.skill.transfer`: the pose
error of transferring the demonstration onto itself in new poses). Up to ``MAX_EXHAUSTIVE``
pairs every non-empty subset is scored (2^n - 1 sets); beyond that a greedy forward search adds
the pair that helps most until no pair helps (at most n^2 / 2 sets).

The lowest score wins unless other sets come within ``SCORE_TOLERANCE`` of it: then the
smallest of those wins, and among equally small ones the set whose pairs lie closest (the
caller's ``gap`` per pair: how far the parent part was from the child part in the
demonstration). Self-transfers of the demonstration's own objects cannot tell such sets apart
(a bowl placed by the mug's cup, by its handle or by both scored 3.25-3.27 mm), but on new
objects a relation to a part the child never touched (the handle, 7 mm from the bowl at its
closest) misplaces it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from itertools import combinations

Pair = tuple[str, str]
RelationSet = tuple[Pair, ...]
MAX_EXHAUSTIVE = 6
SCORE_TOLERANCE = 0.1  # relative: sets scoring within 10 % of the best count as tied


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
                     gap: Mapping[Pair, float], max_exhaustive: int = MAX_EXHAUSTIVE
                     ) -> tuple[RelationSet, dict[RelationSet, float]]:
    """The chosen relation set (module docstring) and the scores of every set tried.

    ``gap``: pair -> how far apart its parts were in the demonstration (m), the tie-break.
    """
    if not pairs:
        raise ValueError("no part pairs to select from")
    search = exhaustive_search if len(pairs) <= max_exhaustive else greedy_search
    scores = search(pairs, score)
    best = min(scores.values())
    tied = [s for s, v in scores.items() if v <= best * (1.0 + SCORE_TOLERANCE)]
    # fewer relations, fewer fits to trust; then the parts in closest contact
    return min(tied, key=lambda s: (len(s), sum(gap[p] for p in s) / len(s), scores[s])), scores
