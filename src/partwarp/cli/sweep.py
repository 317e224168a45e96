"""``partwarp sweep SWEEP.toml --out DIR``: a grid of benchmark runs (docs/distributed.md).

A sweep file has three tables, each key a ``partwarp bench`` option without its dashes and
with a value as that option takes it (``true`` / ``false`` for a flag, a list for a repeatable
option): ``[fixed]``, the options every cell shares; ``[grid]``, a list of values per option,
one cell per combination; ``[options.NAME]``, named option sets that ``grid.options`` lists.
Every cell is the ``partwarp bench`` run of its options, with its own results file
``DIR/CELL.jsonl`` (resumed as ``bench`` resumes one) and summary ``DIR/CELL.json``;
``DIR/sweep.json`` records the cells, and ``DIR/summary.md`` / ``summary.json`` hold one row
per cell, rewritten as each cell ends. Every cell is checked before any runs.
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
import sys
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

from partwarp.cli import bench
from partwarp.cli.options import add_backend_options, check_backend, open_backend

TABLES = ("fixed", "grid", "options")
OPTION_SETS = "options"  # the grid key whose values name [options.NAME] tables
# bench options the sweep sets for every cell itself
RUN_LEVEL = {"out", "json", "report", "force", "quiet", "workers", "backend", "address", "help"}
MANIFEST, SUMMARY = "sweep.json", "summary"


def add_parser(groups: argparse._SubParsersAction) -> None:
    parser = groups.add_parser("sweep", help="a grid of benchmark runs, one results file each, "
                               "and one summary table")
    parser.add_argument("sweep", type=Path, help="the sweep file (TOML)")
    parser.add_argument("--out", type=Path, required=True,
                        help="folder of the cells' results and the summary; a rerun resumes it")
    add_backend_options(parser)
    parser.add_argument("--force", action="store_true", help="start afresh in a folder that "
                        "holds another sweep (its files are removed)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines or bars")
    parser.set_defaults(func=_sweep, kept=_kept)


class _CellParser(argparse.ArgumentParser):
    """``partwarp bench``'s options, whose errors raise instead of exiting."""

    def error(self, message: str) -> NoReturn:
        raise ValueError(message)


def _cell_parser() -> tuple[_CellParser, dict[str, argparse.Action]]:
    parser = _CellParser(prog="partwarp bench", add_help=False)
    bench.add_arguments(parser)
    keys = {a.option_strings[0].removeprefix("--"): a for a in parser._actions
            if a.option_strings and a.dest not in RUN_LEVEL}
    return parser, keys


def expand(sweep: Mapping[str, Any]) -> list[tuple[str, dict[str, Any], list[str]]]:
    """The cells of a parsed sweep file: (name, grid values, ``partwarp bench`` arguments).
    ValueError, naming the key, for an unknown table or key, a value of the wrong kind, an
    empty grid, an option set that is not defined or not used, or two cells of one name."""
    unknown = sorted(set(sweep) - set(TABLES))
    if unknown:
        raise ValueError(f"unknown table(s) {unknown}; a sweep file has {list(TABLES)}")
    fixed, grid, sets = (sweep.get(t, {}) for t in TABLES)
    for table, name in ((fixed, "fixed"), (grid, "grid"), (sets, "options")):
        if not isinstance(table, dict):
            raise ValueError(f"{name} must be a table ([{name}]), got {table!r}")
    if bad := [k for k, v in grid.items() if not isinstance(v, list)]:
        raise ValueError(f"grid.{bad[0]} must be a list of values, got {grid[bad[0]]!r}")
    if not grid or not all(grid.values()):
        empty = [k for k, v in grid.items() if not v]
        raise ValueError(f"the grid is empty ({'no [grid] values' if not grid else empty}): "
                         "give [grid] a non-empty list of values per option")
    chosen = grid.get(OPTION_SETS, [])
    if missing := [n for n in chosen if n not in sets]:
        raise ValueError(f"grid.options names {missing}, which no [options.NAME] table defines")
    if unused := sorted(set(sets) - set(chosen)):
        raise ValueError(f"option set(s) {unused} are not in grid.options")
    parser, keys = _cell_parser()
    _check_keys(fixed, "fixed", keys)
    _check_keys({k: v for k, v in grid.items() if k != OPTION_SETS}, "grid", keys)
    for name, options in sets.items():
        _check_keys(options, f"options.{name}", keys)
        if clash := sorted(set(options) & (set(fixed) | set(grid))):
            raise ValueError(f"options.{name} sets {clash}, which [fixed] or [grid] sets too")
    if clash := sorted(set(fixed) & set(grid)):
        raise ValueError(f"{clash} are both in [fixed] and in [grid]")
    cells = []
    for values in itertools.product(*grid.values()):
        settings = dict(zip(grid, values, strict=True))
        options = {**fixed, **{k: v for k, v in settings.items() if k != OPTION_SETS},
                   **sets.get(settings.get(OPTION_SETS), {})}
        name = "_".join(f"{k}-{_slug(v)}" for k, v in settings.items())
        argv = [a for key, value in options.items() for a in _flag(keys[key], key, value)]
        try:
            parser.parse_args(argv)
        except ValueError as exc:
            raise ValueError(f"cell {name}: {exc}") from None
        cells.append((name, settings, argv))
    names = [c[0] for c in cells]
    if len(set(names)) < len(names):
        raise ValueError(f"two cells are both named {next(n for n in names if names.count(n) > 1)}"
                         ": a grid list holds a value twice")
    return cells


