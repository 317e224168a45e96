"""Parts by prompts: a few pixels per part on one image, carried to every view in 3D.

A user clicks 2-5 pixels on each part of an object in one frame. A promptable segmenter
(:class:`PromptSegmenter`: the built-in :class:`~partwarp.perception.grow.RegionGrowing`, or
:class:`~partwarp.perception.sam.SamSegmenter`) turns them into one 2D mask per part; the
object's fused points (:class:`~partwarp.perception.scene.ScenePoints`) that the prompted camera
saw take the mask's label there (reprojection, checked against that frame's depth), and those
it did not see (the far side) the label a random walk over the points most likely reaches
(weak across concave folds, where parts meet). Nobody prompts the other views.

Prompts file (JSON; pixels are (u, v): column, row)::

    {"format": "partwarp.prompts", "version": 1, "frame": "cam0",
     "objects": {"mug": {"cup": [[u, v], ...], "handle": [[u, v], ...]}}}
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from partwarp.conventions import OutputExistsError, RandomLike, as_generator, check_writable
from partwarp.fileformat import FormatError, check_header
from partwarp.perception.frames import Frame
from partwarp.perception.scene import ScenePoints
from partwarp.perception.walk import concave_fold, point_normals, random_walk

FORMAT, VERSION = "partwarp.prompts", 1
VISIBLE_TOL_M = 0.005  # a point this close to the prompted frame's depth was seen there
SURFACE_NEIGHBOURS = 8  # the kNN graph that carries labels to the points no prompt saw ...
SURFACE_CONCAVE = 16.0  # ... and how weak a concave fold makes its edges
CLICK_MARGIN_PX = 2.0  # automatic clicks keep this far inside their part, near its middle
CLICK_RIDGE = 0.5  # where it is (at least this deep compared with the deepest pixel near by:
# a user clicks a part's face, not its outline, whose clicks let a handle take a cup's face) ...
CLICK_APART_PX = 3.0  # ... and this far from any other part; the first in the part's middle,
CLICK_MIDDLE = 0.8  # this deep inside it compared with its deepest pixel


class PromptsError(FormatError):
    """A prompts file that cannot be read: missing, not JSON, foreign, or malformed."""


@dataclass(frozen=True, eq=False)
class Prompts:
    """Pixel prompts on the frame named ``frame``: ``objects`` maps object name -> part name
    -> (k, 2) int array of pixels (u = column, v = row)."""

    frame: str
    objects: Mapping[str, Mapping[str, np.ndarray]]

    def __post_init__(self) -> None:
        checked: dict[str, dict[str, np.ndarray]] = {}
        for obj, parts in self.objects.items():
            checked[obj] = {}
            for part, pixels in parts.items():
                arr = np.asarray(pixels)
                if arr.size == 0:  # an empty list is float to numpy; check_prompts refuses it
                    arr = np.zeros((0, 2), dtype=np.int64)
                if arr.ndim != 2 or arr.shape[1] != 2 or not np.issubdtype(arr.dtype, np.integer):
                    raise ValueError(f"prompts for {obj}/{part}: need a (k, 2) integer array of "
                                     f"(u, v) pixels, got {arr.dtype} {arr.shape}")
                checked[obj][part] = arr.astype(np.int64)
        object.__setattr__(self, "objects", checked)


def check_prompts(prompts: Prompts, frames: Sequence[Frame]) -> int:
    """The index of the prompted frame in ``frames``; ValueError naming the prompt if that
    frame is unknown, a part has no prompts, or a pixel lies outside the image."""
    names = [f.name for f in frames]
    if prompts.frame not in names:
        raise ValueError(f"prompts are on frame {prompts.frame!r}, which is not among the "
                         f"frames {names}")
    index = names.index(prompts.frame)
    for obj, parts in prompts.objects.items():
        if not parts:
            raise ValueError(f"prompts for {obj!r} name no part")
        for part, pixels in parts.items():
            check_pixels(pixels, frames[index], f"{obj}/{part}")
    return index


def check_pixels(pixels: np.ndarray, frame: Frame, what: str) -> None:
    """ValueError naming ``what`` unless ``pixels`` (k, 2) are k >= 1 pixels of ``frame``."""
    pixels = np.asarray(pixels).reshape(-1, 2)
    if len(pixels) == 0:
        raise ValueError(f"prompts for {what}: no pixel (give 2-5 per part)")
    w, h = frame.size
    outside = (pixels[:, 0] < 0) | (pixels[:, 0] >= w) | (pixels[:, 1] < 0) | (pixels[:, 1] >= h)
    if outside.any():
        u, v = pixels[np.argmax(outside)]
        raise ValueError(f"prompt for {what}: pixel (u={u}, v={v}) lies outside frame "
                         f"{frame.name!r}'s {w}x{h} image (u in 0..{w - 1}, v in 0..{h - 1})")


def save_prompts(path: str | Path, prompts: Prompts, overwrite: bool = False) -> Path:
    """Write ``prompts`` as a prompts file; an existing file is kept unless ``overwrite``."""
    path = check_writable(path)
    if path.exists() and not overwrite:
        raise OutputExistsError(f"{path} exists; pass overwrite (--force)")
    body = {"format": FORMAT, "version": VERSION, "frame": prompts.frame,
            "objects": {obj: {part: pixels.tolist() for part, pixels in parts.items()}
                        for obj, parts in prompts.objects.items()}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(body, indent=1) + "\n")
    return path


def load_prompts(path: str | Path) -> Prompts:
    """The prompts of the file at ``path``; PromptsError naming it if it cannot be read."""
    path = Path(path)
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise PromptsError(f"{path}: no such prompts file") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise PromptsError(f"{path}: not readable JSON ({exc})") from exc
    meta = check_header(meta, FORMAT, VERSION, path, PromptsError)
    frame, objects = meta.get("frame"), meta.get("objects")
    if not isinstance(frame, str) or not isinstance(objects, dict) or not all(
            isinstance(parts, dict) for parts in objects.values()):
        raise PromptsError(f"{path}: needs a 'frame' name and 'objects': "
                           "{object: {part: [[u, v], ...]}}")
    try:
        return Prompts(frame, {obj: {part: np.asarray(pixels) for part, pixels in parts.items()}
                               for obj, parts in objects.items()})
    except ValueError as exc:
        raise PromptsError(f"{path}: {exc}") from exc


class PromptSegmenter(Protocol):
    """A promptable 2D segmenter."""

    def segment(self, frame: Frame, prompts: Mapping[str, np.ndarray],
                region: np.ndarray) -> dict[str, np.ndarray]:
        """part -> (H, W) bool mask of ``frame``, disjoint and inside ``region`` (the object's
        pixels): each part's prompts (k, 2) pixels are its positives, the others' its
        negatives."""
        ...


def object_region(frames: Sequence[Frame], obj: ScenePoints, index: int) -> np.ndarray:
    """(H, W) bool: the pixels of frame ``index`` that ``obj``'s points came from."""
    h, w = frames[index].depth.shape
    region = np.zeros(h * w, dtype=bool)
    region[obj.pixel[obj.frame == index]] = True
    return region.reshape(h, w)


