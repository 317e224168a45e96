"""Salient relations: which (child part, parent part) pairs a skill should satisfy (PSW III-C).

A relation set is scored by a caller-given function (in :mod:`partwarp.skill.transfer`: the pose
error of transferring the demonstration onto itself in new poses) and the lowest score wins.
Up to ``MAX_EXHAUSTIVE`` pairs every non-empty subset is scored (2^n - 1 sets); beyond that a
greedy forward search adds the pair that helps most until no pair helps (at most n^2 / 2 sets).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from itertools import combinations

Pair = tuple[str, str]
RelationSet = tuple[Pair, ...]
MAX_EXHAUSTIVE = 6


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
                     max_exhaustive: int = MAX_EXHAUSTIVE
                     ) -> tuple[RelationSet, dict[RelationSet, float]]:
    """The best relation set and the scores of every set tried."""
    if not pairs:
        raise ValueError("no part pairs to select from")
    search = exhaustive_search if len(pairs) <= max_exhaustive else greedy_search
    scores = search(pairs, score)
    # ties (e.g. a single pair) go to the smaller set: fewer relations, fewer fits to trust
    return min(scores, key=lambda s: (scores[s], len(s))), scores
