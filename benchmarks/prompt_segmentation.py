"""Benchmark of parts by prompts: clicks on one image, labels on every fused point.

Each scene holds one object (mugs from the ``train`` and ``wide`` distributions, racks, bowls,
teapots) standing on the table at a random yaw and spot, seen by the four R-NDF cameras of the
simulator (:func:`partwarp.sim.cameras.rndf_cameras`). The object is found without labels
(:func:`partwarp.perception.scene.objects_on_table`); ``--k`` prompts per part are clicked
automatically (:func:`partwarp.perception.prompts.click_prompts`) on the frame that shows the
smallest part best, segmented by the built-in backend and carried to all the object's points.

Per part: accuracy = share of the part's true points (the renderer's label of the pixel each
point came from) that got its label. A scene needs re-prompting when a part came out missing
(under 10 points) or most of a part's labelled points truly belong to another part.

    python benchmarks/prompt_segmentation.py --out benchmarks/results/prompt_segmentation.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from common import header, write_lines
from scipy.spatial.transform import Rotation

from partwarp.geometry import make_pose
from partwarp.objects import get_family
from partwarp.perception.grow import RegionGrowing
from partwarp.perception.prompts import (
    best_prompt_frame,
    carry_labels,
    click_prompts,
    object_region,
)
from partwarp.perception.scene import ScenePoints, fuse_frames, objects_on_table
from partwarp.sim.cameras import DEFAULT_RESOLUTION, render_frame, rndf_cameras
from partwarp.sim.world import TABLE_Z, World

CASES = (("mug", "train"), ("mug", "wide"), ("rack", "train"), ("bowl", "train"),
         ("teapot", "train"))
MISSING_POINTS = 10


def truth_of(frames, obj: ScenePoints) -> np.ndarray:
    """(n,) the truth label index of every point of ``obj`` (-1: none)."""
    return np.array([frames[f].truth.ravel()[p] for f, p in zip(obj.frame, obj.pixel,
                                                                 strict=True)], dtype=np.int64)


def run_scene(world: World, family: str, dist: str, seed: int, k: int, resolution, segmenter):
    """Per-part accuracy, accuracy over all points, whether the scene needs re-prompting."""
    rng = np.random.default_rng([seed, k])
    built = get_family(family).sample(dist, rng)
    world.reset()
    pose = make_pose(Rotation.from_rotvec([0, 0, rng.uniform(-np.pi, np.pi)]),
                     [rng.uniform(0.4, 0.5), rng.uniform(-0.1, 0.1), TABLE_Z])
    body = world.spawn(built, pose, fixed=True)
    frames = [render_frame(world, c, {family: body}, f"cam{i}")
              for i, c in enumerate(rndf_cameras(resolution))]
    obj = objects_on_table(fuse_frames(frames))[0]
    parts = list(built.parts)
    prompted = best_prompt_frame(frames, {family: parts})
    clicks = click_prompts(frames[prompted], family, parts, k, rng)
    masks = segmenter.segment(frames[prompted], clicks,
                              object_region(frames, obj, prompted))
    labels = carry_labels(frames, obj, prompted, masks)
    names = frames[0].truth_names
    truth = truth_of(frames, obj)
    predicted = np.full(len(obj), -1)
    for i, part in enumerate(masks):
        predicted[labels == i] = names.index(f"{family}/{part}")
    accuracy, reprompt = {}, False
    overall = float((predicted[truth >= 0] == truth[truth >= 0]).mean())
    for part in parts:
        index = names.index(f"{family}/{part}")
        accuracy[part] = float((predicted[truth == index] == index).mean())
        mine = truth[predicted == index]
        reprompt |= len(mine) < MISSING_POINTS or (mine == index).mean() < 0.5
    return accuracy, overall, reprompt


def measure(world: World, resolution: tuple[int, int], scenes: int, k: int) -> list[str]:
    """The Markdown lines of one resolution's table."""
    segmenter, rows, reprompts, total = RegionGrowing(), [], 0, 0
    start = time.process_time()
    for family, dist in CASES:
        results = [run_scene(world, family, dist, s, k, resolution, segmenter)
                   for s in range(scenes)]
        n_re = sum(r for _, _, r in results)
        reprompts, total = reprompts + n_re, total + len(results)
        overall = np.array([o for _, o, _ in results])
        for part in results[0][0]:
            acc = np.array([a[part] for a, _, _ in results])
            rows.append(f"| {family} {dist} | {part} | {np.median(acc):.3f} | {acc.mean():.3f} "
                        f"| {acc.min():.3f} | {(acc >= 0.97).mean():.0%} | "
                        f"{np.median(overall):.3f} | {n_re}/{len(results)} |")
            print(rows[-1], flush=True)
    cpu = time.process_time() - start
    return [f"## {resolution[0]} x {resolution[1]}", "",
            "| case | part | median | mean | worst | scenes >= 0.97 | all points, median "
            "| re-prompt |", "|---|---|---|---|---|---|---|---|", *rows, "",
            f"Re-prompting needed in {reprompts}/{total} scenes ({reprompts / total:.1%}); "
            f"CPU {cpu:.0f} s ({cpu / total:.1f} s a scene, rendering included).", ""]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=20, help="scenes per case")
    ap.add_argument("--k", type=int, default=3, help="prompts per part")
    ap.add_argument("--resolution", nargs="+", default=["x".join(map(str, DEFAULT_RESOLUTION))],
                    help="camera image sizes WxH, one table each (R-NDF's: 640x480)")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    resolutions = [tuple(int(n) for n in r.split("x")) for r in args.resolution]
    lines = header("Parts by prompts: per-point label accuracy", argv) + [
        f"{args.scenes} scenes per case, one object each at a random yaw and spot; the 4 R-NDF "
        f"cameras; {args.k} automatic clicks per part on the frame showing the smallest part "
        "best; the built-in backend (`RegionGrowing`, defaults). Accuracy: share of a part's "
        "true points given its label (per scene; median, mean and worst over scenes); all "
        "points: the same over all the object's points. Re-prompt: scenes where a part came "
        "out missing or mostly another part's (the script's docstring).", ""]
    world = World()
    for resolution in resolutions:
        lines += measure(world, (resolution[0], resolution[1]), args.scenes, args.k)
    if args.out:
        write_lines(args.out, lines)


if __name__ == "__main__":
    main()
