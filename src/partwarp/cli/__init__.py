"""The ``partwarp`` command: one sub-command group per job, each a thin layer over the library."""

from __future__ import annotations

import argparse
import sys
import time

from partwarp import __version__
from partwarp.conventions import OutputExistsError


def build_parser() -> argparse.ArgumentParser:
    from partwarp.cli import bench, demo, models, objects, perceive, skill, sweep
    from partwarp.cli.options import Parser

    parser = Parser(
        prog="partwarp",
        description="One-shot, cross-geometry skill transfer by part decomposition.")
    parser.add_argument("--version", action="version", version=f"partwarp {__version__}")
    groups = parser.add_subparsers(dest="group", required=True, metavar="COMMAND")
    objects.add_parser(groups)
    models.add_parser(groups)
    bench.add_parser(groups)
    sweep.add_parser(groups)
    skill.add_parser(groups)
    perceive.add_parser(groups)
    demo.add_parser(groups)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code."""
    args = build_parser().parse_args(argv)
    started = time.time()
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        from partwarp.cli.interrupt import interrupted_line

        print(f"partwarp: {interrupted_line(args, started)}", file=sys.stderr)
        return 130  # what a shell reports for a command ended by SIGINT
    except OutputExistsError as err:  # the library says what exists; the flag is the CLI's
        print(f"partwarp: error: {err}; pass --force to overwrite", file=sys.stderr)
        return 2
    # OSError: e.g. a disk that filled up; ImportError: an optional extra not installed
    except (ValueError, OSError, RuntimeError, ImportError) as err:
        print(f"partwarp: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
