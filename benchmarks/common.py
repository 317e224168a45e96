"""What every benchmark result file starts with (the command, date, machine and versions),
writing it, and the random test poses the fit benchmarks share."""

from __future__ import annotations

import datetime
import os
import platform
import sys
from pathlib import Path

import numpy as np
import scipy
import trimesh
from scipy.spatial.transform import Rotation

import partwarp
from partwarp.geometry import make_pose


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


def random_pose(mode: str, rng: np.random.Generator) -> np.ndarray:
    """A test pose in front of the benchmarks' cameras: a random yaw ("upright") or a random
    rotation ("any"), at a random spot of a 10 x 20 cm patch 0.4-0.5 m along x."""
    rot = (Rotation.from_rotvec([0, 0, rng.uniform(-np.pi, np.pi)]) if mode == "upright"
           else Rotation.random(random_state=rng))
    return make_pose(rot, [rng.uniform(0.4, 0.5), rng.uniform(-0.1, 0.1), 0.0])
