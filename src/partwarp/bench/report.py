"""A Markdown report of a benchmark run: how it was made, the summary, what failed."""

from __future__ import annotations

import datetime
import os
import platform
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from partwarp.bench.config import UNAVAILABLE, BenchConfig, TrialResult
from partwarp.bench.summary import (
    demo_table,
    object_table,
    perception_table,
    summarize,
    summarize_perception,
    summary_table,
)
from partwarp.tasks import get_task


def environment() -> dict[str, str]:
    """Machine and library versions, for the record."""
    from importlib.metadata import version

    return {"date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores, "
                       f"{platform.system()} {platform.release()}",
            "python": platform.python_version(),
            **{name: version(name) for name in ("partwarp", "pybullet", "numpy", "scipy")}}


def report_markdown(config: BenchConfig, results: Sequence[TrialResult], command: str,
                    decisions: Mapping[int, Mapping[str, Mapping[str, Any]]] | None = None
                    ) -> str:
    """The report: command, environment, summary table, a line per demonstration (with what
    each skill decided, given ``decisions`` as :func:`partwarp.bench.summary.demo_table`
    takes them), a line per imported test object, per-trial CPU time, errors."""
    env = environment()
    per_trial: dict[int, float] = {}
    for r in results:
        t = per_trial.setdefault(r.trial, r.timings.get("observe_s", 0.0))
        per_trial[r.trial] = t + r.timings.get("transfer_s", 0.0) + r.timings.get("check_s", 0.0)
    errors = sorted({r.error for r in results if r.error and r.failure != UNAVAILABLE})
    unavailable = sorted({r.error for r in results if r.error and r.failure == UNAVAILABLE})
    lines = [f"# Simulated benchmark: {config.task}, test objects {_test_objects(config)}", "",
             f"Command: `{command}`", "",
             *(f"- {k}: {v}" for k, v in env.items()), "",
             summary_table(summarize(results, config.rows)), "",
             f"Per demonstration ({config.demos}; trial i uses demonstration i mod "
             f"{config.demos}):", "", demo_table(results, config.rows, decisions), "",
             *(["Per test object:", "", objects, ""] if (objects := object_table(
                 results, config.rows)) else []),
             *([f"Perception ({config.segmentation}), labels against the truth:", "",
                perception_table(perceived), ""]
               if (perceived := summarize_perception(results)) else []),
             f"Time per trial (all rows, one core): median "
             f"{np.median(list(per_trial.values())):.2f} s over {len(per_trial)} trials.",
             "", "Configuration: " + ", ".join(f"{k}={v}" for k, v in config.to_dict().items())]
    if unavailable:
        lines += ["", "Unavailable (rows that cannot run on some trials' objects):",
                  *(f"- `{e}`" for e in unavailable[:20])]
    if errors:
        lines += ["", "Errors:", *(f"- `{e}`" for e in errors[:20])]
    return "\n".join(lines) + "\n"


def _test_objects(config: BenchConfig) -> str:
    """Where the test objects came from: the built-in distribution, or per category the
    objects given (their source) or built-in."""
    task = get_task(config.task)
    given = {c: config.objects.get(f"{c}/test") for c in (task.child, task.parent)}
    if not any(given.values()):
        return f"`{config.test_dist}`"
    return ", ".join(f"{c} from `{source}`" if source else f"{c} built-in `{config.test_dist}`"
                     for c, source in given.items())


def command_line() -> str:
    """The command that is running, as typed (program name shortened)."""
    return " ".join(["partwarp", *sys.argv[1:]])
