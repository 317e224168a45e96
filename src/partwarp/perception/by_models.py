"""Parts labelled by the shape models themselves, no prompts: the category's whole-object model
is fitted to the object's unlabelled cloud and each point takes the part of the nearest
reconstructed point; the main part's model, fitted alone, says which points it leaves
unexplained, and the whole-object fit's small parts are moved to explain them
(:func:`place_small_parts`); then the part models, fitted to the labels, relabel the points by
the nearest reconstructed part until the labels settle.

Naming objects: of the clusters on the table, each category takes the one its whole-object model
fits best (one-to-one, by the smallest total mean distance).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from partwarp.category import CategoryModel
from partwarp.conventions import Mode, RandomLike, as_generator
from partwarp.geometry import nearest_distances
from partwarp.object_fit import fit_object
from partwarp.observation import Observation
from partwarp.warp import Fit, FitOptions, fit_shape

REFIT_ROUNDS = 2  # part refits (a third changed little: seed-1000 wide mugs and racks)
SETTLED = 0.005  # a refit that changes fewer labels than this share ends the rounds
MAX_FIT_MM = 15.0  # a category whose best fit is farther than this from every cluster fits none
# (measured: wide racks fit at up to 11 mm, a 30 cm box of random points at 18 mm)
TURN_STEP_DEG = 15.0  # turns of the small parts tried about the main part's axis
SLIDES = np.linspace(-0.4, 0.4, 17)  # slides along it, in the main part's heights
PLACEMENT_POINTS = 200  # points of each side that score a small part's placement
SMALL_PART_M = 0.005  # observed points this near the main part's fit are the main part's
EXPLAINED_M = 0.015  # an observed point this far from a reconstruction costs no more
# fits on half the skills' points (500): perception only asks which part is nearest a point
FIT = FitOptions(max_points=250, visible_points=250)


def label_by_models(model: CategoryModel, points: np.ndarray, viewpoints: np.ndarray, *,
                    mode: Mode = "upright", rng: RandomLike = 0, rounds: int = REFIT_ROUNDS,
                    whole: Fit | None = None) -> np.ndarray:
    """(n,) part index (in ``model.part_names`` order) of every point of ``points`` (n, 3),
    one object's unlabelled cloud, seen from
    ``viewpoints`` (k, 3): ``model``'s whole-object fit (``whole`` if already made) labels the
    points; the main part's model, fitted to its points, says which points it leaves
    unexplained; the small parts of the whole-object fit are moved to explain those
    (:func:`place_small_parts`); then ``rounds`` refits of every part relabel the points."""
    rng = as_generator(rng)
    if whole is None:
        whole = fit_shape(model.whole, points, mode=mode, rng=rng, viewpoints=viewpoints,
                          options=FIT)
    reconstructed, parts = whole.points(model.whole), model.whole_parts
    labels = parts[cKDTree(reconstructed).query(points)[1]].astype(np.int64)
    main = int(np.bincount(parts).argmax())
    if (parts != main).any() and (labels == main).sum() >= FIT.min_points:
        shape = model.parts[model.part_names[main]]
        main_fit = fit_shape(shape, points[labels == main], mode=mode, rng=rng,
                             viewpoints=viewpoints, options=FIT)
        main_points = main_fit.points(shape)
        small = place_small_parts(main_points, reconstructed[parts != main],
                                  whole.pose[:3, 2], points)
        both = np.concatenate([main_points, small])
        both_parts = np.concatenate([np.full(len(main_points), main), parts[parts != main]])
        labels = both_parts[cKDTree(both).query(points)[1]].astype(np.int64)
    for _ in range(rounds):
        names = model.part_names
        seen = Observation({n: points[labels == i] for i, n in enumerate(names)}, viewpoints)
        fitted = fit_object(model, seen, mode=mode, variant="parts", rng=rng,
                            options=FIT).part_points(model)
        relabelled = _nearest_part(points, fitted, names, labels)
        changed = float(np.mean(relabelled != labels))
        labels = relabelled
        if changed < SETTLED:
            break
    return labels


def place_small_parts(main: np.ndarray, small: np.ndarray, up: np.ndarray,
                      points: np.ndarray) -> np.ndarray:
    """The small parts' reconstructed points ``small`` (a handle, a peg, a spout) turned about
    the main part's axis (``up`` through the centroid of ``main``, the main part's
    reconstruction) and slid along it, together, to where they best explain the ``points``
    that the main part leaves unexplained. A whole-object fit's robust loss lets the few dozen
    points of a small part go unexplained, so it leaves the part where its prior puts it: on a
    new object often beside the true one, with no point in common for the part refits to start
    from. Moved together, the small parts keep their layout (a spout opposite a handle), which
    measured better on teapots than placing each alone."""
    centre = main.mean(0)
    near_main = nearest_distances(points, main)
    unexplained = near_main > SMALL_PART_M
    if not unexplained.any():
        return small
    left, cap = points[unexplained], np.minimum(near_main[unexplained], EXPLAINED_M)
    # even subsets of both sides score the placements, at a fraction of the cost
    keep = _even(len(left), PLACEMENT_POINTS)
    probe = small[_even(len(small), PLACEMENT_POINTS // 2)] - centre
    slides = SLIDES * np.ptp((main - centre) @ up)
    with threadpool_limits(limits=1, user_api="blas"):  # small products: threads only contend
        turn, slide = _search(probe, left[keep], cap[keep], cKDTree(points), centre, up, slides)
    return (small - centre) @ turn.T + centre + slide * up


def _search(probe: np.ndarray, left: np.ndarray, cap: np.ndarray, seen: cKDTree,
            centre: np.ndarray, up: np.ndarray, slides: np.ndarray) -> tuple[np.ndarray, float]:
    """The turn (3, 3) and slide (m) of :func:`place_small_parts`, every placement at once: the
    points left, moved by each placement's inverse, against one tree of the part's points (the
    same distances as moving the part)."""
    angles = np.radians(np.arange(0.0, 360.0, TURN_STEP_DEG))
    turns = Rotation.from_rotvec(angles[:, None] * up).as_matrix()  # (a, 3, 3)
    offsets = centre + slides[:, None] * up  # (s, 3)
    # left in each placement's part frame: turn^T (left - offset), (a, s, n, 3)
    back = np.einsum("sni,aij->asnj", left[None] - offsets[:, None], turns)
    gaps = cKDTree(probe).query(back.reshape(-1, 3))[0].reshape(*back.shape[:3])
    moved = np.einsum("kj,aij->aki", probe, turns)[:, None] + offsets[None, :, None]
    on_surface = seen.query(moved.reshape(-1, 3))[0].reshape(*moved.shape[:3])
    cost = np.minimum(gaps, cap).mean(2) + np.minimum(on_surface, EXPLAINED_M).mean(2)
    turn, slide = np.unravel_index(int(np.argmin(cost)), cost.shape)  # the first of equals
    return turns[turn], float(slides[slide])


def _even(n: int, k: int) -> np.ndarray:
    """Indices of at most ``k`` of ``n`` items, evenly spaced."""
    return np.unique(np.linspace(0, n - 1, min(n, k)).astype(np.int64))


def _nearest_part(points: np.ndarray, parts: Mapping[str, np.ndarray], names: Sequence[str],
                  labels: np.ndarray) -> np.ndarray:
    """Each point's nearest reconstructed part; parts that were not fitted keep their points."""
    distances = np.full((len(points), len(names)), np.inf)
    for i, name in enumerate(names):
        if name in parts:
            distances[:, i] = nearest_distances(points, parts[name])
    out = np.argmin(distances, axis=1)
    unfitted = ~np.isfinite(distances).any(1)
    out[unfitted] = labels[unfitted]
    return out


