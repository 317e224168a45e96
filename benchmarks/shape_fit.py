"""Shape-model benchmark: reconstruct unseen parts from single-view partial clouds.

Run: ``python benchmarks/shape_fit.py --workers 2 --out benchmarks/results/shape_fit.md``

For each family and model (every part, plus the whole object when there are several parts):
train on 5 ``train`` objects, then fit ``--n-test`` unseen objects from each of the ``train`` and
``wide`` distributions, each placed in a random upright pose and, separately, a random pose, and
seen (a) as a single-view partial cloud from the virtual depth camera (1 mm depth noise) and
(b) as a complete noise-free cloud (2000 uniform surface samples). Partial views are fitted with
the camera position as ``FitOptions.viewpoints`` (the free-space term); complete clouds without.

Errors, per fit:
- ``chamfer``: two-sided surface Chamfer (mm) between the fitted warped mesh and the true mesh
  (:func:`partwarp.warp.evaluate.surface_chamfer`; 0 for identical surfaces).
- ``rot``: angle (deg) between fitted and true rotation. Meaningless for parts that are
  rotationally symmetric (cup, trunk, bowl: about z; branch: about its peg axis); for those the
  table reports ``axis``: the angle between the fitted and the true symmetry axis.
- ``trans``: distance (mm) between the fitted and the true image of the model origin (the part's
  base centre in the object frame). Shape and pose trade off for warped shapes, so ``centroid``
  is also reported: the distance (mm) between the area centroids of reconstruction and truth.
- ``time``: fit time (s). Fits run in ``--workers`` processes, BLAS limited to one thread each.
Peak memory: the largest resident set of any process (includes rendering), and the largest
``tracemalloc`` peak of one fit (the first test object of every case).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import resource
import subprocess
import sys
import time
import tracemalloc
from multiprocessing import Pool

import numpy as np
import trimesh
from common import random_pose
from threadpoolctl import threadpool_limits

from partwarp.geometry import rotation_angle
from partwarp.objects import PartObject, get_family
from partwarp.observe import observe, orbit_camera
from partwarp.warp import FitOptions, ShapeModel, fit_shape, train_shape_model
from partwarp.warp.evaluate import surface_chamfer

FAMILIES = ("mug", "rack", "bowl")
DISTS = ("train", "wide")
MODES = ("upright", "any")
VIEWS = ("partial", "complete")
SYMMETRIC_ABOUT_Z = {"cup", "trunk", "bowl"}
SYMMETRIC_ABOUT_OWN_AXIS = {"branch"}

_MODELS: dict[str, dict[str, ShapeModel]] = {}
_ARGS: argparse.Namespace | None = None


def _cases(family: str) -> list[str]:
    parts = list(get_family(family).part_names)
    return parts + ["whole"] if len(parts) > 1 else parts


def _mesh_of(obj: PartObject, case: str) -> trimesh.Trimesh:
    return obj.mesh() if case == "whole" else obj.parts[case].mesh


def _centroid(mesh: trimesh.Trimesh) -> np.ndarray:
    """Area centroid (3,) of a surface."""
    return (mesh.triangles_center * mesh.area_faces[:, None]).sum(0) / mesh.area


def _principal_axis(mesh: trimesh.Trimesh) -> np.ndarray:
    """Unit direction (3,) of largest area-weighted spread of a surface."""
    c = mesh.triangles_center - _centroid(mesh)
    return np.linalg.eigh(np.einsum("f,fi,fj->ij", mesh.area_faces, c, c))[1][:, -1]


def _axis_error_deg(case: str, fit_pose: np.ndarray, pose: np.ndarray,
                    recon: trimesh.Trimesh, truth: trimesh.Trimesh) -> float:
    """Angle (deg) between fitted and true symmetry axis of a symmetric part: signed for z (an
    upside-down cup is wrong), sign-free for the peg axis of a branch (a line, no direction)."""
    if case in SYMMETRIC_ABOUT_Z:
        cos = fit_pose[:3, 2] @ pose[:3, 2]
    else:
        cos = abs(_principal_axis(recon) @ _principal_axis(truth))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def _train(family: str, seed: int) -> tuple[dict[str, ShapeModel], dict[str, float]]:
    fam = get_family(family)
    train = fam.sample_many("train", 5, seed)
    models, seconds = {}, {}
    for case in _cases(family):
        t0 = time.perf_counter()
        models[case] = train_shape_model([_mesh_of(o, case) for o in train],
                                         np.random.default_rng(seed))
        seconds[case] = time.perf_counter() - t0
    return models, seconds


def _init_worker(models: dict[str, dict[str, ShapeModel]], args: argparse.Namespace) -> None:
    global _ARGS
    _MODELS.update(models)
    _ARGS = args


def _test_object(job: tuple[str, str, int]) -> list[dict]:
    """Every fit of one test object: all cases of its family x modes x views."""
    family, dist, index = job
    args = _ARGS
    # a 4-number seed: disjoint from the training objects' streams (seed, i)
    rng = np.random.default_rng([args.seed, FAMILIES.index(family), DISTS.index(dist), index])
    obj = get_family(family).sample(dist, rng)
    rows = []
    for mode in MODES:
        pose = random_pose(mode, rng)
        moved = obj.transformed(pose)
        cam = orbit_camera(pose[:3, 3] + [0, 0, 0.05], args.distance, rng.uniform(0, 360), 25,
                           width=args.width, height=args.width * 3 // 4)
        seen = observe({k: p.mesh for k, p in moved.parts.items()}, cam, rng)
        for case, model in _MODELS[family].items():
            truth = _mesh_of(moved, case)
            clouds = {"partial": (np.concatenate(list(seen.values())) if case == "whole"
                                  else seen[case]),
                      "complete": truth.sample(2000, seed=rng)}
            for view, cloud in clouds.items():
                row = {"case": f"{family}/{case}", "dist": dist, "mode": mode, "view": view,
                       "n_obs": len(cloud)}
                if len(cloud) < 10:
                    rows.append({**row, "failed": True})
                    continue
                fit_seed = int(rng.integers(2**31))
                # the camera position is known for a partial view (free-space term)
                options = FitOptions(viewpoints=(tuple(cam.position),) if view == "partial" else ())
                fit = fit_shape(model, cloud, mode, rng=fit_seed, options=options)
                if index == 0:  # memory of one fit, measured apart from the timed fit
                    tracemalloc.start()
                    fit_shape(model, cloud, mode, rng=fit_seed, options=options)
                    row["fit_peak_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
                    tracemalloc.stop()
                recon = fit.mesh(model)
                row.update(
                    failed=False, time_s=fit.time_s,
                    chamfer_mm=surface_chamfer(recon, truth, rng) * 1e3,
                    rot_deg=np.degrees(rotation_angle(fit.pose[:3, :3], pose[:3, :3])),
                    trans_mm=np.linalg.norm(fit.pose[:3, 3] - pose[:3, 3]) * 1e3,
                    centroid_mm=np.linalg.norm(_centroid(recon) - _centroid(truth)) * 1e3,
                    rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
                if case in SYMMETRIC_ABOUT_Z | SYMMETRIC_ABOUT_OWN_AXIS:
                    row["axis_deg"] = _axis_error_deg(case, fit.pose, pose, recon, truth)
                rows.append(row)
    return rows


def _timing(args: argparse.Namespace) -> list[str]:
    """Serial fit times (one process): mug parts, partial views of ``train`` objects, each set
    of fits repeated ``--timing-repeats`` times to show how noisy the machine is."""
    models, _ = _train("mug", args.seed)
    lines = ["| model | mode | fits | median per repeat (s) | p90 of all (s) |",
             "|---|---|---|---|---|"]
    for case in ("cup", "handle"):
        for mode in MODES:
            fits = []
            for index in range(args.n_timing):
                rng = np.random.default_rng([args.seed, 0, 0, index])
                obj = get_family("mug").sample("train", rng)
                pose = random_pose(mode, rng)
                cam = orbit_camera(pose[:3, 3] + [0, 0, 0.05], args.distance,
                                   rng.uniform(0, 360), 25, width=args.width,
                                   height=args.width * 3 // 4)
                moved = obj.transformed(pose)
                cloud = observe({k: p.mesh for k, p in moved.parts.items()}, cam, rng)[case]
                if len(cloud) >= 10:
                    fits.append((cloud, FitOptions(viewpoints=(tuple(cam.position),))))
            times = np.array([[fit_shape(models[case], c, mode, rng=0, options=o).time_s
                               for c, o in fits] for _ in range(args.timing_repeats)])
            lines.append(f"| mug/{case} | {mode} | {len(fits)} | "
                         + " / ".join(f"{np.median(t):.3f}" for t in times)
                         + f" | {np.percentile(times, 90):.3f} |")
            print(lines[-1], flush=True)
    return lines


def _table(rows: list[dict], train_s: dict[str, float]) -> list[str]:
    lines = ["| model | dist | view | mode | n (failed) | points median | Chamfer median (mm) | "
             "Chamfer p90 (mm) | rot or *axis* median (deg) | rot or *axis* p90 (deg) | "
             "trans median (mm) | centroid median (mm) | fit time median (s) | train (s) |",
             "|" + "---|" * 14]
    for case in dict.fromkeys(r["case"] for r in rows):
        for dist in DISTS:
            for view in VIEWS:
                for mode in MODES:
                    sel = [r for r in rows if (r["case"], r["dist"], r["view"], r["mode"]) ==
                           (case, dist, view, mode)]
                    ok = [r for r in sel if not r["failed"]]
                    if not ok:
                        continue

                    def col(key: str, rows_: list[dict] = ok) -> np.ndarray:
                        return np.array([r[key] for r in rows_])

                    rot_key, fmt = ("axis_deg", "*{:.1f}*") if "axis_deg" in ok[0] else (
                        "rot_deg", "{:.1f}")
                    lines.append(
                        f"| {case} | {dist} | {view} | {mode} | {len(ok)} ({len(sel) - len(ok)}) "
                        f"| {np.median(col('n_obs')):.0f} "
                        f"| {np.median(col('chamfer_mm')):.2f} "
                        f"| {np.percentile(col('chamfer_mm'), 90):.2f} "
                        f"| {fmt.format(np.median(col(rot_key)))} "
                        f"| {fmt.format(np.percentile(col(rot_key), 90))} "
                        f"| {np.median(col('trans_mm')):.1f} "
                        f"| {np.median(col('centroid_mm')):.1f} "
                        f"| {np.median(col('time_s')):.3f} | {train_s[case]:.1f} |")
    return lines


def _machine() -> str:
    with open("/proc/cpuinfo") as f:
        cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")),
                   platform.processor())
    nproc = subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip()
    return f"{nproc} cores ({cpu}), {platform.system()} {platform.release()}"


def _versions() -> str:
    import pycpd
    import scipy
    import threadpoolctl

    return (f"python {platform.python_version()}, numpy {np.__version__}, scipy "
            f"{scipy.__version__}, trimesh {trimesh.__version__}, pycpd "
            f"{getattr(pycpd, '__version__', '2.0.0')}, threadpoolctl {threadpoolctl.__version__}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/shape_fit.md")
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    parser.add_argument("--n-test", type=int, default=50, help="objects per distribution")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--distance", type=float, default=0.5, help="camera distance (m)")
    parser.add_argument("--width", type=int, default=1280, help="image width (px, 4:3)")
    parser.add_argument("--timing", action="store_true",
                        help="only time fits serially and append the table to --out")
    parser.add_argument("--n-timing", type=int, default=20, help="clouds per timing row")
    parser.add_argument("--timing-repeats", type=int, default=3)
    args = parser.parse_args()
    load_at_start = os.getloadavg()
    if args.timing:
        lines = _timing(args)
        load = " / ".join(f"{x:.2f}" for x in load_at_start)
        with open(args.out, "a") as f:
            f.write(f"\n## Serial fit timing\n\nCommand: `python {' '.join(sys.argv)}`; "
                    f"{datetime.datetime.now().isoformat(timespec='seconds')}; load average "
                    f"at start {load}. One process, BLAS 1 thread, partial views of `train` "
                    "mugs (with viewpoint).\n\n" + "\n".join(lines) + "\n")
        return
    t_start = time.perf_counter()
    # one BLAS thread per process: the fits' matrices are tiny, threads only contend
    with threadpool_limits(limits=1, user_api="blas"):
        trained = {family: _train(family, args.seed) for family in args.families}
        models = {f: m for f, (m, _) in trained.items()}
        train_s = {f"{f}/{c}": s for f, (_, secs) in trained.items() for c, s in secs.items()}
        jobs = [(f, d, i) for f in args.families for d in DISTS for i in range(args.n_test)]
        with Pool(args.workers, _init_worker, (models, args)) as pool:
            rows = [r for rs in pool.imap_unordered(_test_object, jobs) for r in rs]
    lines = _table(sorted(rows, key=lambda r: r["case"]), train_s)
    print("\n".join(lines))
    rss = max(r["rss_mb"] for r in rows if not r["failed"])
    fit_peak = {c: max(r["fit_peak_mb"] for r in rows if r["case"] == c and "fit_peak_mb" in r)
                for c in dict.fromkeys(r["case"] for r in rows)}
    with open(args.out, "w") as f:
        f.write(f"# Shape-fit benchmark\n\nCommand: `python {' '.join(sys.argv)}`\n\n"
                f"Date: {datetime.datetime.now().isoformat(timespec='seconds')}; wall time "
                f"{(time.perf_counter() - t_start) / 60:.1f} min\n\n"
                f"Machine: {_machine()}; load average at start "
                f"{' / '.join(f'{x:.2f}' for x in load_at_start)} (1 / 5 / 15 min)\n\n"
                f"Versions: {_versions()}\n\n"
                f"Camera: {args.distance} m from the object, {args.width} px wide, 60 deg "
                f"vertical field of view, 25 deg elevation, random azimuth; 1 mm depth noise.\n\n"
                f"Peak memory: largest resident set of a worker {rss:.0f} MB (includes "
                f"rendering); tracemalloc peak of one fit (MB): "
                + ", ".join(f"{c} {v:.1f}" for c, v in fit_peak.items()) + "\n\n"
                "*Italic* rotation columns: symmetry-axis error of a rotationally symmetric part "
                "(its rotation error is meaningless).\n\n" + "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
