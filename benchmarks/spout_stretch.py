"""Where the teapot's spout model puts a watering can's spout tip, with and without the stretch.

A skill learned on teapots fits a can's spout (about twice as long, the same bore) with the
teapot's spout model (``train_shape_model`` on 5 ``train`` teapot spouts,
``sample_many("train", 5, seed)``). Each of ``--n`` cans per distribution (streams
``[seed, 16, dist, i]``) gives its full spout surface (1000 samples, no camera) in its own
frame; the fit is upright with ``free_tilt``, as ``fit_object`` fits a tilting part, and
``FitOptions.stretch_std`` off, 0.3 (the benchmark's) or 1.0. Tip error: distance from the
true tip (the can's ``spout_tip`` frame) to the reconstructed point furthest along the true
spout's axis (mm). Results go to ``--out`` (.md).

    python benchmarks/spout_stretch.py --seed 0 --out benchmarks/results/spout_stretch.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from common import header, write_lines

from partwarp.objects import get_family
from partwarp.warp import FitOptions, fit_shape, train_shape_model

STRETCH_STDS = (None, 0.3, 1.0)


def tip_errors(seed: int, dist: str, n: int) -> dict[float | None, list[tuple[float, float]]]:
    """Per stretch setting, (tip error m, fitted stretch) of each of ``n`` cans."""
    spouts = [t.parts["spout"].mesh for t in get_family("teapot").sample_many("train", 5, seed)]
    model = train_shape_model(spouts, np.random.default_rng(seed), n_points=800,
                              cpd_points=150)
    rows: dict[float | None, list[tuple[float, float]]] = {s: [] for s in STRETCH_STDS}
    for i in range(n):
        can = get_family("watering_can").sample(dist, np.random.default_rng([seed, 16, i]))
        cloud = can.parts["spout"].mesh.sample(1000, seed=i)
        tip, base = can.frames["spout_tip"][:3, 3], can.frames["spout_base"][:3, 3]
        axis = (tip - base) / np.linalg.norm(tip - base)
        for std in STRETCH_STDS:
            fit = fit_shape(model, cloud, rng=i,
                            options=FitOptions(free_tilt=True, stretch_std=std))
            points = fit.points(model)
            reached = points[np.argmax(points @ axis)]
            rows[std].append((float(np.linalg.norm(reached - tip)), fit.stretch))
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n", type=int, default=10, help="cans per distribution")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/spout_stretch.md"))
    args = parser.parse_args(argv)
    lines = header("Watering-can spout tips by the teapot's spout model", argv)
    lines += ["| cans | stretch_std | tip error mm, median (max) | stretch, min-max |",
              "|---|---|---|---|"]
    for dist in ("train", "wide"):
        for std, rows in tip_errors(args.seed, dist, args.n).items():
            errors, stretches = np.array(rows).T * [[1000.0], [1.0]]
            lines.append(f"| {dist} ({args.n}) | {std if std else 'off'} | "
                         f"{np.median(errors):.1f} ({errors.max():.1f}) | "
                         f"{stretches.min():.2f}-{stretches.max():.2f} |")
            print(lines[-1], flush=True)
    write_lines(args.out, lines)


if __name__ == "__main__":
    main(sys.argv[1:])
