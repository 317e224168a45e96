"""How well a segmenter's parts match an object's true parts (tests and benchmarks)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from partwarp.objects.base import PartObject


def nearest_part_accuracy(original: PartObject, imported: PartObject,
                          rng: np.random.Generator, n: int = 2000) -> float:
    """Share of the original's surface samples whose nearest imported part has their label."""
    names = list(imported.parts)
    trees = [cKDTree(imported.parts[k].mesh.sample(10000, seed=rng)) for k in names]
    correct = 0
    for part, points in original.sample_points(n, rng).items():
        distances = np.column_stack([tree.query(points)[0] for tree in trees])
        correct += int((np.array(names)[distances.argmin(axis=1)] == part).sum())
    return correct / n
