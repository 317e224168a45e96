"""``partwarp bench``: the simulated benchmark (docs/benchmark.md)."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

from partwarp.cli.options import (
    add_backend_options,
    add_seed_option,
    add_units_options,
    check_backend,
    check_output,
    open_backend,
    per_category,
    positive_number,
)
from partwarp.conventions import SEGMENTATIONS, OutputExistsError, check_writable
from partwarp.objects.base import PartObject

if TYPE_CHECKING:
    from partwarp.bench import BenchConfig, TrialResult
    from partwarp.bench.runner import Backend


def add_parser(groups: argparse._SubParsersAction) -> None:
    parser = groups.add_parser("bench", help="simulated benchmark: methods on identical trials")
    add_arguments(parser)
    parser.set_defaults(func=_bench, kept=_kept)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The command's options (``partwarp sweep`` reads its cells with them too)."""
    from partwarp.sim.cameras import DEFAULT_RESOLUTION
    from partwarp.tasks import TASKS

    parser.add_argument("--task", choices=sorted(TASKS), required=True, help="the task")
    parser.add_argument("--methods", default="psw,iw", help="comma-separated (default psw,iw)")
    parser.add_argument("--trials", type=int, default=300,
                        help="trials per method, each a new object pair and scene "
                        "(default %(default)s)")
    add_seed_option(parser, "the objects, the demonstrations, the scenes and the fits")
    parser.add_argument("--demos", type=int, default=1,
                        help="independent demonstrations, each with its own training objects "
                             "and scene; the trials are split evenly among them (default 1)")
    add_backend_options(parser)
    parser.add_argument("--test-dist", default="wide", help="built-in test distribution "
                        "(default %(default)s)")
    parser.add_argument("--train-dist", default="train", help="built-in training distribution "
                        "(default %(default)s)")
    parser.add_argument("--pose", choices=("upright", "any"), default="upright",
                        help="child start pose: upright, or tilted up to 60 degrees and held "
                        "(default %(default)s)")
    parser.add_argument("--n-train", type=int, default=5, help="training objects per category "
                        "(default %(default)s)")
    parser.add_argument("--train-objects", action="append", default=[], metavar="CATEGORY=DIR",
                        help="train on the meshes in DIR (one folder per object with a mesh "
                        "per part, or single meshes split by the category's segmenter; an "
                        "object.json there may give their up axis and scale)")
    parser.add_argument("--test-objects", action="append", default=[], metavar="CATEGORY=DIR",
                        help="draw test objects from DIR (same layout)")
    add_units_options(parser)
    parser.add_argument("--resolution", default="x".join(map(str, DEFAULT_RESOLUTION)),
                        help="camera image WIDTHxHEIGHT (default %(default)s)")
    parser.add_argument("--depth-noise", type=float, default=0.0, help="depth noise std "
                        "(m, default %(default)s)")
    parser.add_argument("--drop", type=float, default=0.0, help="fraction of points dropped "
                        "(default %(default)s)")
    parser.add_argument("--no-viewpoints", action="store_true",
                        help="do not give the methods the cameras' positions (no free-space "
                             "term in the fits)")
    parser.add_argument("--no-oracle", action="store_true", help="skip the expert's row")
    parser.add_argument("--segmentation", choices=SEGMENTATIONS, default="truth",
                        help="part labels from the simulator (truth, default) or perceived from "
                        "the rendered RGB-D frames alone: by the category models or by prompts "
                        "clicked on one camera's image (docs/perception.md)")
    parser.add_argument("--save-frames", type=Path, metavar="DIR",
                        help="save every scene's rendered RGB-D frames in DIR (the frames "
                        "format: DIR/demo_DD, DIR/trial_TTTTT)")
    parser.add_argument("--out", type=Path, help="per-trial results (JSON lines); an existing "
                        "file of the same run is resumed")
    parser.add_argument("--json", type=Path, help="write the summary as JSON")
    parser.add_argument("--report", type=Path, help="write a Markdown report (command, date, "
                        "machine, versions, summary)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --json or "
                        "--report file (an existing --out file is resumed, not overwritten)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines or bars")


