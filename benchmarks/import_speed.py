"""Import time of real meshes and the quality of their collision pieces, before and after.

Every object of every folder is imported in a child process of its own with an empty
convex-piece cache: first whole, as ``partwarp objects import`` does (wall and CPU time, CPU
counting every thread and child process), then part by part (the decomposition of each part
alone). With
``--before-src`` each object is also imported by the code under that ``src`` folder (e.g. a
checkout of main), so both are measured on the same machine at the same time. The pieces of
both are measured by ``partwarp.objects.collision_quality.collision_quality``; a mug's (or a
teapot's) handle hole must stay free (``handle_gap_point``).

    python benchmarks/import_speed.py mug:y:0.18=../shared/data/real/mugs \\
        teapot:y:0.3=../shared/data/real/kettles --before-src ../main/src
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HOLDERS = {"mug": ("cup", "handle"), "teapot": ("body", "handle")}  # (wall, handle) per category

CHILD = """
import json, resource, sys, tempfile, time
from pathlib import Path
import numpy as np
from partwarp.objects.convex import convex_pieces
from partwarp.objects.importing import import_mesh, load_part_folder
path, category, up, out = Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[5]
scale = float(sys.argv[4])
load = load_part_folder if path.is_dir() else import_mesh
def cpu_time():  # this process's threads and the processes it ran (CoACD's, after main)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime
def timed(call):
    wall, cpu = time.perf_counter(), cpu_time()
    result = call()
    return result, time.perf_counter() - wall, cpu_time() - cpu
with tempfile.TemporaryDirectory() as cache:
    obj, wall, cpu = timed(lambda: load(path, category, up=up, scale=scale, cache_dir=cache))
record = {"wall_s": wall, "cpu_s": cpu, "parts": {}}
arrays = {}
for name, part in obj.parts.items():
    with tempfile.TemporaryDirectory() as cache:
        _, p_wall, p_cpu = timed(lambda: convex_pieces(part.mesh, cache_dir=cache))
    record["parts"][name] = {"wall_s": p_wall, "cpu_s": p_cpu, "faces": len(part.mesh.faces),
                             "watertight": bool(part.mesh.is_watertight)}
    arrays[f"{name}/vertices"], arrays[f"{name}/faces"] = part.mesh.vertices, part.mesh.faces
    for i, piece in enumerate(part.pieces):
        arrays[f"{name}/piece{i}/vertices"] = piece.vertices
        arrays[f"{name}/piece{i}/faces"] = piece.faces
np.savez(out + ".npz", **arrays)
Path(out + ".json").write_text(json.dumps(record))
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folders", nargs="+", metavar="CATEGORY:UP:SCALE=DIR",
                        help="a folder of mesh files or of part folders, e.g. "
                        "mug:y:0.18=../shared/data/real/mugs")
    parser.add_argument("--before-src", type=Path, help="also import with the partwarp "
                        "package under this folder (the code before a change)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/import_speed.md"))
    args = parser.parse_args(argv)
    from common import header

    head = header("Import speed and collision quality of real meshes", argv)
    after_src = Path(__file__).resolve().parents[1] / "src"
    codes = {"after": after_src} | ({"before": args.before_src.resolve()}
                                    if args.before_src else {})
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for spec in args.folders:
            category, up, scale, folder = _parse(spec)
            for path in sorted(Path(folder).iterdir()):
                if not (path.is_dir() or path.suffix.lower() == ".obj"):
                    continue
                row = {"category": category, "name": path.name, "runs": {}}
                for label, src in sorted(codes.items(), reverse=True):  # before first
                    out = str(Path(tmp) / f"{label}_{path.stem}")
                    _run_child(src, path, category, up, scale, out)
                    row["runs"][label] = _measure(category, out)
                rows.append(row)
                print(_row_line(row), flush=True)
    _write(args.out, head, rows, list(codes))
    return 0


def _parse(spec: str) -> tuple[str, str, float, str]:
    head, sep, folder = spec.partition("=")
    fields = head.split(":")
    if not sep or len(fields) != 3 or not Path(folder).is_dir():
        raise SystemExit(f"expected CATEGORY:UP:SCALE=DIR with an existing DIR, got {spec!r}")
    return fields[0], fields[1], float(fields[2]), folder


def _run_child(src: Path, path: Path, category: str, up: str, scale: float, out: str) -> None:
    env = {**os.environ, "PYTHONPATH": str(src)}
    subprocess.run([sys.executable, "-c", CHILD, str(path), category, up, str(scale), out],
                   env=env, check=True)


