"""Benchmark of relational descriptors: whole-object model vs parts vs parts with labels.

Mugs and racks from the ``wide`` distribution, seen by one virtual depth camera (1 mm noise) in
a random upright pose, from a random side ("random") and from the side away from the handle /
branch so that part is mostly hidden behind the cup / trunk ("hidden": camera 120-170 degrees
off the part's azimuth; views where the part is not seen at all are counted and skipped). The
three variants of :func:`partwarp.object_fit.fit_object` fit the identical views.

Per variant: attached-part (handle / branch) position error = distance between the centroids
of the reconstructed and the true complete part (mm); orientation error = angle between the
reconstructed and the true *outward direction* of the part, from the centroid of its points
that attach to the host to the centroid of the rest (degrees; on the reconstruction, the
attaching points are those of the model's canonical that attach, so a handle turned round in
place reads as 180 degrees); flipped = orientation error > 90 degrees;
object Chamfer = two-sided mean nearest-neighbour distance between 5000 samples of the
reconstructed part meshes and 5000 of the true ones (mm; the floor from sampling is ~1 mm).

    python benchmarks/part_fit.py --n 50 --out benchmarks/results/part_fit.md
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np
import trimesh
from common import header, write_lines
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from partwarp.category import CategoryModel, train_category
from partwarp.geometry import chamfer, make_pose
from partwarp.object_fit import fit_object
from partwarp.objects import get_family
from partwarp.observe import observe, orbit_camera
from partwarp.relations import near_labels

TASKS = {"mug": ("cup", "handle"), "rack": ("trunk", "branch")}


def outward(points: np.ndarray, attaching: np.ndarray) -> np.ndarray:
    """Unit direction from the attaching points' centroid to the other points' centroid."""
    d = points[~attaching].mean(0) - points[attaching].mean(0)
    return d / np.linalg.norm(d)


def attaching_model_points(model: CategoryModel, variant: str, host: str, part: str):
    """Which reconstructed points of ``part`` attach to ``host``, by model point identity."""
    if variant != "whole":
        return model.labels[part][host].astype(bool)
    names = list(model.part_names)
    points = model.whole.points
    mine = points[model.whole_parts == names.index(part)]
    return near_labels(mine, points[model.whole_parts == names.index(host)]).astype(bool)


def sample_meshes(meshes, n: int, rng: np.random.Generator) -> np.ndarray:
    mesh = trimesh.util.concatenate(list(meshes))
    return np.asarray(trimesh.sample.sample_surface(mesh, n, seed=rng)[0])


# (label, variant, calibrated thresholds?): "labels" is the paper's per-cloud rule (the default),
# "labels-calibrated" takes the thresholds from the training canonical
CONFIGS = [("labels", "labels", False), ("labels-calibrated", "labels", True),
           ("parts", "parts", False), ("whole", "whole", False)]


def run_view(model: CategoryModel, obj, view: str, rng: np.random.Generator):
    """One observation of ``obj`` in a random upright pose; metrics per variant, or None."""
    host, part = TASKS[obj.category]
    yaw = rng.uniform(0.0, 360.0)
    pose = make_pose(Rotation.from_euler("z", yaw, degrees=True),
                     [rng.uniform(0.4, 0.5), rng.uniform(-0.3, -0.2), 0.0])
    world = obj.transformed(pose)
    truth = world.sample_part_points(5000, rng)
    true_outward = outward(truth[part], near_labels(truth[part], truth[host]).astype(bool))
    part_azimuth = np.degrees(np.arctan2(*(truth[part].mean(0) - truth[host].mean(0))[1::-1]))
    offset = rng.uniform(0, 360) if view == "random" else rng.choice([-1, 1]) * rng.uniform(
        120, 170)
    height = world.mesh().bounds[1, 2]
    camera = orbit_camera(pose[:3, 3] + [0.0, 0.0, 0.5 * height], 0.5 + height,
                          part_azimuth + offset, rng.uniform(20.0, 45.0))
    clouds = observe({n: p.mesh for n, p in world.parts.items()}, camera, rng)
    if len(clouds[part]) < 10 or len(clouds[host]) < 10:
        return None
    true_all = sample_meshes([p.mesh for p in world.parts.values()], 5000, rng)
    row = {"seen": len(clouds[part])}
    for name, variant, calibrated in CONFIGS:
        rule = dataclasses.replace(model.rule, calibrated=calibrated)
        fit = fit_object(dataclasses.replace(model, rule=rule), clouds, variant=variant, rng=0)
        points = fit.part_points(model)
        direction = outward(points[part], attaching_model_points(model, variant, host, part))
        error = float(np.degrees(np.arccos(np.clip(direction @ true_outward, -1.0, 1.0))))
        recon = sample_meshes(fit.part_meshes(model).values(), 5000, rng)
        row[name] = {
            "position_mm": 1e3 * float(np.linalg.norm(points[part].mean(0)
                                                      - truth[part].mean(0))),
            "orientation_deg": error,
            "chamfer_mm": 1e3 * chamfer(recon, true_all),
            "time_s": fit.time_s,
        }
    return row


def summarise(rows: list[dict]) -> dict[str, dict[str, float]]:
    out = {}
    for name, _, _ in CONFIGS:
        m = {k: np.array([r[name][k] for r in rows]) for k in rows[0][name]}
        out[name] = {
            "position_mm": np.median(m["position_mm"]),
            "position_p90": np.percentile(m["position_mm"], 90),
            "orientation_deg": np.median(m["orientation_deg"]),
            "orientation_p90": np.percentile(m["orientation_deg"], 90),
            "flipped": float((m["orientation_deg"] > 90.0).mean()),
            "chamfer_mm": np.median(m["chamfer_mm"]),
            "time_s": np.median(m["time_s"]),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=50, help="wide test objects per category")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/part_fit.md"))
    args = parser.parse_args(argv)
    lines = [
        *header("Relational descriptors: whole vs parts vs parts + labels", argv),
        "Training: 5 `train` objects per category. Test: `wide` objects, one partial view each "
        "(1 mm noise), random upright pose. Medians (p90) over views; see the script's "
        "docstring for the metrics.", "",
        "| category | view | views (skipped) | variant | position mm | orientation deg | "
        "flipped | object Chamfer mm | fit s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for category in TASKS:
        family = get_family(category)
        model = train_category(family.sample_many("train", 5, args.seed),
                               np.random.default_rng(args.seed), progress=True)
        tests = family.sample_many("wide", args.n, args.seed + 1000)
        for view in ("random", "hidden"):
            rng = np.random.default_rng([args.seed, len(view)])
            rows = [run_view(model, obj, view, rng)
                    for obj in tqdm(tests, desc=f"{category} {view}")]
            kept = [r for r in rows if r is not None]
            for variant, s in summarise(kept).items():
                lines.append(
                    f"| {category} | {view} | {len(kept)} ({len(rows) - len(kept)}) | {variant} | "
                    f"{s['position_mm']:.1f} ({s['position_p90']:.1f}) | "
                    f"{s['orientation_deg']:.1f} ({s['orientation_p90']:.1f}) | "
                    f"{s['flipped']:.0%} | {s['chamfer_mm']:.2f} | {s['time_s']:.2f} |")
            print("\n".join(lines[-len(CONFIGS):]), flush=True)
    write_lines(args.out, lines)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
