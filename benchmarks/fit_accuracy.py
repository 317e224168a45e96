"""Fit accuracy side by side: partwarp's handle and whole-mug fits on single views, per case.

The cases of issue 21, each on the same clouds: the handle fitted with its relations to the
cup (``fit_object``'s ``labels`` variant, PSW's fit) in any pose, upright, and upright with the
camera's position (the free-space term); the handle alone in any pose (``parts``, no cup); the
whole mug (one model, interaction warping's representation) upright and in any pose; and, as
the simulated benchmark fits, any pose with the camera's position.

Test clouds: ``--n`` mugs of each of the ``train`` and ``wide`` distributions (streams
``[seed, 21, dist, i]``, disjoint from the training objects'), and, when ``--real`` names a
folder of ShapeNet mugs (x 0.18, imported by partwarp's own importer, which finds the up axis:
y on most, -y on one), ``--per-real`` views of each. Each mug is posed upright (random yaw)
and, separately, in a random rotation, and seen by one virtual depth camera: 0.5 m away,
1280 x 960 px, 25 deg elevation, random azimuth, 1 mm depth noise, at most 1000 points per part
(about 1000 handle and 2000 whole-mug points, as in the issue). Models: ``train_category`` on
5 ``train`` mugs (``sample_many("train", 5, seed)``).

Per fit: Chamfer = two-sided surface distance between the fitted mesh and the true complete
surface (mm, :func:`partwarp.warp.evaluate.surface_chamfer`); rot = angle between the fitted
and the true rotation (deg; the handle's, and the whole mug's, whose handle fixes it); time =
the fit's own ``time_s`` (the handle's fit alone, not the cup's). An imported mug's frame has
its handle at an unknown yaw, so its rotation error is not reported ("-"). Results go to
``--out`` (.md) and the same path with .json (every fit's row).

    python benchmarks/fit_accuracy.py --out benchmarks/results/fit_accuracy.md
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from common import header, random_pose, write_lines
from threadpoolctl import threadpool_limits

from partwarp.category import CategoryModel, train_category
from partwarp.geometry import rotation_angle
from partwarp.object_fit import fit_object
from partwarp.objects import PartObject, get_family
from partwarp.objects.importing import import_mesh
from partwarp.observation import Observation
from partwarp.observe import observe, orbit_camera
from partwarp.warp.evaluate import surface_chamfer

REAL_MUGS = Path(os.environ.get("PARTWARP_REAL_DATA", Path(__file__).resolve().parents[1].parent
                                / "shared" / "data" / "real")) / "mugs"
REAL_SCALE = 0.18  # ShapeNet mugs: unit diagonal (../shared/data/real); the up axis is detected


@dataclass(frozen=True)
class Case:
    """One fit setting: which part, pose mode, ``fit_object`` variant, camera position known."""

    name: str
    part: str  # "handle" or "whole"
    mode: str
    variant: str
    viewpoints: bool = False


CASES = (
    Case("handle, any pose", "handle", "any", "labels"),
    Case("handle, any pose + camera", "handle", "any", "labels", viewpoints=True),
    Case("handle alone, any pose", "handle", "any", "parts"),
    Case("handle, upright", "handle", "upright", "labels"),
    Case("handle, upright + camera", "handle", "upright", "labels", viewpoints=True),
    Case("whole mug, upright", "whole", "upright", "whole"),
    Case("whole mug, any pose", "whole", "any", "whole"),
    Case("whole mug, any pose + camera", "whole", "any", "whole", viewpoints=True),
)

# the measurements on 3 `train` mugs (reference implementations and partwarp before it)
REFERENCE = {
    "handle, any pose": "PSW ref (60 starts): 2.66 mm, 749 s; partwarp was 2.26 mm, 0.15-0.24 s",
    "handle, upright": "PSW ref (SE(2)): 2.41 mm, 50 s; partwarp was 1.36 mm, 0.08-0.12 s",
    "handle, upright + camera": "partwarp was 1.79 mm, worse than without the camera",
    "whole mug, upright": "IW ref (SE(2), 12 yaws): 1.55 mm, 84 s; partwarp was 2.08 mm, 0.07 s",
    "whole mug, any pose": "partwarp was 3.95 mm (one cloud 8.72 mm)",
}
TARGETS = {
    "handle, any pose": "median <= 1.8 mm, rot median <= 10 deg, time <= 0.1 s",
    "handle, upright": "median <= 1.3 mm, time <= 0.1 s",
    "handle, upright + camera": "never worse than without the camera (median and p90)",
    "whole mug, upright": "median <= 1.5 mm, worst <= 2x median, time <= 0.15 s",
    "whole mug, any pose": "median <= 2.5 mm, p90 <= 4 mm, time <= 0.15 s",
}


def views(objects: list[tuple[str, PartObject]], rng: np.random.Generator) -> list[dict]:
    """Per object and pose mode, what one camera sees: source, mode, pose, world object,
    observation (part clouds and the camera's position)."""
    out = []
    for source, obj in objects:
        for mode in ("upright", "any"):
            pose = random_pose(mode, rng)
            world = obj.transformed(pose)
            camera = orbit_camera(pose[:3, 3] + [0, 0, 0.05], 0.5, rng.uniform(0, 360), 25,
                                  width=1280, height=960)
            seen = observe({n: p.mesh for n, p in world.parts.items()}, camera, rng,
                           max_points=1000)
            out.append({"source": source, "mode": mode, "pose": pose, "world": world,
                        "seen": seen})
    return out


def fit_case(model: CategoryModel, case: Case, view: dict, rng: np.random.Generator) -> dict:
    """One fit of ``case`` to ``view``, measured against the true surface (a row)."""
    seen: Observation = view["seen"]
    viewpoints = seen.viewpoints if case.viewpoints else np.zeros((0, 3))
    observation = Observation(seen.clouds, viewpoints)
    fit = fit_object(model, observation, mode=case.mode, variant=case.variant, rng=0)
    part_fit = fit.fits.get(case.part)
    truth = view["world"].mesh() if case.part == "whole" else view["world"].parts["handle"].mesh
    row = {"case": case.name, "source": view["source"], "n_points": int(
        sum(len(c) for c in seen.clouds.values()) if case.part == "whole"
        else len(seen.clouds.get("handle", ())))}
    if part_fit is None:  # the handle hidden behind the cup
        return {**row, "fitted": False}
    shape = model.whole if case.part == "whole" else model.parts[case.part]
    # an imported mug's frame has its handle at an unknown yaw: no true rotation to compare
    rot = (None if view["source"] == "real" else
           float(np.degrees(rotation_angle(part_fit.pose[:3, :3], view["pose"][:3, :3]))))
    return {**row, "fitted": True,
            "chamfer_mm": 1e3 * surface_chamfer(part_fit.mesh(shape), truth, rng),
            "rot_deg": rot, "time_s": part_fit.time_s}


def test_objects(args: argparse.Namespace) -> list[tuple[str, PartObject]]:
    """(source, object) pairs: generated `train` and `wide` mugs, then the real ones."""
    family = get_family("mug")
    objects = [(dist, family.sample(dist, np.random.default_rng([args.seed, 21, d, i])))
               for d, dist in enumerate(args.dists) for i in range(args.n)]
    if args.real is None:
        return objects
    files = sorted(Path(args.real).glob("*.obj")) if Path(args.real).is_dir() else []
    if not files:
        print(f"no real mugs: {args.real} holds no .obj meshes; the real rows are skipped")
        return objects
    for file in files:
        mug = import_mesh(file, "mug", scale=REAL_SCALE, collision=False)
        objects += [("real", mug)] * args.per_real
    return objects


def summary(rows: list[dict]) -> list[dict]:
    """Per case and source: counts, Chamfer median / p90 / worst, rot median / p90, time."""
    out = []
    for case in dict.fromkeys(r["case"] for r in rows):
        for source in dict.fromkeys(r["source"] for r in rows):
            sel = [r for r in rows if (r["case"], r["source"]) == (case, source)]
            ok = [r for r in sel if r["fitted"]]
            if not ok:
                continue
            cham, rot, t = (np.array([r[k] for r in ok], dtype=float)
                            for k in ("chamfer_mm", "rot_deg", "time_s"))
            out.append({"case": case, "source": source, "fits": len(ok),
                        "hidden": len(sel) - len(ok), "chamfer_median": np.median(cham),
                        "chamfer_p90": np.percentile(cham, 90), "chamfer_worst": cham.max(),
                        "rot_median": np.median(rot), "rot_p90": np.percentile(rot, 90),
                        "flipped": float((rot > 90).mean()), "time_median": np.median(t),
                        "time_p90": np.percentile(t, 90)})
    return out


def table(stats: list[dict]) -> list[str]:
    lines = ["| case | objects | fits (handle hidden) | Chamfer median / p90 / worst (mm) | "
             "rot median / p90 (deg) | rot > 90 deg | time median / p90 (s) |",
             "|---|---|---|---|---|---|---|"]
    for s in stats:
        rot = ("- | -" if np.isnan(s["rot_median"]) else
               f"{s['rot_median']:.1f} / {s['rot_p90']:.1f} | {s['flipped']:.0%}")
        lines.append(f"| {s['case']} | {s['source']} | {s['fits']} ({s['hidden']}) | "
                     f"{s['chamfer_median']:.2f} / {s['chamfer_p90']:.2f} / "
                     f"{s['chamfer_worst']:.2f} | {rot} | "
                     f"{s['time_median']:.3f} / {s['time_p90']:.3f} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=20, help="generated mugs per distribution")
    parser.add_argument("--dists", nargs="+", default=["train", "wide"])
    parser.add_argument("--real", type=Path, default=REAL_MUGS,
                        help="folder of real mug meshes (.obj; default "
                        "../shared/data/real/mugs or $PARTWARP_REAL_DATA/mugs); absent: skipped")
    parser.add_argument("--no-real", dest="real", action="store_const", const=None)
    parser.add_argument("--per-real", type=int, default=3, help="views of each real mug")
    parser.add_argument("--cases", nargs="+", default=[c.name for c in CASES],
                        choices=[c.name for c in CASES], metavar="CASE")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/fit_accuracy.md"))
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rng = np.random.default_rng([args.seed, 21])
    with threadpool_limits(limits=1, user_api="blas"):
        model = train_category(get_family("mug").sample_many("train", 5, args.seed),
                               np.random.default_rng(args.seed))
        seen = views(test_objects(args), rng)
        rows = [fit_case(model, case, view, rng) for case in CASES if case.name in args.cases
                for view in seen if view["mode"] == case.mode]
    stats = summary(rows)
    lines = table(stats)
    print("\n".join(lines))
    doc = [*header("Fit accuracy: handle and whole-mug fits on single views", argv),
           f"Wall time {(time.perf_counter() - start) / 60:.1f} min, one process. Cases, clouds "
           "and metrics: the script's docstring. Chamfer against the true complete surface.", "",
           *lines, "", "The bar to beat (issue 21, 3 `train` mugs, this machine) and the targets:",
           "", "| case | reference | target |", "|---|---|---|",
           *(f"| {c} | {REFERENCE[c]} | {TARGETS[c]} |" for c in REFERENCE)]
    write_lines(args.out, doc)
    args.out.with_suffix(".json").write_text(json.dumps(
        {"command": doc[2], "summary": stats, "fits": rows}, indent=1, default=float) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
