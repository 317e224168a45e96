"""What every benchmark result file starts with (the command, date, machine and versions), and
writing it."""

from __future__ import annotations

import datetime
import os
import platform
import sys
from pathlib import Path

import numpy as np
import scipy
import trimesh

import partwarp


def header(title: str, argv: list[str] | None) -> list[str]:
    """Markdown lines: title, exact command, date, machine (cores, load) and library versions."""
    script = Path(sys.argv[0]).name
    args = " ".join(argv if argv is not None else sys.argv[1:])
    return [
        f"# {title}", "",
        f"Command: `python benchmarks/{script} {args}`  ",
        f"Date: {datetime.datetime.now().isoformat(timespec='minutes')}  ",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, load average at start "
        f"{os.getloadavg()[0]:.1f} (a shared machine: timings are noisy)  ",
        f"Versions: partwarp {partwarp.__version__}, Python {platform.python_version()}, numpy "
        f"{np.__version__}, scipy {scipy.__version__}, trimesh {trimesh.__version__}", "",
    ]


def write_lines(path: Path, lines: list[str]) -> None:
    """Write a result file's Markdown lines, making its folder if needed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
