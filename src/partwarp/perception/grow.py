"""The built-in promptable segmenter: a seeded random walk over one RGB-D image's pixels.

Every prompted pixel seeds its part; every other pixel of the object's region takes the part a
random walk from it most likely reaches first (:mod:`partwarp.perception.walk`) over the
8-neighbour pixel graph, whose edges are weak where a boundary between parts shows: a concave
fold (parts meet at concave creases), a jump in depth (one part seen in front of another), a
change of colour. A simulator paints every part the same grey, so geometry does the work;
colour helps on real images. No model, no download.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from partwarp.perception.frames import Frame
from partwarp.perception.walk import concave_fold, grid_normals, random_walk

_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))  # each undirected 8-neighbour pair once


class RegionGrowing:
    """Seeded random-walker segmentation on depth and colour.

    An edge between neighbouring pixels has weight exp(-(concave * fold + jump * gap +
    color * change)): ``fold`` the concave turn of the normals across it (0..2), ``gap`` how
    many pixel footprints its 3D step is longer than its pixel step (a depth jump), ``change``
    the largest colour channel difference (0..1).
    """

    def __init__(self, *, concave: float = 16.0, jump: float = 2.0, color: float = 5.0) -> None:
        if min(concave, jump, color) < 0:
            raise ValueError(f"random walker weights must be >= 0, got concave={concave}, "
                             f"jump={jump}, color={color}")
        self.concave, self.jump, self.color = concave, jump, color

    def segment(self, frame: Frame, prompts: Mapping[str, np.ndarray],
                region: np.ndarray) -> dict[str, np.ndarray]:
        """part -> (H, W) bool mask: disjoint, inside ``region``; a pixel no seed can reach
        (a piece of the region without prompts) is in no mask; prompts outside ``region`` are
        ignored (their part may come out empty); a pixel prompted twice goes to the first."""
        region = np.asarray(region, dtype=bool) & frame.valid
        index = np.full(region.shape, -1, dtype=np.int64)
        index[region] = np.arange(region.sum())
        label = np.full(int(region.sum()), -1, dtype=np.int64)
        for i, pixels in enumerate(prompts.values()):
            pixels = np.asarray(pixels, dtype=np.int64).reshape(-1, 2)
            node = index[pixels[:, 1], pixels[:, 0]]
            node = node[node >= 0]
            label[node[label[node] < 0]] = i
        masks = {name: np.zeros(region.shape, dtype=bool) for name in prompts}
        if not (label >= 0).any():
            return masks
        a, b, weight = self._edges(frame, region, index)
        chosen = random_walk(a, b, weight, label, len(prompts))
        rows, cols = np.nonzero(region)
        for i, name in enumerate(prompts):
            masks[name][rows[chosen == i], cols[chosen == i]] = True
        return masks

    def _edges(self, frame: Frame, region: np.ndarray, index: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        points = frame.world_points()[region]
        normals = grid_normals(frame, region)[region]
        colors = frame.color[region].astype(np.float64) / 255.0
        a, b, pixel_step = _pairs(index)
        length = np.linalg.norm(points[b] - points[a], axis=1)
        # one pixel's footprint at that depth: a 3D step many of them long is a depth jump
        footprint = np.linalg.norm(points[a] - frame.position, axis=1) / frame.intrinsics[0, 0]
        gap = np.maximum(length / (footprint * pixel_step) - 1.0, 0.0)
        change = np.abs(colors[b] - colors[a]).max(axis=1)
        fold = concave_fold(points, normals, a, b)
        return a, b, np.exp(-(self.concave * fold + self.jump * gap + self.color * change))


def _pairs(index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Node pairs (a, b) of the 8-neighbour pixels both inside the region of ``index``, and
    their distance in pixels (1 or sqrt 2)."""
    h, w = index.shape
    firsts, seconds, steps = [], [], []
    for dv, du in _NEIGHBOURS:
        a = index[max(0, -dv):h - max(0, dv), max(0, -du):w - max(0, du)]
        b = index[max(0, dv):h - max(0, -dv), max(0, du):w - max(0, -du)]
        both = (a >= 0) & (b >= 0)
        firsts.append(a[both])
        seconds.append(b[both])
        steps.append(np.full(int(both.sum()), np.hypot(dv, du)))
    return np.concatenate(firsts), np.concatenate(seconds), np.concatenate(steps)
