"""The simulated benchmark on users' meshes: real mugs, bowls and racks, per setting and per mesh.

Each setting is one ``partwarp bench`` command (printed in the result file, so any row can be
rerun alone); its per-trial results go to ``--work`` (JSON lines: an interrupted run resumes
there). Settings, each only when its folders are given:

- ``mugs-upright`` / ``mugs-any``: real mugs on built-in `wide` racks, the mug upright / in any
  pose;
- ``mugs-trained``: trained on the first ``--n-train`` real mugs (sorted by name), tested on the
  others;
- ``real-racks``: real mugs on real racks;
- ``bowls``: real bowls on real mugs.

The mesh folders are arguments; nothing of them is written here, only success rates, file names
and failure counts.

    python benchmarks/real_meshes.py --mugs ../shared/data/real/mugs \\
        --bowls ../shared/data/real/bowls --racks ../shared/data/real/racks \\
        --trials 100 --demos 10 --workers 2 --out benchmarks/results/real_meshes.md
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

from common import header, write_lines

from partwarp.bench import BenchConfig, read_results, summarize, summary_table

SCALES = {"mug": 0.18, "bowl": 0.22, "rack": 0.3}
"""Realistic sizes of ShapeNet-normalised meshes (unit bounding-box diagonal) and of the R-NDF
racks (../shared/data/real/README.md); the up axes are detected."""


def settings(args: argparse.Namespace, work: Path) -> dict[str, list[str]]:
    """Setting name -> its ``partwarp bench`` arguments (those its folders allow)."""
    common = ["--trials", str(args.trials), "--demos", str(args.demos), "--workers",
              str(args.workers), "--seed", str(args.seed), "--quiet"]
    runs: dict[str, list[str]] = {}
    if args.mugs:
        mugs = ["--test-objects", f"mug={args.mugs}"]
        runs["mugs-upright"] = ["--task", "mug-on-rack", *mugs]
        runs["mugs-any"] = ["--task", "mug-on-rack", *mugs, "--pose", "any"]
        train, test = split_folder(args.mugs, args.n_train, work / "mug-split")
        runs["mugs-trained"] = ["--task", "mug-on-rack", "--train-objects", f"mug={train}",
                                "--test-objects", f"mug={test}"]
        if args.racks:
            runs["real-racks"] = ["--task", "mug-on-rack", *mugs, "--test-objects",
                                  f"rack={args.racks}"]
        if args.bowls:
            runs["bowls"] = ["--task", "bowl-on-mug", "--test-objects", f"bowl={args.bowls}",
                             "--test-objects", f"mug={args.mugs}"]
    return {name: [*a, *common, *units(a), "--out", str(work / f"{name}.jsonl"),
                   "--json", str(work / f"{name}.json"), "--force"]
            for name, a in runs.items()}


def units(bench_args: list[str]) -> list[str]:
    """``--scale CATEGORY=S`` for each category whose objects the arguments give."""
    given = {spec.partition("=")[0] for flag, spec in zip(bench_args, bench_args[1:],
                                                           strict=False)
             if flag in ("--test-objects", "--train-objects")}
    return [f"--scale={c}={SCALES[c]}" for c in sorted(given)]


def split_folder(folder: Path, n_train: int, into: Path) -> tuple[Path, Path]:
    """Links to the first ``n_train`` meshes of ``folder`` (sorted) in ``into/train``, to the
    others in ``into/test``; raises ValueError when either would be empty."""
    entries = sorted(p for p in folder.iterdir() if not p.name.startswith("."))
    if not 2 <= n_train < len(entries):
        raise ValueError(f"{folder}: {len(entries)} objects cannot be split into {n_train} "
                         "for training and at least one for testing")
    for name, part in (("train", entries[:n_train]), ("test", entries[n_train:])):
        target = into / name
        target.mkdir(parents=True, exist_ok=True)
        for link in target.iterdir():
            link.unlink()
        for entry in part:
            (target / entry.name).symlink_to(entry.resolve())
    return into / "train", into / "test"


def per_mesh_table(results: list, rows: tuple[str, ...]) -> list[str]:
    """Markdown lines: per test object (its source file), trials and successes per row."""
    cells: dict[str, dict[str, list[bool]]] = defaultdict(lambda: defaultdict(list))
    for r in results:
        names = [p["source"] for p in (r.child, r.parent) if "source" in p]
        cells[" + ".join(names) or "built-in"][r.method].append(r.success)
    lines = ["| test objects | trials | " + " | ".join(rows) + " |",
             "|---|---|" + "---|" * len(rows)]
    for name in sorted(cells):
        counts = cells[name]
        trials = max(len(v) for v in counts.values())
        lines.append(f"| {name} | {trials} | " + " | ".join(
            f"{sum(counts[m])}/{len(counts[m])}" if counts[m] else "-" for m in rows) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mugs", type=Path, help="folder of mug meshes (y or z up, unit size)")
    parser.add_argument("--bowls", type=Path, help="folder of bowl meshes")
    parser.add_argument("--racks", type=Path, help="folder of rack meshes")
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--demos", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--n-train", type=int, default=5, help="real mugs to train on in "
                        "mugs-trained (default 5)")
    parser.add_argument("--only", help="comma-separated settings to run (default all)")
    parser.add_argument("--work", type=Path, default=Path("benchmarks/results/real_meshes"),
                        help="folder for the per-trial files (default %(default)s)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/real_meshes.md"))
    args = parser.parse_args(argv)
    if not args.mugs:
        parser.error("--mugs is needed (every setting uses real mugs)")
    args.work.mkdir(parents=True, exist_ok=True)
    runs = settings(args, args.work)
    if args.only:
        unknown = sorted(set(args.only.split(",")) - set(runs))
        if unknown:
            parser.error(f"unknown settings {unknown}; choose from {sorted(runs)}")
        runs = {k: v for k, v in runs.items() if k in args.only.split(",")}
    lines = header("Real meshes in the simulated benchmark", argv)
    for name, bench_args in runs.items():
        command = [sys.executable, "-m", "partwarp", "bench", *bench_args]
        print(f"{name}: {shlex.join(command[1:])}", file=sys.stderr, flush=True)
        subprocess.run(command, check=True)
        config = json.loads((args.work / f"{name}.json").read_text())["config"]
        config = BenchConfig(**{**config, "methods": tuple(config["methods"]),
                                "resolution": tuple(config["resolution"])})
        results = read_results(args.work / f"{name}.jsonl", config)
        lines += [f"## {name}", "", f"`partwarp bench {shlex.join(bench_args)}`", "",
                  summary_table(summarize(results, config.rows)), "",
                  *per_mesh_table(results, config.rows), ""]
    write_lines(args.out, lines)
    return 0


if __name__ == "__main__":
    sys.exit(main())
