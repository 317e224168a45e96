"""Accuracy of the geometric segmenters (mug: cup / handle; rack: trunk / branch).

Each generated object is turned to a random azimuth, moved off the origin, exported as ONE
mesh (the parts concatenated, and their boolean union), re-imported through the segmenter, and
its original surface points are labelled by the nearest imported part.

    python benchmarks/segment_accuracy.py --n 10 --out benchmarks/results/segment_accuracy.md
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import trimesh
from common import header, write_lines
from scipy.spatial.transform import Rotation

from partwarp.geometry import make_pose
from partwarp.objects import get_family
from partwarp.objects.evaluate import nearest_part_accuracy
from partwarp.objects.importing import import_mesh

CASES = [("mug", "train"), ("mug", "wide"), ("rack", "train"), ("rack", "wide"),
         ("rack", "narrow")]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=10, help="objects per case")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/segment_accuracy.md"))
    args = parser.parse_args(argv)
    lines = [*header("Segmenter accuracy", argv),
             "Share of original surface points (2000 per object) whose nearest imported part "
             "is their own part.", "",
             "| family | dist | one mesh made by | objects | min | median |",
             "|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for family, dist in CASES:
            for join in ("concatenate", "union"):
                scores = []
                for seed in range(args.n):
                    rng = np.random.default_rng(seed)
                    obj = get_family(family).sample(dist, rng).transformed(make_pose(
                        Rotation.from_euler("z", rng.uniform(0, 2 * np.pi)),
                        [*rng.uniform(-0.05, 0.05, 2), 0.0]))
                    meshes = [p.mesh for p in obj.parts.values()]
                    mesh = (trimesh.util.concatenate(meshes) if join == "concatenate"
                            else trimesh.boolean.union(meshes, engine="manifold"))
                    path = Path(tmp) / f"{family}_{seed}.obj"
                    mesh.export(path)
                    imported = import_mesh(path, family, recenter=False, collision=False)
                    scores.append(nearest_part_accuracy(obj, imported, rng))
                lines.append(f"| {family} | {dist} | {join} | {args.n} | {min(scores):.3f} | "
                             f"{np.median(scores):.3f} |")
                print(lines[-1], flush=True)
    write_lines(args.out, lines)
    return 0


if __name__ == "__main__":
    sys.exit(main())
