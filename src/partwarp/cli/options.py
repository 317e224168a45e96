"""What every sub-command shares: the parser class and the ``--seed`` option."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from partwarp.conventions import OutputExistsError, check_writable

_UNSIGNED = r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_NEGATIVE_FIRST = re.compile(rf"-{_UNSIGNED}(?:,[-+]?{_UNSIGNED})*")  # -0.72,0.36,0.55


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