def _measure(category: str, out: str) -> dict:
    """The child's timings, with piece counts and collision quality per part."""
    import trimesh

    from partwarp.objects.collision_quality import collision_quality, handle_gap_point

    record = json.loads(Path(out + ".json").read_text())
    data = np.load(out + ".npz")
    meshes, pieces = {}, {}
    for name in record["parts"]:
        meshes[name] = trimesh.Trimesh(data[f"{name}/vertices"], data[f"{name}/faces"],
                                       process=False)
        count = sum(1 for k in data.files if k.startswith(f"{name}/piece") and
                    k.endswith("/faces"))
        pieces[name] = [trimesh.Trimesh(data[f"{name}/piece{i}/vertices"],
                                        data[f"{name}/piece{i}/faces"], process=False)
                        for i in range(count)]
    wall, handle = HOLDERS.get(category, (None, None))
    free = None
    if wall in meshes and handle in meshes:
        try:
            free = handle_gap_point(meshes[wall], meshes[handle])[None]
        except ValueError as exc:  # a handle without a hole at mid-height: nothing to keep free
            print(f"  {out}: {exc}", flush=True)
    for name, part in record["parts"].items():
        quality = collision_quality(meshes[name], pieces[name], free)
        part.update(pieces=len(pieces[name]), coverage=quality.coverage,
                    excess_p95_mm=1000 * quality.excess_p95_m,
                    excess_max_mm=1000 * quality.excess_max_m, blocked=quality.blocked)
    return record


def _row_line(row: dict) -> str:
    return f"{row['category']} {row['name']}: " + "; ".join(
        f"{label} {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} s CPU, "
        f"{sum(p['pieces'] for p in r['parts'].values())} pieces"
        for label, r in row["runs"].items())


def _write(path: Path, head: list[str], rows: list[dict], labels: list[str]) -> None:
    from importlib.metadata import version

    from common import write_lines

    labels = sorted(labels, reverse=True)  # before, after
    lines = [*head, f"Load average at the end {os.getloadavg()[0]:.1f}. "
             f"CoACD {version('coacd')}. Each object imported once, in a fresh process with an "
             "empty convex-piece cache; CPU time counts all threads and child processes. "
             "Quality per part on 3000 surface samples: coverage = share within 1.5 mm of the "
             "pieces (inside counts as 0); excess = distance from the pieces' outer surface to "
             "the part's surface (95th "
             "percentile, max); blocked = handle-hole centres inside a piece.", "",
             "## Median import time per category", "",
             "| category | objects | " + " | ".join(f"{x} wall s | {x} CPU s" for x in labels)
             + " |", "|---|---|" + "---|---|" * len(labels)]
    for category in dict.fromkeys(r["category"] for r in rows):
        runs = [r["runs"] for r in rows if r["category"] == category]
        cells = [f"{np.median([x[label][key] for x in runs]):.1f}"
                 for label in labels for key in ("wall_s", "cpu_s")]
        lines.append(f"| {category} | {len(runs)} | " + " | ".join(cells) + " |")
    lines += ["", "## Per part", "",
              "| object | part | faces | watertight | " + " | ".join(
                  f"{x}: CPU s (alone) | pieces | coverage | excess p95 / max mm | blocked"
                  for x in labels) + " |", "|---|---|---|---|" + "---|---|---|---|---|" * len(
                      labels)]
    for row in rows:
        first = row["runs"][labels[-1]]
        for name, part in first["parts"].items():
            cells = []
            for label in labels:
                p = row["runs"][label]["parts"][name]
                cells += [f"{p['cpu_s']:.1f}", str(p["pieces"]), f"{p['coverage']:.3f}",
                          f"{p['excess_p95_mm']:.1f} / {p['excess_max_mm']:.1f}",
                          str(p["blocked"])]
            lines.append(f"| {row['name'][:12]} | {name} | {part['faces']} | "
                         f"{part['watertight']} | " + " | ".join(cells) + " |")
    lines += ["", "## Whole objects", "",
              "| object | " + " | ".join(f"{x} wall s | {x} CPU s | {x} pieces" for x in labels)
              + " |", "|---|" + "---|---|---|" * len(labels)]
    for row in rows:
        cells = []
        for label in labels:
            r = row["runs"][label]
            cells += [f"{r['wall_s']:.1f}", f"{r['cpu_s']:.1f}",
                      str(sum(p["pieces"] for p in r["parts"].values()))]
        lines.append(f"| {row['category']} {row['name'][:12]} | " + " | ".join(cells) + " |")
    write_lines(path, lines)


if __name__ == "__main__":
    sys.exit(main())