def _bench(args: argparse.Namespace) -> int:
    config = config_of(args)
    check_backend(args)
    check_files(args, config)
    with open_backend(args) as backend:
        run_bench(args, config, backend)
    return 0


def check_files(args: argparse.Namespace, config: BenchConfig) -> None:
    """Before any work: the output files can be written, ``--json`` / ``--report`` exist only
    with ``--force``, an existing ``--out`` file is this run's (and it says so)."""
    if args.out is not None:  # resumed, not refused, when it exists
        check_writable(args.out)
    for path in (args.json, args.report):
        if path is not None:
            check_output(path, args.force)
    if args.save_frames is not None:
        check_writable(args.save_frames, folder=True)
        if args.save_frames.exists() and any(args.save_frames.iterdir()) and not args.force:
            raise OutputExistsError(f"{args.save_frames} is not empty; pass --force to write "
                                    "frames into it")
    if args.out is not None and args.out.exists():
        _say(args, _resuming(args.out, config))


def run_bench(args: argparse.Namespace, config: BenchConfig, backend: Backend
              ) -> list[TrialResult]:
    """The run ``args`` asks for (``config``, checked with :func:`check_files`): load the
    objects, learn the lessons, run the trials on ``backend``, print and write the summary."""
    from partwarp.bench import prepare, run_benchmark, summarize, summary_table
    from partwarp.bench.summary import summarize_perception
    from partwarp.cache import ModelCache
    from partwarp.objects.convex import progress_shown

    with progress_shown(not args.quiet):
        train, test = (_load_all(specs, *_units(args))
                       for specs in (args.train_objects, args.test_objects))
    _check_test_objects(args, config, test)
    # lessons learned in a pool would print over each other: their models train quietly
    serial = args.workers == 1 or config.demos == 1
    bench = prepare(config, train, test, workers=args.workers, progress=not args.quiet,
                    trainer=ModelCache(progress=serial and not args.quiet).train,
                    frames_to=args.save_frames)
    results = run_benchmark(bench, args.out, progress=not args.quiet, backend=backend)
    summaries = summarize(results, config.rows)
    decisions = {lesson.index: lesson.decisions() for lesson in bench.lessons}
    print(summary_table(summaries))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "config": config.to_dict(), "summary": [asdict(s) for s in summaries],
            **({"perception": asdict(p)} if (p := summarize_perception(results)) else {}),
            "demonstrations": [{"index": d, "seed": list(bench.lessons[d].seed),
                                "skills": said} for d, said in decisions.items()]},
            indent=2) + "\n")
    if args.report is not None:
        from partwarp.bench.report import command_line, report_markdown

        args.report.parent.mkdir(parents=True, exist_ok=True)
        args.report.write_text(report_markdown(config, results, command_line(), decisions))
    return results


def config_of(args: argparse.Namespace) -> BenchConfig:
    """The run's config from the arguments, every one checked (before any file or work)."""
    from partwarp.bench import BenchConfig

    if args.demos < 1 or args.demos > args.trials:
        raise ValueError(f"--demos must be between 1 and --trials ({args.trials}), got "
                         f"{args.demos}")
    width, x, height = args.resolution.partition("x")
    if not (x and width.isdigit() and height.isdigit()):
        raise ValueError(f"--resolution takes WIDTHxHEIGHT in pixels, got {args.resolution!r}")
    _check_categories(args)
    ups, scales = _units(args)
    return BenchConfig(
        args.task, tuple(m.strip() for m in args.methods.split(",") if m.strip()), args.trials,
        args.seed, args.test_dist, args.train_dist, args.pose, args.n_train,
        resolution=(int(width), int(height)), depth_noise_m=args.depth_noise, drop=args.drop,
        viewpoints=not args.no_viewpoints, oracle=not args.no_oracle,
        segmentation=args.segmentation,
        objects={f"{k}/{side}": _source(v, ups.get(k), scales.get(k))
                 for side, specs in (("train", args.train_objects), ("test", args.test_objects))
                 for k, v in (_split(s) for s in specs)}, demos=args.demos)