def prompted_object(objects: Sequence[ScenePoints], prompted: int,
                    prompts_for_object: Mapping[str, np.ndarray], frame: Frame) -> int:
    """The index of the object in ``objects`` whose pixels in frame ``prompted`` hold most of
    the prompts (the one the user clicked on); ValueError if the prompts hit none."""
    width = frame.size[0]
    flat = np.concatenate([np.asarray(px).reshape(-1, 2) @ [1, width]
                           for px in prompts_for_object.values()])
    hits = [int(np.isin(flat, o.pixel[o.frame == prompted]).sum()) for o in objects]
    if not hits or max(hits) == 0:
        raise ValueError(f"no prompt of {sorted(prompts_for_object)} falls on an object seen "
                         f"in frame {frame.name!r}")
    return int(np.argmax(hits))


def carry_labels(frames: Sequence[Frame], obj: ScenePoints, prompted: int,
                 masks: Mapping[str, np.ndarray], *,
                 visible_tol_m: float = VISIBLE_TOL_M) -> np.ndarray:
    """(n,) part index (in the order of ``masks``) of every point of ``obj``, -1 for none.

    A point that frame ``prompted`` saw (projected there, its depth within ``visible_tol_m``
    of the frame's) takes the mask's label at its pixel; every other point the label a random
    walk over the object's points most likely reaches (weak across concave folds, where parts
    meet). Only if no mask labels any point do all stay -1."""
    frame = frames[prompted]
    image = np.full(frame.depth.shape, -1, dtype=np.int64)
    for i, mask in enumerate(masks.values()):
        image[np.asarray(mask, dtype=bool) & (image < 0)] = i
    pixels, z = frame.project(obj.points)
    seen = pixels[:, 0] >= 0
    u, v = pixels[seen, 0], pixels[seen, 1]
    seen[seen] = np.abs(frame.depth[v, u] - z[seen]) < visible_tol_m
    labels = np.full(len(obj), -1, dtype=np.int64)
    labels[seen] = image[pixels[seen, 1], pixels[seen, 0]]
    own = obj.frame == prompted  # the prompted frame's own points: their pixel, exactly
    labels[own] = image.ravel()[obj.pixel[own]]
    return _spread(frames, obj, labels)


