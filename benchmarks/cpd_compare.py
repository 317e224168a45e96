"""Compare CPD libraries (pycpd, probreg) on our part shapes: speed and registration accuracy.

Run: ``python benchmarks/cpd_compare.py --out benchmarks/results/cpd_compare.md``.
For each part category, 5 ``train`` objects are sampled; the first is warped onto each other one
with non-rigid CPD on 500 farthest-point samples, in the same normalised units (centred on the
source, divided by its RMS radius). Reported: wall time per registration and the two-sided
Chamfer (mm) between warped source and target, before and after.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from partwarp.geometry import chamfer, farthest_point_sampling
from partwarp.objects import get_family
from partwarp.warp.registration import register_nonrigid


def _probreg(source: np.ndarray, target: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    from probreg import cpd

    origin = source.mean(0)
    unit = float(np.sqrt(((source - origin) ** 2).sum(1).mean()))
    s, t = (source - origin) / unit, (target - origin) / unit
    # probreg's lmd is CPD's lambda (= alpha), beta the kernel width.
    reg = cpd.NonRigidCPD(s, beta=beta, lmd=alpha, use_cuda=False)
    result = reg.registration(t, w=0.0, maxiter=100, tol=1e-6)
    return result.transformation.transform(s) * unit + origin


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/cpd_compare.md")
    parser.add_argument("--points", type=int, default=500)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    family = get_family("mug")
    objs = [family.sample("train", rng) for _ in range(5)]
    lines = ["| part | library | beta | time per registration (s) | Chamfer before (mm) "
             "| Chamfer after (mm) |", "|---|---|---|---|---|---|"]
    for part in family.part_names:
        clouds = []
        for o in objs:
            pts = o.sample_part_points(5000, rng)[part]
            clouds.append(pts[farthest_point_sampling(pts, args.points, rng)])
        for lib in ("pycpd", "probreg"):
            for beta in (0.3, 0.5, 1.0, 2.0):
                times, before, after = [], [], []
                for target in clouds[1:]:
                    t0 = time.perf_counter()
                    if lib == "pycpd":
                        warp = register_nonrigid(clouds[0], target, alpha=0.01, beta=beta)
                        moved = clouds[0] + warp.displacement(clouds[0])
                    else:
                        moved = _probreg(clouds[0], target, alpha=0.01, beta=beta)
                    times.append(time.perf_counter() - t0)
                    before.append(chamfer(clouds[0], target) * 1e3)
                    after.append(chamfer(moved, target) * 1e3)
                lines.append(f"| {part} | {lib} | {beta} | {np.median(times):.3f} | "
                             f"{np.mean(before):.2f} | {np.mean(after):.2f} |")
                print(lines[-1], flush=True)
    with open(args.out, "w") as f:
        f.write("# CPD library comparison\n\n" + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