def _check_categories(args: argparse.Namespace) -> None:
    """Given objects are of the task's child or parent category."""
    from partwarp.tasks import get_task

    task = get_task(args.task)
    for flag, specs, takes in (("--train-objects", args.train_objects, list(task.trained)),
                               ("--test-objects", args.test_objects, [task.child, task.parent])):
        for category, _ in map(_split, specs):
            if category not in takes:
                raise ValueError(f"{flag} {category}=...: {args.task} takes "
                                 f"{', '.join(takes[:-1])} and {takes[-1]} objects, not "
                                 f"{category!r}")


def _units(args: argparse.Namespace) -> tuple[dict[str, str], dict[str, float]]:
    """Category -> ``--up`` and category -> ``--scale`` for the categories of given objects
    (those without a flag are left to their object.json)."""
    given = {_split(s)[0] for s in (*args.train_objects, *args.test_objects)}
    return (per_category(args.up, "--up", given, str),
            per_category(args.scale, "--scale", given, positive_number))


def _source(folder: str, up: str | None, scale: float | None) -> str:
    """What the results file records of given objects: their folder and the flags applied."""
    flags = [f"{name} {value}" for name, value in (("up", up), ("scale", scale))
             if value is not None]
    return f"{folder} ({', '.join(flags)})" if flags else folder


def _check_test_objects(args: argparse.Namespace, config: BenchConfig,
                        test: dict[str, list[PartObject]]) -> None:
    """Before any training: say which given test objects lack the task's frames (no oracle on
    them), and refuse test objects of which no pair can be done (trial 0's draw)."""
    import numpy as np

    from partwarp.bench.trial import draw_pair
    from partwarp.tasks import get_task

    task = get_task(config.task)
    for category, objects in test.items():
        role = "child" if category == task.child else "parent"
        lacking = {o.params.get("source", "?"): task.lacking(o, role) for o in objects}
        lacking = {source: names for source, names in lacking.items() if names}
        if lacking:
            _say(args, f"{len(lacking)} of {len(objects)} test {category} objects lack task "
                 "frames (no oracle or offset on their trials): " + "; ".join(
                     f"{source}: {', '.join(names)}" for source, names in lacking.items()))
    if test:
        draw_pair(task, test, config.test_dist, np.random.default_rng([config.seed, 0]))


def _resuming(out: Path, config: BenchConfig) -> str:
    """What an existing results file holds (refused now if it is another run's)."""
    from partwarp.bench import read_results

    done = {(r.trial, r.method) for r in read_results(out, config)}
    finished = sum(all((i, m) in done for m in config.rows) for i in range(config.trials))
    return f"resuming {out}: {finished} of {config.trials} trials already done"


def _kept(args: argparse.Namespace) -> str:
    """What Ctrl-C leaves: the results file holds every finished trial."""
    if args.out is None:
        return "no trial results were kept (with --out FILE they are, and a rerun resumes)"
    if not args.out.exists():
        return f"no trial had finished; {args.out} was not written"
    return f"{args.out} holds the trials finished so far; run the same command to resume"


def _say(args: argparse.Namespace, line: str) -> None:
    if not args.quiet:
        print(line, file=sys.stderr, flush=True)


def _split(spec: str) -> tuple[str, str]:
    category, sep, folder = spec.partition("=")
    if not sep or not category or not folder:
        raise ValueError(f"expected CATEGORY=DIR, got {spec!r}")
    return category, folder


def _load_all(specs: list[str], ups: dict[str, str], scales: dict[str, float]
              ) -> dict[str, list[PartObject]]:
    """Category -> objects of every ``CATEGORY=DIR`` spec."""
    from partwarp.objects.importing import load_objects

    return {category: load_objects(folder, category, up=ups.get(category),
                                   scale=scales.get(category))
            for category, folder in map(_split, specs)}
