"""Benchmark of one-shot transfer without the simulator: accuracy on the demo's own objects,
geometric placement error on new objects, and the time of one transfer.

Mug on rack. Category models from 5 `train` objects each (default training settings); one
scripted demonstration on `train` objects, given two ways: its complete clouds (surface samples,
cameras unknown), or as the four cameras saw it, with their positions (as the simulated
benchmark does; transfers then get the cameras' positions too). Then, per method and
demonstration:

- self: the demonstration's own objects in new random upright poses, (a) their demonstration
  clouds (complete) moved there, (b) seen afresh there by the four cameras; error of the child's
  pose relative to the parent against the demonstrated one (mm at the child's centroid,
  degrees: `partwarp.skill.placement.relative_pose_error`). Transfers use seeds other than
  learning's, so the fits see other subsets of the clouds;
- new: `wide` mugs and racks, observed by four virtual depth cameras (the R-NDF layout, 1 mm
  noise); error = distance of the placed handle opening's centre from the peg axis (mm; the
  expert puts it on the axis), and the time of one transfer (fit both objects + relations +
  final pose).

    python benchmarks/transfer.py --trials 30 --out benchmarks/results/transfer.md
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
from common import header, write_lines
from tqdm import tqdm

from partwarp.category import train_category
from partwarp.geometry import (
    invert_pose,
    line_distance,
    make_pose,
    transform_points,
    yaw_matrix,
)
from partwarp.objects import get_family
from partwarp.observation import Observation
from partwarp.observe import observe_objects
from partwarp.skill import learn_skill, transfer
from partwarp.skill.placement import relative_pose_error
from partwarp.tasks import get_task

METHODS = ("psw", "iw")
DEMOS = ("complete clouds", "seen by the cameras")


def random_pose(rng: np.random.Generator, y_range: tuple[float, float]) -> np.ndarray:
    return make_pose(yaw_matrix(rng.uniform(-np.pi, np.pi)),
                     [rng.uniform(0.4, 0.5), rng.uniform(*y_range), 0.0])


def four_views(mug, rack, rng: np.random.Generator) -> tuple[Observation, Observation]:
    """The posed mug and rack as four cameras around the scene see them, with the cameras."""
    seen_mug, seen_rack = observe_objects([mug, rack], rng)
    return seen_mug, seen_rack


def seen(observation: Observation, cameras_known: bool) -> Observation:
    """The observation, without its cameras' positions unless they are known."""
    return observation if cameras_known else observation.without_viewpoints()


def peg_error(placement: np.ndarray, mug, rack) -> float:
    """Distance (m) of the placed handle-opening centre from the peg's axis."""
    opening = transform_points(placement, mug.frames["handle_opening"][None, :3, 3])[0]
    base, tip = rack.frames["peg_base"][:3, 3], rack.frames["peg_tip"][:3, 3]
    return float(line_distance(opening, base, tip - base)[0])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/transfer.md"))
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    mugs = get_family("mug").sample_many("train", 5, args.seed)
    racks = get_family("rack").sample_many("train", 5, args.seed)
    models = (train_category(mugs, rng, progress=True), train_category(racks, rng, progress=True))
    demo_mug, demo_rack = mugs[0], racks[0]
    mug_start, rack_pose = random_pose(rng, (-0.3, -0.2)), random_pose(rng, (0.075, 0.2))
    complete = get_task("mug-on-rack").demonstrate(demo_mug, demo_rack, mug_start, rack_pose, rng)
    child_seen, parent_seen = four_views(demo_mug.transformed(mug_start),
                                         demo_rack.transformed(rack_pose), rng)
    demos = {DEMOS[0]: complete,
             DEMOS[1]: dataclasses.replace(complete, child=child_seen.clouds,
                                           parent=parent_seen.clouds,
                                           viewpoints=child_seen.viewpoints)}
    rows = [(m, d) for m in METHODS for d in DEMOS]
    skills = {(m, d): learn_skill(demos[d], *models, method=m, rng=args.seed) for m, d in rows}
    results = {row: {k: [] for k in ("self_mm", "self_deg", "seen_mm", "seen_deg", "new_mm",
                                     "time_s")} for row in rows}
    for i in tqdm(range(args.trials), desc="trials"):
        trial = np.random.default_rng([args.seed, i])
        # the demonstration's own objects in new poses, their demonstration clouds moved there
        moves = [random_pose(trial, (-0.3, -0.2)), random_pose(trial, (0.075, 0.2))]
        expected = moves[1] @ invert_pose(rack_pose) @ complete.transform @ mug_start @ (
            invert_pose(moves[0]))
        moved = {d: tuple(view.moved(move @ invert_pose(start))
                          for view, move, start in zip(demos[d].observations(), moves,
                                                       (mug_start, rack_pose), strict=True))
                 for d in DEMOS}
        # the same objects at the same new poses, seen afresh by the cameras
        own_clouds = four_views(demo_mug.transformed(moves[0]), demo_rack.transformed(moves[1]),
                                trial)
        # new wide objects, seen by four cameras
        mug = get_family("mug").sample("wide", trial).transformed(random_pose(trial, (-0.3, -0.2)))
        rack = get_family("rack").sample("wide", trial).transformed(
            random_pose(trial, (0.075, 0.2)))
        mug_clouds, rack_clouds = four_views(mug, rack, trial)
        for m, d in rows:
            known = d == DEMOS[1]
            for key, (c, p) in (("self", moved[d]), ("seen", own_clouds)):
                own = transfer(skills[m, d], seen(c, known), seen(p, known), rng=i + 1).placement
                mm, rad = relative_pose_error(own, expected,
                                              np.concatenate(list(c.clouds.values())))
                results[m, d][f"{key}_mm"].append(1e3 * mm)
                results[m, d][f"{key}_deg"].append(np.degrees(rad))
            new = transfer(skills[m, d], seen(mug_clouds, known), seen(rack_clouds, known),
                           rng=i + 1)
            results[m, d]["new_mm"].append(1e3 * peg_error(new.placement, mug, rack))
            results[m, d]["time_s"].append(new.timings["total_s"])
    lines = [
        *header("One-shot transfer, mug on rack (no simulator)", argv),
        "Relations chosen: " + "; ".join(
            f"{m} ({d}): {', '.join(f'{c}-{p}' for c, p in skills[m, d].relations)}"
            for m, d in rows),
        "", f"{args.trials} trials; medians (p90).", "",
        "| method | demonstration | own objects, new poses, demo clouds: mm | degrees | own "
        "objects seen afresh: mm | degrees | new wide objects: opening to peg axis mm | share "
        "within 5 mm | transfer s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for m, d in rows:
        r = {k: np.array(v) for k, v in results[m, d].items()}

        def cell(a: np.ndarray) -> str:
            return f"{np.median(a):.1f} ({np.percentile(a, 90):.1f})"

        lines.append(f"| {m} | {d} | {cell(r['self_mm'])} | {cell(r['self_deg'])} | "
                     f"{cell(r['seen_mm'])} | {cell(r['seen_deg'])} | {cell(r['new_mm'])} | "
                     f"{(r['new_mm'] < 5).mean():.0%} | "
                     f"{np.median(r['time_s']):.2f} |")
    write_lines(args.out, lines)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
