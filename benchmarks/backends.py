"""Ray tasks against the process pool: the same rows, and the wall time of one run.

For each task, ``partwarp bench --trials N`` (default options: psw, iw and the oracle) runs once
with ``--backend process`` and once with ``--backend ray`` (a local instance), both
``--workers W``; their results files must hold the same rows, timings aside. Then
``partwarp bench --trials M`` of ``--wall-task`` runs ``--repeats`` times on each backend, in
turn, each a fresh command (Ray's start included), timed from outside; the medians are compared.
Models come from the cache (run it once beforehand, or the first run trains).

    python benchmarks/backends.py --trials 20 --wall-trials 60 --workers 2 --repeats 3 \\
        --out benchmarks/results/backends.md
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from statistics import median

sys.path.insert(0, str(Path(__file__).parent))
from common import header, write_lines  # noqa: E402


def bench(task: str, trials: int, workers: int, backend: str, out: Path) -> float:
    """Wall seconds of one ``partwarp bench`` command writing ``out``."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "partwarp", "bench", "--task", task, "--trials",
                    str(trials), "--workers", str(workers), "--backend", backend, "--quiet",
                    "--out", str(out)], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def rows(path: Path) -> list[dict]:
    """The trial rows of a results file, timings aside, in (trial, method) order."""
    lines = [json.loads(line) for line in path.read_text().splitlines()[1:]]
    return sorted((r | {"timings": None} for r in lines), key=lambda r: (r["trial"], r["method"]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="mug-on-rack,bowl-on-mug",
                        help="tasks of the same-rows check (\"\" skips it)")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--wall-task", default="bowl-on-mug")
    parser.add_argument("--wall-trials", type=int, default=60)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    lines = header("Ray tasks against the process pool", sys.argv[1:])
    import ray

    lines += [f"Ray {ray.__version__}, a local instance of `--workers` CPUs started by each "
              "command.", "", "## Same rows", "",
              "| task | trials | rows | identical (timings aside) | pool s | Ray s |",
              "|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for task in filter(None, args.tasks.split(",")):
            files = {b: folder / f"{task}-{b}.jsonl" for b in ("process", "ray")}
            wall = {b: bench(task, args.trials, args.workers, b, f) for b, f in files.items()}
            pool, on_ray = rows(files["process"]), rows(files["ray"])
            lines.append(f"| {task} | {args.trials} | {len(pool)} / {len(on_ray)} | "
                         f"{'yes' if pool == on_ray else 'NO'} | {wall['process']:.1f} | "
                         f"{wall['ray']:.1f} |")
            print(lines[-1], flush=True)
        times: dict[str, list[float]] = {"process": [], "ray": []}
        for i in range(args.repeats):
            for backend in times:
                out = folder / f"wall-{backend}-{i}.jsonl"
                times[backend].append(bench(args.wall_task, args.wall_trials, args.workers,
                                            backend, out))
                print(backend, f"{times[backend][-1]:.1f}", flush=True)
    pool, on_ray = median(times["process"]), median(times["ray"])
    lines += ["", f"## Wall time: {args.wall_task}, {args.wall_trials} trials, "
              f"--workers {args.workers}, {args.repeats} runs each, in turn", "",
              "| backend | runs (s) | median (s) |", "|---|---|---|",
              *(f"| {b} | {', '.join(f'{t:.1f}' for t in ts)} | {median(ts):.1f} |"
                for b, ts in times.items()),
              "", f"Ray's median is {100 * (on_ray / pool - 1):+.1f} % of the pool's."]
    write_lines(args.out, lines)


if __name__ == "__main__":
    main()
