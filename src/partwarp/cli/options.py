"""What every sub-command shares: the parser class, the ``--seed`` option, the
per-category ``--up`` / ``--scale`` options for users' meshes and the options of where
benchmark trials run (``--workers``, ``--backend``, ``--address``)."""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Collection, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from partwarp.conventions import OutputExistsError, check_writable

_UNSIGNED = r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_NEGATIVE_FIRST = re.compile(rf"-{_UNSIGNED}(?:,[-+]?{_UNSIGNED})*")  # -0.72,0.36,0.55
T = TypeVar("T")

if TYPE_CHECKING:
    from partwarp.bench.runner import Backend


class Parser(argparse.ArgumentParser):
    """An argument parser that takes a comma-separated list of numbers starting with '-'
    (``--camera -0.72,0.36,0.55``) for a value: argparse itself takes only a single negative
    number for one, and anything else starting with '-' for an (unknown) option."""

    def _parse_optional(self, arg_string: str):  # argparse's hook: its return type varies
        if _NEGATIVE_FIRST.fullmatch(arg_string):
            return None  # a value, not an option
        return super()._parse_optional(arg_string)


def check_output(path: Path, force: bool) -> None:
    """An output file that can be written, and that is kept if it exists unless ``--force``
    was given."""
    check_writable(path)
    if path.exists() and not force:
        raise OutputExistsError(f"{path} exists")


def add_seed_option(parser: argparse.ArgumentParser, draws: str) -> None:
    """``--seed``, saying what it draws."""
    parser.add_argument("--seed", type=int, default=0,
                        help=f"random seed of {draws} (default %(default)s)")


def add_backend_options(parser: argparse.ArgumentParser) -> None:
    """``--workers``, ``--backend`` and ``--address`` (:func:`open_backend` reads them)."""
    parser.add_argument("--workers", type=int, default=1,
                        help="processes for the lessons and the trials; with --backend ray "
                        "the local Ray instance's CPUs (with --address the cluster's CPUs run "
                        "the trials; default 1)")
    parser.add_argument("--backend", choices=("process", "ray"), default="process",
                        help="run the trials in a process pool or as Ray tasks (needs "
                        "partwarp[ray]; docs/distributed.md; default %(default)s)")
    parser.add_argument("--address", help="with --backend ray: the cluster's head, HOST:PORT, "
                        "ray://HOST:PORT or auto (default: start a local Ray instance)")


def check_backend(args: argparse.Namespace) -> None:
    """Before any work: the backend options make sense, and Ray is installed if asked for."""
    if args.workers < 1:
        raise ValueError(f"--workers must be at least 1, got {args.workers}")
    if args.address is not None and args.backend != "ray":
        raise ValueError("--address is the Ray cluster's: it needs --backend ray")
    if args.backend == "ray":
        from partwarp.bench.distributed import check_reachable, import_ray

        import_ray()
        if args.address not in (None, "auto"):
            check_reachable(args.address)


@contextmanager
def open_backend(args: argparse.Namespace) -> Iterator[Backend]:
    """The backend ``args`` name (checked with :func:`check_backend`), connected: Ray's
    cluster reachable, or an error."""
    from partwarp.bench.runner import ProcessBackend

    if args.backend == "process":
        yield ProcessBackend(args.workers)
        return
    from partwarp.bench.distributed import RayBackend

    with RayBackend(args.address, args.workers) as backend:
        yield backend


def add_units_options(parser: argparse.ArgumentParser) -> None:
    """``--up`` and ``--scale`` for users' meshes, each a bare value (every category) or
    ``CATEGORY=VALUE``, repeatable (:func:`per_category` reads them)."""
    parser.add_argument("--up", action="append", default=[], metavar="[CATEGORY=]AXIS",
                        help="up axis of the given meshes (x, y, z, -x, -y, -z: --up=-y; "
                        "ShapeNet is y), for every category or one (--up mug=y --up rack=z); "
                        "default: the object.json beside the meshes, else the importer's")
    parser.add_argument("--scale", action="append", default=[], metavar="[CATEGORY=]FACTOR",
                        help="factor from the given meshes' units to metres, for every "
                        "category or one (--scale mug=0.18); default: the object.json beside "
                        "the meshes, else 1")


def per_category(values: Sequence[str], flag: str, categories: Collection[str],
                 convert: Callable[[str], T]) -> dict[str, T]:
    """Category -> value of a repeatable ``--flag [CATEGORY=]VALUE`` option, for each of
    ``categories``: its own value, else the bare one; categories without either are left
    out. ValueError naming the flag for a value ``convert`` refuses (it raises ValueError), a
    category given twice or one not among ``categories``."""
    chosen: dict[str | None, T] = {}
    for spec in values:
        category, sep, value = spec.rpartition("=")
        key = category if sep else None
        if sep and not category or not value:
            raise ValueError(f"{flag} takes VALUE or CATEGORY=VALUE, got {spec!r}")
        if key is not None and key not in categories:
            raise ValueError(f"{flag} {spec}: no {key!r} objects are given (given: "
                             f"{', '.join(sorted(categories)) or 'none'})")
        if key in chosen:
            raise ValueError(f"{flag} is given twice for "
                             f"{'every category' if key is None else repr(key)}")
        try:
            chosen[key] = convert(value)
        except ValueError as exc:
            raise ValueError(f"{flag} {spec}: {exc}") from exc
    return {c: chosen[c] if c in chosen else chosen[None] for c in categories
            if c in chosen or None in chosen}


def positive_number(text: str) -> float:
    """``text`` as a positive, finite number, or ValueError saying what it got."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expected a positive number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"expected a positive number, got {text!r}")
    return value
