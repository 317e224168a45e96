"""What the command line says when Ctrl-C stops a command: one line on what was kept.

A command that keeps partial work on purpose says what it kept: it registers
``kept(args) -> str`` with ``parser.set_defaults(kept=...)`` (``bench``: the finished trials).
For any other command the line names the outputs written since it started, which may be
incomplete, or says that nothing was written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

OUTPUTS = ("out", "json", "report")  # the arguments that name what a command writes
# file times come from a coarse clock that may lag time.time() by a tick
_CLOCK_SLACK_S = 0.05


def interrupted_line(args: argparse.Namespace, started: float) -> str:
    """The line for ``args``'s command interrupted after starting at ``started`` (time.time())."""
    kept = getattr(args, "kept", None)
    if kept is not None:
        return f"interrupted; {kept(args)}"
    touched = [str(path) for name in OUTPUTS
               if isinstance(path := getattr(args, name, None), Path)
               and _written_since(path, started - _CLOCK_SLACK_S)]
    if touched:
        return f"interrupted while writing {', '.join(touched)}; it may be incomplete"
    return "interrupted; nothing was written"


def _written_since(path: Path, since: float) -> bool:
    """Whether ``path`` changed since ``since``: the file and the files beside it named after
    it (``<stem>.*``), or the folder and what lies up to two levels under it."""
    if path.is_dir():
        candidates = [path, *path.glob("*"), *path.glob("*/*")]
    else:
        candidates = [path, *(p for p in path.parent.glob("*")
                              if p.name.startswith(f"{path.stem}."))]
    return any(_mtime(p) >= since for p in candidates)


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:  # absent (never written, or removed meanwhile)
        return float("-inf")