def _spread(frames: Sequence[Frame], obj: ScenePoints, labels: np.ndarray) -> np.ndarray:
    """``labels`` with every -1 replaced: by a random walk over the kNN graph of the points
    (weak across concave folds, where parts meet), else by the nearest labelled point."""
    known = labels >= 0
    if not known.any() or known.all():
        return labels
    points = obj.points
    k = min(SURFACE_NEIGHBOURS + 1, len(points))
    _, near = cKDTree(points).query(points, k)
    a, b = np.repeat(np.arange(len(points)), k - 1), near[:, 1:].ravel()
    fold = concave_fold(points, point_normals(frames, obj.frame, obj.pixel), a, b)
    out = random_walk(a, b, np.exp(-SURFACE_CONCAVE * fold), labels, int(labels.max()) + 1)
    lost = out < 0
    if lost.any():
        _, nearest = cKDTree(points[known]).query(points[lost])
        out[lost] = labels[np.flatnonzero(known)[nearest]]
    return out


def label_by_prompts(frames: Sequence[Frame], obj: ScenePoints,
                     prompts_for_object: Mapping[str, np.ndarray], prompted: int,
                     segmenter: PromptSegmenter) -> np.ndarray:
    """(n,) part index (in the order of ``prompts_for_object``) of every point of ``obj``, from
    prompts on frame ``prompted``; -1 only if no mask labelled any point."""
    if not prompts_for_object:
        raise ValueError("label_by_prompts needs prompts for at least one part")
    frame = frames[prompted]
    for part, pixels in prompts_for_object.items():
        check_pixels(pixels, frame, part)
    masks = segmenter.segment(frame, prompts_for_object, object_region(frames, obj, prompted))
    return carry_labels(frames, obj, prompted, {p: masks[p] for p in prompts_for_object})


def part_masks(frame: Frame, object_name: str, parts: Sequence[str]) -> dict[str, np.ndarray]:
    """part -> (H, W) bool: the true pixels of ``object_name``'s parts in ``frame`` (from its
    simulator labels ``"object/part"``; all False for a part it does not show)."""
    if frame.truth is None:
        raise ValueError(f"frame {frame.name!r} has no truth labels to click prompts from")
    return {p: frame.truth == frame.truth_names.index(f"{object_name}/{p}")
            if f"{object_name}/{p}" in frame.truth_names else np.zeros(frame.depth.shape, bool)
            for p in parts}


def click_prompts(frame: Frame, object_name: str, parts: Sequence[str], k: int = 3,
                  rng: RandomLike = 0) -> dict[str, np.ndarray]:
    """Prompts as a user would click them, from ``frame``'s truth labels: ``k`` pixels (u, v)
    per part, inside its true mask, away from its border and from the other parts, spread
    apart (the first at random in the part's middle, each next the farthest from those
    before). A part with no visible pixel is absent."""
    if k < 1:
        raise ValueError(f"need at least one click per part, got k={k}")
    rng = as_generator(rng)
    masks = part_masks(frame, object_name, parts)  # refuses a frame without truth
    anything = np.asarray(frame.truth) >= 0
    clicks = {}
    for part, mask in masks.items():
        if not mask.any():
            continue
        inside = ndimage.distance_transform_edt(mask)
        near = ndimage.maximum_filter(inside, size=2 * int(inside.max()) + 1)
        ok = mask & (inside >= max(1.0, min(CLICK_MARGIN_PX, 0.5 * inside.max())))
        ok &= inside >= CLICK_RIDGE * near
        others = anything & ~mask
        if others.any():
            apart = ok & (ndimage.distance_transform_edt(~others) > CLICK_APART_PX)
            ok = apart if apart.any() else ok
        candidates = np.argwhere(ok)[:, ::-1]  # (u, v)
        depth_in = inside[candidates[:, 1], candidates[:, 0]]
        middle = np.flatnonzero(depth_in >= CLICK_MIDDLE * depth_in.max())
        chosen = [candidates[rng.choice(middle)]]
        gap = np.full(len(candidates), np.inf)
        for _ in range(min(k, len(candidates)) - 1):
            gap = np.minimum(gap, ((candidates - chosen[-1]) ** 2).sum(axis=1))
            chosen.append(candidates[np.argmax(gap)])
        clicks[part] = np.array(chosen, dtype=np.int64)
    return clicks


def best_prompt_frame(frames: Sequence[Frame], parts: Mapping[str, Sequence[str]]) -> int:
    """The index of the frame that shows the least visible part of the objects best (``parts``:
    object name -> its parts; the most pixels of the smallest part, by the truth labels): the
    one a user would prompt."""
    def smallest(frame: Frame) -> int:
        return min(int(m.sum()) for name, names in parts.items()
                   for m in part_masks(frame, name, names).values())
    return max(range(len(frames)), key=lambda i: smallest(frames[i]))
