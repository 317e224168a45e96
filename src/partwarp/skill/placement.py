"""The final pose: one rigid motion of the child that satisfies every chosen relation (PSW III-C).

Every chosen relation pairs virtual points on the fitted child part with interaction points on
the fitted parent part (:mod:`partwarp.skill.interaction`), and moves the reconstruction of its
child part by its own relative pose (the Kabsch alignment of those points). One rigid
transform (no scale) of the child is fitted to both at once by trimmed ICP:

- every relation's virtual points onto its parent points, each relation with its weight
  (:mod:`partwarp.skill.selection`; together ``1``);
- the child's observed start cloud onto the moved reconstructions, as in the paper
  (correspondences respect part identity; together ``SURFACE_WEIGHT``, each part's share that
  of its relations);
- with a :class:`Clearance`, the parent's interaction points that come closer to the child's
  reconstruction than they were in the demonstration, each pulling the nearest child point
  back out to its gap (together ``CLEARANCE_WEIGHT``): the virtual points carry where a peg
  was in the demonstration's handle, not how clear of it; in a tighter handle they can put it
  against one side.

The interaction points tie the placement to what each relation's own Kabsch pose says; the
surfaces, with their long lever arms, pin the rotation better than points on a thin peg (the
points alone left a mug turned 12 degrees on its own objects). Measured on identical `wide`
trials of mug on rack (100 each, 10 demonstrations, seeds 1000 and 1001): 94 and 92 successes
with this fit, against 87 and 89 with the surfaces alone (the paper's fit) and 95 and 92 with
the points alone; bowl on mug 96 either way. The price: on the demonstration's own objects the
rotation is worse (`benchmarks/results/transfer.md`). A method may weigh the surfaces otherwise
(``Method.surface_weight``); at 0, interaction warping's final pose, the fit is the Kabsch
alignment of the relations' points alone. The weighted mean distance left between the
relations' points measures their disagreement (and the fits') and gives the transfer's
confidence.

:func:`settle` then plays the final, guarded approach of a skill whose demonstration ends with
the child resting on what lies ahead of it (a bowl set down on a mug; not a mug hung on a peg,
which could slide on): the child comes in along the approach direction from ``SETTLE_BACK_M``
before its placement and is released ``SETTLE_STANDOFF_M`` before its first contact with the
parent (both as reconstructed and observed). Interaction points put the demonstrated contact
where it was on the demonstration's objects; on a mug with a wider rim the bowl touches it
higher up its side, and the relative pose alone sinks the bowl into the rim.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from partwarp.geometry import (
    chamfer,
    estimate_normals,
    invert_pose,
    kabsch,
    rotation_angle,
    transform_points,
)

ICP_ITERATIONS = 30
ICP_TRIM = 0.1  # share of the worst matches left out of each update (partial overlap, outliers)
ICP_POINTS = 300  # observed points per part used by the fit
CONFIDENCE_SCALE_M = 0.005  # residual at which confidence falls to 1/e
SURFACE_WEIGHT = 0.3  # the observed surfaces' share of the final fit, against 1 for the
# relations' interaction points
SETTLE_BACK_M = 0.08  # how far before the placement the guarded approach starts: raw
# placements of `wide` bowls sat up to 56 mm deep in the mug
SETTLE_WIDTH_M = 0.002  # points this close across the approach direction collide
SETTLE_STANDOFF_M = 0.003  # release this far before the first contact of the points: the
# simulator's convex pieces bulge past the surface, and sampled surfaces meet late
RESTING_M = 0.015  # a demonstration whose child can move no further than this along the
# approach ends resting on the parent: its skill settles. Seen by the benchmark's cameras
# (`train` objects, seeds 1000-1029), bowls set on mugs could move 0.9-5.0 mm (the contact is
# hidden from them), mugs hung on pegs 52-69 mm (to the trunk)
CLEARANCE_WEIGHT = 5.0  # the share of the final fit that pushes the child clear of the parent
FACING_COS = 0.5  # parent surface within 60 degrees of square to the approach can stop the
# child; one nearer parallel to it (a peg that a handle slides along) cannot, however close


@dataclass(frozen=True, eq=False)
class Clearance:
    """The parent's interaction points kept as far from the child as in the demonstration:
    ``surface`` (n, 3), the child's reconstruction at its start; ``points`` (m, 3), the parent
    points of the chosen relations; ``gaps`` (m,), their distances to the child's
    reconstruction at the demonstrated final pose; ``weight``: the share of the final fit that
    a parent point closer than its gap can pull (together, all of them)."""

    surface: np.ndarray
    points: np.ndarray
    gaps: np.ndarray
    weight: float = CLEARANCE_WEIGHT
    tree: cKDTree = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "tree", cKDTree(self.surface))

    def matches(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For the child moved by ``T``: (source (k, 3), start frame; target (k, 3); weights)
        that push each nearest child point back out to its parent point's gap, for the k parent
        points closer than their gaps."""
        d, idx = self.tree.query(transform_points(invert_pose(T), self.points))
        close = d < self.gaps
        source = self.surface[idx[close]]
        away = transform_points(T, source) - self.points[close]
        away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-9)
        return (source, self.points[close] + self.gaps[close, None] * away,
                np.full(int(close.sum()), self.weight / len(self.points)))


