"""Benchmark of perception's part labels, by prompts and by the models, on the same scenes.

Each scene holds one object (mugs from the ``train`` and ``wide`` distributions, racks, bowls,
teapots) standing on the table at a random yaw and spot (stream ``[seed, case, scene]``), seen
by the four R-NDF cameras of the simulator (:func:`partwarp.sim.cameras.rndf_cameras`).
:func:`partwarp.perception.perceive.perceive` finds it without labels and labels its parts:

- ``prompts``: ``--k`` clicks per part placed from the true masks on the frame that shows the
  smallest part best (:func:`partwarp.perception.prompts.click_prompts`), the built-in segmenter,
  carried to every point;
- ``models``: the category's models (trained on 5 ``train`` objects of ``[seed]``), no clicks.

Per part: accuracy = share of the part's true points (the renderer's label of the pixel each
point came from) that got its label. A scene needs re-prompting when a part came out missing
or mostly another part's (:class:`partwarp.perception.perceive.Score`). Time: perception alone
(rendering excluded), one core.

    python benchmarks/perception.py --seed 0 --out benchmarks/results/perception.md
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import header, write_lines
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from partwarp.cache import ModelCache
from partwarp.geometry import make_pose
from partwarp.objects import get_family
from partwarp.perception.perceive import perceive, score
from partwarp.perception.prompts import Prompts, best_prompt_frame, click_prompts
from partwarp.sim.cameras import DEFAULT_RESOLUTION, render_frame, rndf_cameras
from partwarp.sim.world import TABLE_Z, World

CASES = (("mug", "train"), ("mug", "wide"), ("rack", "train"), ("rack", "wide"),
         ("bowl", "wide"), ("teapot", "train"), ("teapot", "wide"))
ROUTES = ("prompts", "models")


def run_scene(world: World, family: str, dist: str, rng: np.random.Generator, k: int,
              resolution: tuple[int, int], models: dict) -> dict[str, tuple[dict, bool, float]]:
    """Route -> (part -> accuracy, needs re-prompting, seconds) on one new scene."""
    built = get_family(family).sample(dist, rng)
    world.reset()
    pose = make_pose(Rotation.from_rotvec([0, 0, rng.uniform(-np.pi, np.pi)]),
                     [rng.uniform(0.4, 0.5), rng.uniform(-0.1, 0.1), TABLE_Z])
    body = world.spawn(built, pose, fixed=True)
    frames = [render_frame(world, c, {family: body}, f"cam{i}")
              for i, c in enumerate(rndf_cameras(resolution))]
    parts = {family: list(built.parts)}
    out = {}
    for route in models:
        if route == "prompts":
            best = best_prompt_frame(frames, parts)
            clicks = click_prompts(frames[best], family, parts[family], k, rng)
            found = perceive(frames, prompts=Prompts(frames[best].name, {family: clicks}))
        else:
            found = perceive(frames, {family: models[route]}, rng=rng)
        scored = score(found, frames, parts)
        accuracy = {p.split("/", 1)[1]: a for p, a in scored.accuracy.items()}
        out[route] = accuracy, scored.needs_reprompt, found.seconds
    return out


def measure(world: World, resolution: tuple[int, int], scenes: int, k: int, seed: int,
            routes: list[str]) -> list[str]:
    """The Markdown lines of one resolution's table."""
    cache = ModelCache()
    rows, reprompts, times = [], dict.fromkeys(routes, 0), {r: [] for r in routes}
    for c, (family, dist) in enumerate(CASES):
        trained = {"prompts": None}
        if "models" in routes:
            trained["models"] = cache.train(get_family(family).sample_many("train", 5, seed),
                                            np.random.default_rng(seed))
        results = [run_scene(world, family, dist, np.random.default_rng([seed, c, s]), k,
                             resolution, {r: trained[r] for r in routes})
                   for s in range(scenes)]
        for route in routes:
            n_re = sum(r[route][1] for r in results)
            reprompts[route] += n_re
            times[route] += [r[route][2] for r in results]
            for part in get_family(family).sample(dist, np.random.default_rng(0)).parts:
                acc = np.array([r[route][0].get(part, 0.0) for r in results])
                rows.append(f"| {family} {dist} | {part} | {route} | {np.median(acc):.3f} | "
                            f"{acc.mean():.3f} | {acc.min():.3f} | {(acc >= 0.97).mean():.0%} "
                            f"| {n_re}/{len(results)} |")
                print(rows[-1], flush=True)
    total = scenes * len(CASES)
    lines = [f"## {resolution[0]} x {resolution[1]}", "",
             "| case | part | route | median | mean | worst | scenes >= 0.97 | re-prompt |",
             "|---|---|---|---|---|---|---|---|", *rows, ""]
    for route in routes:
        lines.append(f"- {route}: re-prompting needed in {reprompts[route]}/{total} scenes "
                     f"({reprompts[route] / total:.1%}); perception of a scene median "
                     f"{np.median(times[route]):.2f} s, max {np.max(times[route]):.2f} s.")
    return [*lines, ""]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=10, help="scenes per case")
    ap.add_argument("--k", type=int, default=3, help="prompts per part")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--routes", nargs="+", choices=ROUTES, default=list(ROUTES))
    ap.add_argument("--resolution", nargs="+", default=["x".join(map(str, DEFAULT_RESOLUTION))],
                    help="camera image sizes WxH, one table each (R-NDF's: 640x480)")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    resolutions = [tuple(int(n) for n in r.split("x")) for r in args.resolution]
    lines = header("Perception: per-point part label accuracy, by prompts and by the models",
                   argv) + [
        f"{args.scenes} scenes per case, one object each at a random yaw and spot; the 4 R-NDF "
        f"cameras; prompts: {args.k} automatic clicks per part on the frame showing the "
        "smallest part best, the built-in segmenter; models: 5 `train` objects per category. "
        "Accuracy: share of a part's true points given its label (per scene; median, mean and "
        "worst over scenes; a part left unlabelled counts 0). Re-prompt: scenes where a part "
        "came out missing or mostly another part's.", ""]
    with World() as world, threadpool_limits(1):  # one core, as the benchmark's workers
        for resolution in resolutions:
            lines += measure(world, (resolution[0], resolution[1]), args.scenes, args.k,
                             args.seed, args.routes)
    if args.out:
        write_lines(args.out, lines)


if __name__ == "__main__":
    main()
