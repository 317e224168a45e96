"""``partwarp demo``: one demonstration, PSW and IW on new objects, a report (docs/demo.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from partwarp.cli.options import add_seed_option
from partwarp.conventions import SEGMENTATIONS


def add_parser(groups: argparse._SubParsersAction) -> None:
    from partwarp.tasks import TASKS

    parser = groups.add_parser(
        "demo", help="train (or load cached) models, demonstrate once, transfer with PSW and IW "
        "to new objects in simulation, write an HTML report")
    parser.add_argument("--task", default="mug-on-rack",
                        help=f"one of {', '.join(sorted(TASKS))} (default mug-on-rack)")
    parser.add_argument("--n", type=int, default=5, help="new test objects (default 5)")
    parser.add_argument("--out", type=Path, default=Path("partwarp-demo"),
                        help="report folder (default partwarp-demo)")
    add_seed_option(parser, "the training and test objects, the scenes and the fits")
    parser.add_argument("--segmentation", choices=SEGMENTATIONS, default="truth",
                        help="part labels from the simulator (truth, the default) or perceived "
                        "from the rendered RGB-D frames (shown next to the true ones in the "
                        "report)")
    parser.add_argument("--force", action="store_true", help="overwrite a previous report")
    parser.add_argument("--quiet", action="store_true", help="no progress lines or bars")
    parser.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    from partwarp.bench.report import command_line
    from partwarp.bench.summary import short_table
    from partwarp.demo import run_demo

    if args.n < 1:
        raise ValueError(f"--n must be at least 1, got {args.n}")
    result = run_demo(args.task, n=args.n, out=args.out, seed=args.seed, force=args.force,
                      progress=not args.quiet, command=command_line(),
                      segmentation=args.segmentation)
    print(short_table(result.summaries))  # the report files hold the full table
    total = sum(result.timings.values())
    print(f"wrote {result.report} and {result.overview} ({total:.0f} s)")
    return 0