def _check_keys(table: Mapping[str, Any], where: str, keys: Mapping[str, Any]) -> None:
    if unknown := sorted(set(table) - set(keys)):
        raise ValueError(f"unknown key(s) {unknown} in [{where}]; the keys are partwarp bench's "
                         f"options: {', '.join(sorted(keys))}")


def _flag(action: argparse.Action, key: str, value: Any) -> list[str]:
    """``partwarp bench`` arguments that give ``key`` (``action``'s option) ``value``."""
    if action.nargs == 0:  # a flag
        if not isinstance(value, bool):
            raise ValueError(f"{key} is a flag: true or false, got {value!r}")
        return [f"--{key}"] if value else []
    if isinstance(action, argparse._AppendAction):
        values = value if isinstance(value, list) else [value]
        return [a for v in values for a in (f"--{key}", str(v))]
    if isinstance(value, list | dict | bool):
        raise ValueError(f"{key} takes one value, as partwarp bench's --{key} does, got "
                         f"{value!r}")
    return [f"--{key}", str(value)]


def _slug(value: Any) -> str:
    text = "+".join(map(str, value)) if isinstance(value, list) else str(value)
    return re.sub(r"[^A-Za-z0-9.+=-]", "-", text)


def _sweep(args: argparse.Namespace) -> int:
    try:
        cells = expand(tomllib.loads(args.sweep.read_text()))
    except ValueError as exc:  # tomllib's errors are ValueErrors too
        raise ValueError(f"{args.sweep}: {exc}") from None
    check_backend(args)
    parser, _ = _cell_parser()
    runs = []
    for name, _settings, argv in cells:  # every cell's options and files, before any work
        cell = parser.parse_args([*argv, "--out", str(args.out / f"{name}.jsonl"),
                                  "--json", str(args.out / f"{name}.json"), "--force"])
        cell.quiet, cell.workers, cell.backend, cell.address = (
            args.quiet, args.workers, args.backend, args.address)
        try:
            runs.append((cell, bench.config_of(cell)))
        except ValueError as exc:
            raise ValueError(f"cell {name}: {exc}") from None
    manifest = {"cells": [{"name": n, "settings": s, "bench": a} for n, s, a in cells]}
    _claim(args.out, manifest, args.force)
    for cell, config in runs:
        bench.check_files(cell, config)
    (args.out / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    with open_backend(args) as backend:
        for i, ((name, _, _), (cell, config)) in enumerate(zip(cells, runs, strict=True)):
            if not args.quiet:
                print(f"cell {i + 1} of {len(cells)}: {name}", file=sys.stderr, flush=True)
            bench.run_bench(cell, config, backend)
            write_summary(args.out, manifest["cells"])
    print(f"summary of {len(cells)} cells: {args.out / SUMMARY}.md, {args.out / SUMMARY}.json")
    return 0


def _claim(out: Path, manifest: Mapping[str, Any], force: bool) -> None:
    """``out`` is this sweep's: new, empty, or holding this sweep's files; with ``force``, the
    files of the sweep it held are removed."""
    earlier = out / MANIFEST
    if earlier.exists():
        held = json.loads(earlier.read_text())
        if held == json.loads(json.dumps(manifest)):
            return
        if not force:
            raise ValueError(f"{out} holds the results of another sweep ({earlier} lists other "
                             "cells); use another folder, or --force to start afresh")
        for cell in held.get("cells", []):
            for suffix in (".jsonl", ".json"):
                (out / f"{cell['name']}{suffix}").unlink(missing_ok=True)
        for suffix in (".md", ".json"):
            (out / f"{SUMMARY}{suffix}").unlink(missing_ok=True)
    elif out.exists() and any(out.iterdir()) and not force:
        raise ValueError(f"{out} holds files but no {MANIFEST}: not a sweep's folder; use "
                         "another folder, or --force to write there")
    out.mkdir(parents=True, exist_ok=True)


def write_summary(out: Path, cells: Sequence[Mapping[str, Any]]) -> None:
    """``summary.md`` and ``summary.json``: a row per cell whose run has ended, with its own
    summary (its ``CELL.json``)."""
    from partwarp.bench import MethodSummary

    done = []
    for cell in cells:
        if (own := out / f"{cell['name']}.json").exists():
            held = json.loads(own.read_text())
            done.append({**cell, "results": f"{cell['name']}.jsonl",
                         "trials": held["config"]["trials"], "summary": held["summary"]})
    (out / f"{SUMMARY}.json").write_text(json.dumps({"cells": done}, indent=2) + "\n")
    keys = list(cells[0]["settings"]) if cells else []
    rows = list(dict.fromkeys(s["method"] for cell in done for s in cell["summary"]))
    lines = [f"| {' | '.join(keys)} | trials | {' | '.join(rows)} | results |",
             "|---" * (len(keys) + len(rows) + 2) + "|"]
    for cell in done:
        by_row = {s["method"]: MethodSummary(**s) for s in cell["summary"]}
        rates = [by_row[r].rate_cell() if r in by_row else "-" for r in rows]
        lines.append(f"| {' | '.join(_slug(cell['settings'][k]) for k in keys)} | "
                     f"{cell['trials']} | "
                     f"{' | '.join(rates)} | [{cell['results']}]({cell['results']}) |")
    (out / f"{SUMMARY}.md").write_text("\n".join(lines) + "\n")


def _kept(args: argparse.Namespace) -> str:
    return (f"{args.out} holds every cell and trial finished so far; run the same command to "
            "resume")