@dataclass(frozen=True)
class Placement:
    """``transform`` (4, 4): child start -> placed; ``residual_m``: the weighted mean distance
    left between the relations' points; ``confidence`` = exp(-residual / 5 mm) in (0, 1]."""

    transform: np.ndarray
    residual_m: float
    confidence: float


def placement_error(T_a: np.ndarray, T_b: np.ndarray, points: np.ndarray) -> float:
    """Two-sided Chamfer (m) between ``points`` (n, 3) moved by ``T_a`` and by ``T_b``.

    Unlike a distance between the poses it does not count motions the child's shape cannot
    show: a bowl turned about its own axis is placed just as well.
    """
    return chamfer(transform_points(T_a, points), transform_points(T_b, points))


def relative_pose_error(T_a: np.ndarray, T_b: np.ndarray,
                        points: np.ndarray) -> tuple[float, float]:
    """How far apart two placements (4, 4) of a child put it: the distance (m) between the
    centroid of ``points`` (n, 3; the child at its start) moved by each, and the angle (rad)
    between their rotations.

    This is the error of the child's pose relative to the parent. The placements' own
    translations would add the rotation error times the child's distance from the world origin.
    """
    centre = np.asarray(points).mean(axis=0)[None]
    return (float(np.linalg.norm(transform_points(T_a, centre) - transform_points(T_b, centre))),
            rotation_angle(T_a[:3, :3], T_b[:3, :3]))


def fit_placement(observed: Mapping[str, np.ndarray], targets: Mapping[str, np.ndarray],
                  relations: Sequence[tuple[np.ndarray, np.ndarray]],
                  starts: Sequence[np.ndarray], rng: np.random.Generator, *,
                  weights: Sequence[float] | None = None,
                  part_shares: Mapping[str, float] | None = None,
                  surface_weight: float = SURFACE_WEIGHT,
                  clearance: Clearance | None = None) -> Placement:
    """Fit one rigid transform of the child (module docstring).

    ``observed[a]`` (n_a, 3): the child's seen part ``a``; ``targets[a]`` (m_a, 3): its
    reconstruction moved by the chosen relations (only parts present in both are used);
    ``relations``: per relation its child-side points (k, 3; the child at its start) and
    parent-side points (k, 3); ``starts``: (4, 4) initial guesses (the relations' own poses),
    the one ending with the lowest residual wins; ``weights``: the relations' (default: the
    same for each), normalised to sum 1; ``part_shares``: each observed part's share of the
    surfaces' weight (default: in proportion to its points); ``surface_weight``: the surfaces' share
    (0: the Kabsch alignment of the relations' points alone, interaction warping's final pose);
    ``clearance``: keep the parent's points as clear of the child as in the demonstration (a
    term of the ICP with the surfaces; the Kabsch fit of ``surface_weight`` 0 has none).
    """
    names = [n for n in targets if n in observed]
    if not names or not relations:
        raise ValueError("no observed child part is in a chosen relation")
    shares = np.ones(len(relations)) if weights is None else np.asarray(weights, dtype=float)
    if shares.shape != (len(relations),) or np.any(shares < 0) or shares.sum() <= 0:
        raise ValueError(f"need one non-negative weight per relation ({len(relations)}), "
                         f"not all 0; got {weights}")
    shares = shares / shares.sum()
    pinned = (np.concatenate([child for child, _ in relations]),
              np.concatenate([parent for _, parent in relations]),
              np.concatenate([np.full(len(c), w / len(c))
                              for (c, _), w in zip(relations, shares, strict=True)]))
    if surface_weight == 0:
        T = kabsch(*pinned)
        residual = _residual(T, pinned)
    else:
        clouds = [_subsample(np.asarray(observed[n]), ICP_POINTS, rng) for n in names]
        per_part = (np.array([len(c) for c in clouds], dtype=float) if part_shares is None
                    else np.array([part_shares[n] for n in names], dtype=float))
        per_part = surface_weight * per_part / per_part.sum()
        surfaces = [(cloud, cKDTree(targets[n]), np.asarray(targets[n]), share / len(cloud))
                    for cloud, n, share in zip(clouds, names, per_part, strict=True)]
        T, residual = min((_icp(surfaces, pinned, T, clearance)
                           for T in starts), key=lambda fit: fit[1])
    return Placement(T, residual, float(np.exp(-residual / CONFIDENCE_SCALE_M)))


def _residual(T: np.ndarray, pinned: tuple[np.ndarray, np.ndarray, np.ndarray]) -> float:
    """The weighted mean distance left between the relations' points moved by ``T``."""
    source, target, weight = pinned
    return float(weight @ np.linalg.norm(transform_points(T, source) - target, axis=1))