def match_categories(clouds: Sequence[np.ndarray], models: Mapping[str, CategoryModel],
                     viewpoints: np.ndarray, *, modes: Mapping[str, Mode] | None = None,
                     rng: RandomLike = 0) -> dict[str, tuple[int, Fit]]:
    """Object name -> index of the cloud its model fits best, one cloud each, and that fit of
    its whole-object model (object name -> pose mode in ``modes``, default upright).
    ValueError if a model fits no cloud within ``MAX_FIT_MM`` or there
    are fewer clouds than models."""
    rng = as_generator(rng)
    if len(clouds) < len(models):
        raise ValueError(f"{len(models)} objects ({', '.join(models)}) were asked for but "
                         f"{len(clouds)} were found on the table")
    modes = modes or {}
    fits = [[fit_shape(model.whole, cloud, mode=modes.get(name, "upright"), rng=rng,
                       viewpoints=viewpoints, options=FIT) for cloud in clouds]
            for name, model in models.items()]
    cost = np.array([[fit.chamfer_m for fit in row] for row in fits])
    rows, cols = linear_sum_assignment(cost)
    for row, col in zip(rows, cols, strict=True):
        if cost[row, col] * 1000 > MAX_FIT_MM:
            name = list(models)[row]
            raise ValueError(f"the {name} model fits nothing on the table: its best fit is "
                             f"{cost[row, col] * 1000:.0f} mm from the points (at most "
                             f"{MAX_FIT_MM:.0f} mm)")
    chosen = dict(zip(rows.tolist(), cols.tolist(), strict=True))
    return {name: (chosen[i], fits[i][chosen[i]]) for i, name in enumerate(models)}
