"""The benchmark's results file (JSON lines): a first line ``{"config": {...}}``, then one
:class:`~partwarp.bench.config.TrialResult` per (trial, method) as trials finish, in any order.
A last line without its newline is the write of a run that was killed during it: it is not
read, and a resumed run writes over it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO

from partwarp.bench.config import BenchConfig, TrialResult


def open_results(out: str | Path, config: BenchConfig, append: bool) -> IO[str]:
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    if append:  # a torn last line (module docstring) is dropped
        text = path.read_bytes()
        with path.open("r+b") as torn:
            torn.truncate(text.rfind(b"\n") + 1)
    sink = path.open("a" if append else "w")
    if not append:
        sink.write(json.dumps({"config": config.to_dict()}) + "\n")
    return sink


def read_results(path: str | Path, config: BenchConfig | None = None) -> list[TrialResult]:
    """The trial results of a results file; with ``config``, check it was written with it."""
    text = Path(path).read_text()
    lines = [json.loads(line) for line in text[:text.rfind("\n") + 1].splitlines()
             if line.strip()]
    if not lines or "config" not in lines[0]:
        raise ValueError(f"{path}: not a benchmark results file (no config line)")
    if config is not None and lines[0]["config"] != json.loads(json.dumps(config.to_dict())):
        raise ValueError(f"{path}: written by a run with another configuration; use another "
                         "results file or the same configuration")
    return [TrialResult(**line) for line in lines[1:]]