def _icp(surfaces: list[tuple[np.ndarray, cKDTree, np.ndarray, float]],
         pinned: tuple[np.ndarray, np.ndarray, np.ndarray], T: np.ndarray,
         clearance: Clearance | None) -> tuple[np.ndarray, float]:
    """Weighted trimmed ICP of ``surfaces`` (cloud, target tree, target points, weight per
    point) with the fixed correspondences ``pinned`` (source, target, weights summing to 1)
    and those of ``clearance``; the pose and the relations' weighted mean residual."""
    source, target, weight = pinned
    point_weights = np.concatenate([np.full(len(cloud), w) for cloud, _, _, w in surfaces])
    residual = np.inf
    for _ in range(ICP_ITERATIONS):
        sources, matches, dists = [], [], []
        for cloud, tree, points, _ in surfaces:
            d, idx = tree.query(transform_points(T, cloud), k=1)
            sources.append(cloud)
            matches.append(points[idx])
            dists.append(d)
        d = np.concatenate(dists)
        keep = d <= np.quantile(d, 1.0 - ICP_TRIM)
        sets = [(np.concatenate(sources)[keep], np.concatenate(matches)[keep],
                 point_weights[keep]),
                (source, target, weight)]
        if clearance is not None:
            sets.append(clearance.matches(T))
        T = kabsch(*(np.concatenate(column) for column in zip(*sets, strict=True)))
        new_residual = _residual(T, pinned)
        if abs(residual - new_residual) < 1e-7:
            break
        residual = new_residual
    return T, new_residual


def _subsample(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    return points if len(points) <= n else points[rng.choice(len(points), n, replace=False)]


def free_travel(child_points: np.ndarray, parent_points: np.ndarray, approach: np.ndarray,
                limit: float, *, width: float = SETTLE_WIDTH_M) -> float:
    """How far (m, at most ``limit``) the child can move along ``approach`` (3,) before its
    first contact with the parent.

    ``child_points`` (n, 3), ``parent_points`` (m, 3): a child point hits a parent point within
    ``width`` of its line of travel after moving their gap along the approach; parent points
    behind a child point are not in its way (a peg already through the handle), nor are those
    where the parent's surface runs along the approach (``FACING_COS``, normals from the
    points' local spread): a handle slides along a peg that fits it within ``width``.
    """
    a = np.asarray(approach, dtype=np.float64)
    a = a / np.linalg.norm(a)
    parent_points = parent_points[np.abs(estimate_normals(parent_points) @ a) >= FACING_COS]
    if not len(parent_points):
        return limit
    across = np.linalg.svd(np.eye(3) - np.outer(a, a))[0][:, :2]  # (3, 2) basis square to a
    pairs = cKDTree(child_points @ across).sparse_distance_matrix(
        cKDTree(parent_points @ across), width, output_type="ndarray")
    gaps = (parent_points[pairs["j"]] - child_points[pairs["i"]]) @ a
    gaps = gaps[gaps >= 0.0]
    return float(min(gaps.min(), limit)) if len(gaps) else limit


def ends_resting(final_child: np.ndarray, parent: np.ndarray, approach: np.ndarray) -> bool:
    """Whether a demonstration ends with the child resting on the parent: from its final
    points (n, 3) it can move no more than ``RESTING_M`` further along ``approach`` (3,)
    before touching the parent's points (m, 3) (:func:`free_travel`)."""
    return free_travel(final_child, parent, approach, SETTLE_BACK_M) <= RESTING_M


def settle(placement: np.ndarray, child_points: np.ndarray, parent_points: np.ndarray,
           approach: np.ndarray, *, back: float = SETTLE_BACK_M,
           standoff: float = SETTLE_STANDOFF_M) -> tuple[np.ndarray, float]:
    """The placement (4, 4) stopped short of first contact on a straight approach; and the
    stop (m).

    ``child_points`` (n, 3) at the placement; the child comes in along ``approach`` (3,) from
    ``back`` before it (:func:`free_travel`) and stops ``standoff`` before its first contact,
    to be released there. Returns the placement moved back by how far it stopped short
    (``(placement, 0.0)`` when the way is clear).
    """
    a = np.asarray(approach, dtype=np.float64)
    a = a / np.linalg.norm(a)
    travel = free_travel(child_points - back * a, parent_points, a, back)
    stop = 0.0 if travel >= back else back - max(travel - standoff, 0.0)
    settled = placement.copy()
    settled[:3, 3] -= stop * a
    return settled, stop


def backed_off(placement: np.ndarray, approach: np.ndarray, distance: float) -> np.ndarray:
    """(4, 4) pre-placement: the placement moved ``distance`` m against ``approach`` (3,)."""
    pre = placement.copy()
    pre[:3, 3] -= distance * np.asarray(approach)
    return pre
