"""Relational descriptors between the parts of one object (paper section III-B, appendix B).

Fitting parts one at a time forgets where they sit on each other: a rotationally symmetric cup
does not say which side its handle is on. The paper restores that with binary point labels:

- for adjacent parts (m, n), a point of m is *near n* when its nearest-neighbour distance to n
  is below ``ratio x median`` of those distances (``r = 0.4``);
- a *height* label splits each part's points at their mean z in the upright frame.

The same rule labels the model's canonical points (against the canonical object's other parts,
in place) and an observed cloud (against the observed clouds of the other parts), and a fit then
only matches points that share every label (:func:`partwarp.warp.label_groups`).

The paper recomputes both thresholds on every cloud (a fraction of the median distance, the
mean height); that is the default. On a partial view that shifts them: when only the handle's
ends are visible, all its points are close to the cup, yet the median rule still calls only the
closest ones "near". ``LabelRule(calibrated=True)`` instead measures the thresholds once on the
complete canonical (in metres, and as a height above the object's base) and applies them
unchanged to observations. Measured on `wide` mugs (benchmarks/results/part_fit.md) it gives a
lower object Chamfer but flips more half-hidden handles, so it is an option, not the default.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from partwarp.geometry import check_points, nearest_distances

ADJACENCY_DISTANCE = 0.005
"""Two parts are adjacent if at least ``ADJACENCY_MIN_POINTS`` surface samples of one lie within
this many metres of the other (5 mm: parts that are attached, not merely close)."""
ADJACENCY_MIN_POINTS = 10
HEIGHT = "height"
"""Key of the height labelling among a part's labellings (the others are keyed by partner)."""


@dataclass(frozen=True)
class LabelRule:
    """How "near n" is decided from the nearest-neighbour distances d of m's points to n.

    ``median`` (the paper, default): near iff d < ratio * median(d), ratio 0.4.
    ``reference`` (the research code): near iff d^2 - min(d^2) < ratio * mean(d^2 - min(d^2)),
    ratio 0.6 -- our reading of "0.6 x the mean of squared distances minus their minimum".
    ``calibrated``: take the thresholds from the training canonical (see the module docstring).
    """

    rule: Literal["median", "reference"] = "median"
    ratio: float = 0.4
    calibrated: bool = False

    def __post_init__(self) -> None:
        if self.rule not in ("median", "reference"):
            raise ValueError(f"label rule must be 'median' or 'reference', got {self.rule!r}")
        if not self.ratio > 0:
            raise ValueError(f"label ratio must be positive, got {self.ratio}")

    def threshold(self, distances: np.ndarray) -> float:
        """The "near" distance (metres) for these nearest-neighbour distances (n,)."""
        if self.rule == "median":
            return float(self.ratio * np.median(distances))
        sq = distances**2
        return float(np.sqrt(sq.min() + self.ratio * (sq - sq.min()).mean()))


def near_labels(points: np.ndarray, partner: np.ndarray, rule: LabelRule = LabelRule(),
                threshold: float | None = None) -> np.ndarray:
    """(n,) int8: 1 where a point of ``points`` (n, 3) is near the ``partner`` cloud (k, 3).

    ``threshold`` (metres) overrides the rule's per-cloud threshold.
    """
    points = check_points(points, "part points")
    distances = nearest_distances(points, check_points(partner, "partner points"))
    limit = rule.threshold(distances) if threshold is None else threshold
    return (distances < limit).astype(np.int8)


def height_labels(points: np.ndarray, split: float | None = None) -> np.ndarray:
    """(n,) int8: 1 where a point lies below ``split`` (default: the points' mean height)."""
    points = check_points(points, "part points")
    return (points[:, 2] < (points[:, 2].mean() if split is None else split)).astype(np.int8)


def find_adjacency(parts: Mapping[str, np.ndarray], distance: float = ADJACENCY_DISTANCE,
                   min_points: int = ADJACENCY_MIN_POINTS) -> tuple[tuple[str, str], ...]:
    """Adjacent pairs (m, n), m before n in ``parts`` order, from surface samples per part."""
    names = list(parts)
    pairs = []
    for i, m in enumerate(names):
        for n in names[i + 1:]:
            close = max((nearest_distances(parts[m], parts[n]) < distance).sum(),
                        (nearest_distances(parts[n], parts[m]) < distance).sum())
            if close >= min_points:
                pairs.append((m, n))
    return tuple(pairs)


def partners(adjacency: Sequence[tuple[str, str]], part: str) -> list[str]:
    """The parts adjacent to ``part``."""
    return [n if m == part else m for m, n in adjacency if part in (m, n)]


def part_thresholds(clouds: Mapping[str, np.ndarray], part: str, neighbours: Sequence[str],
                    rule: LabelRule = LabelRule()) -> dict[str, float]:
    """Calibrated thresholds of ``part`` measured on complete clouds of an object in its frame.

    Per neighbour the "near" distance (metres); under ``height`` the part's mean height above
    the object's base (the lowest point of all clouds).
    """
    if not neighbours:
        return {}
    base = min(float(c[:, 2].min()) for c in clouds.values())
    out = {n: rule.threshold(nearest_distances(clouds[part], clouds[n])) for n in neighbours}
    out[HEIGHT] = float(clouds[part][:, 2].mean()) - base
    return out


def part_labellings(clouds: Mapping[str, np.ndarray], part: str, neighbours: Sequence[str],
                    rule: LabelRule = LabelRule(), with_height: bool = True,
                    thresholds: Mapping[str, float] | None = None) -> dict[str, np.ndarray]:
    """Labellings of ``clouds[part]``: one per neighbour (keyed by its name) plus the height.

    ``thresholds`` (from :func:`part_thresholds`) fix the near distances and the height above
    the base (the lowest point of all ``clouds``); without them each cloud sets its own (the
    paper's rule). Empty when ``neighbours`` is: a part without relations is fitted exactly as
    on its own.
    """
    if not neighbours:
        return {}
    limits = thresholds or {}
    labels = {n: near_labels(clouds[part], clouds[n], rule, limits.get(n)) for n in neighbours}
    if with_height:
        split = None
        if HEIGHT in limits:
            split = min(float(c[:, 2].min()) for c in clouds.values()) + limits[HEIGHT]
        labels[HEIGHT] = height_labels(clouds[part], split)
    return labels
