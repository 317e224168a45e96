"""Where PSW's placement error on mug on rack comes from: the trial mug's partial view, the
rack's, or the demonstration (no simulator).

Per seed: category models from 5 `train` objects, one scripted demonstration on the first
training pair seen by the four benchmark cameras (as `partwarp bench` records it). Then new
`wide` (or `train`) mugs and racks, transferred four ways:

- ``seen``: both objects seen by the four cameras (the benchmark's case);
- ``complete mug``: the mug given as complete surface samples, the rack seen;
- ``complete rack``: the rack complete, the mug seen;
- ``demo's own``: the demonstration's own mug and rack in new poses, seen afresh.

Error: the placed handle opening's centre against the expert's placement of the same mug on the
same rack, square to the peg, in the mug's frame (x: from the cup to the handle, z: up the
cup). Reported per seed and way: the mean vector (a bias every trial shares), the median and
p90 length; then, over all seeds, how the error with the mug complete follows the new mug's
shape (correlation with its parameters).

    python benchmarks/offset_sources.py --seeds 1000 1001 1002 --trials 10 \\
        --out benchmarks/results/offset_sources.md
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
from common import header, write_lines
from tqdm import tqdm
from transfer import four_views, random_pose

from partwarp.category import train_category
from partwarp.objects import get_family
from partwarp.observation import Observation
from partwarp.skill import learn_skill, transfer
from partwarp.tasks import get_task
from partwarp.tasks.mug_on_rack import hang_mug_pose

WAYS = ("seen", "complete mug", "complete rack", "demo's own")
SHAPE = ("cup_height", "handle_span", "handle_reach", "handle_thickness")
MUG_Y, RACK_Y = (-0.3, -0.2), (0.075, 0.2)


def opening_error(placed: np.ndarray, mug, rack) -> np.ndarray:
    """(3,) mm: the placed handle opening's centre (``placed``: the mug's object frame -> world)
    minus the expert's, square to the peg, in the expert-placed mug's frame."""
    expert = hang_mug_pose(mug, rack)
    centre = mug.frames["handle_opening"][:3, 3]
    d = placed[:3, :3] @ centre + placed[:3, 3] - (expert[:3, :3] @ centre + expert[:3, 3])
    base, tip = rack.frames["peg_base"][:3, 3], rack.frames["peg_tip"][:3, 3]
    axis = (tip - base) / np.linalg.norm(tip - base)
    return 1e3 * expert[:3, :3].T @ (d - (d @ axis) * axis)


def one_seed(seed: int, trials: int, dist: str) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Per way the (trials, 3) errors; and the new mugs' ``SHAPE`` parameters (trials, 4)."""
    rng = np.random.default_rng(seed)
    mugs = get_family("mug").sample_many("train", 5, seed)
    racks = get_family("rack").sample_many("train", 5, seed)
    models = (train_category(mugs, rng), train_category(racks, rng))
    mug_start, rack_pose = random_pose(rng, MUG_Y), random_pose(rng, RACK_Y)
    demo = get_task("mug-on-rack").demonstrate(mugs[0], racks[0], mug_start, rack_pose, rng)
    seen_mug, seen_rack = four_views(mugs[0].transformed(mug_start),
                                     racks[0].transformed(rack_pose), rng)
    demo = dataclasses.replace(demo, child=seen_mug.clouds, parent=seen_rack.clouds,
                               viewpoints=seen_mug.viewpoints)
    skill = learn_skill(demo, *models, method="psw", rng=seed)
    errors: dict[str, list[np.ndarray]] = {w: [] for w in WAYS}
    shapes = []
    for i in range(trials):
        trial = np.random.default_rng([seed, i])
        new = (get_family("mug").sample(dist, trial), get_family("rack").sample(dist, trial))
        shapes.append([new[0].params[k] for k in SHAPE])
        for way in WAYS:  # the same new objects and poses in the first three ways
            mug, rack = (mugs[0], racks[0]) if way == "demo's own" else new
            poses = np.random.default_rng([seed, i, way == "demo's own"])
            pose = random_pose(poses, MUG_Y)
            posed_mug, posed_rack = mug.transformed(pose), rack.transformed(
                random_pose(poses, RACK_Y))
            child, parent = four_views(posed_mug, posed_rack, poses)
            if way == "complete mug":
                child = Observation(posed_mug.sample_part_points(1500, poses))
            if way == "complete rack":
                parent = Observation(posed_rack.sample_part_points(1500, poses))
            placed = transfer(skill, child, parent, rng=i + 1).placement @ pose
            errors[way].append(opening_error(placed, mug, posed_rack))
    return {w: np.array(e) for w, e in errors.items()}, np.array(shapes)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001, 1002])
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--dist", default="wide", choices=("train", "wide"))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/offset_sources.md"))
    args = parser.parse_args(argv)
    lines = [*header("Where PSW's placement error comes from: mug on rack, no simulator", argv),
             f"{args.trials} trials per seed, `{args.dist}` test objects; error of the placed "
             "handle opening's centre against the expert's, square to the peg, mug frame "
             "(x: cup -> handle, z: up), mm.", "",
             "| seed | way | mean vector (x, y, z) | median length | p90 length |",
             "|---|---|---|---|---|"]
    complete, shapes = [], []
    for seed in tqdm(args.seeds, desc="seeds"):
        errors, shape = one_seed(seed, args.trials, args.dist)
        complete.append(errors["complete mug"])
        shapes.append(shape)
        for way, e in errors.items():
            length = np.linalg.norm(e, axis=1)
            mean = ", ".join(f"{v:.1f}" for v in e.mean(axis=0))
            lines.append(f"| {seed} | {way} | ({mean}) | {np.median(length):.1f} | "
                         f"{np.percentile(length, 90):.1f} |")
    e, shape = np.concatenate(complete), np.concatenate(shapes)
    lines += ["", "With the mug complete, the error against the new mug's shape (correlation over "
              f"{len(e)} trials):", "", "| parameter | with x (cup -> handle) | with z (up) |",
              "|---|---|---|"]
    lines += [f"| {k} | {np.corrcoef(shape[:, j], e[:, 0])[0, 1]:+.2f} | "
              f"{np.corrcoef(shape[:, j], e[:, 2])[0, 1]:+.2f} |" for j, k in enumerate(SHAPE)]
    write_lines(args.out, lines)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
