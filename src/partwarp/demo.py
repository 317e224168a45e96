"""The demo: one demonstration, transferred with PSW and IW to new objects, as a report.

:func:`run_demo` trains (or reads cached) category models on built-in objects, records the
expert's demonstration in simulation, transfers it to ``n`` new ``wide`` objects with PSW and IW
and checks each placement in simulation, all through :func:`partwarp.bench.lessons.prepare` and
:func:`~partwarp.bench.trial.run_trial_details`: trial ``i`` is the benchmark's trial ``i``
(``partwarp bench --task T --trials N --seed S`` gives the same results). It writes
``report.html`` (self-contained, opens offline) and ``overview.png`` into the output folder.

Models are cached by :class:`partwarp.cache.ModelCache`.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from partwarp.bench import (
    BenchConfig,
    MethodSummary,
    TrialDetails,
    TrialResult,
    prepare,
    run_trial_details,
    summarize,
)
from partwarp.cache import ModelCache
from partwarp.conventions import OutputExistsError, check_writable
from partwarp.tasks import get_task
from partwarp.viz.report import REPORT_MARKER

REPORT, OVERVIEW = "report.html", "overview.png"
DEMO_FILES = (REPORT, OVERVIEW)
METHODS = ("psw", "iw")
_NEEDS = {"pybullet": "sim", "plotly": "viz", "matplotlib": "viz"}


@dataclass(frozen=True)
class DemoResult:
    """What :func:`run_demo` did: the benchmark config, every row's result, one summary per
    row, the files written, category -> whether its models came from the cache, and seconds
    per stage (``prepare_s``, ``trials_s``, ``report_s``)."""

    config: BenchConfig
    results: list[TrialResult]
    summaries: list[MethodSummary]
    report: Path
    overview: Path
    cached: Mapping[str, bool]
    timings: Mapping[str, float]


def check_output(out: Path, force: bool) -> None:
    """Refuse an output folder that cannot be written, holds anything but a previous demo
    report, or a previous report without ``force``."""
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} is a file, not a folder; choose another output folder")
    check_writable(out, folder=True)
    if not out.is_dir():
        return
    foreign = sorted(p.name for p in out.iterdir() if p.name not in DEMO_FILES)
    report = out / REPORT
    if report.is_file() and REPORT_MARKER not in report.read_text(errors="replace")[:2000]:
        foreign.append(REPORT)
    if foreign:
        raise FileExistsError(f"{out} holds files that are not a partwarp demo report "
                              f"({', '.join(foreign)}); choose another output folder")
    if any((out / f).exists() for f in DEMO_FILES) and not force:
        raise OutputExistsError(f"{out} already holds a demo report")


def run_demo(task: str = "mug-on-rack", *, n: int = 5, out: str | Path = "partwarp-demo",
             seed: int = 0, force: bool = False, progress: bool = True, n_train: int = 5,
             cache_dir: str | Path | None = None, command: str | None = None,
             segmentation: str = "truth", **train_options: Any) -> DemoResult:
    """Run the demo (module docstring) and write its report into ``out``.

    ``n``: test trials; ``n_train`` / ``train_options``: training objects per category and
    options for :func:`partwarp.category.train_category` (smaller models for quick runs);
    ``cache_dir``: where models are cached (default ``cache_root() / "models"``);
    ``command``: the command line, for the report; ``segmentation``: where the clouds' part
    labels come from (``BenchConfig.segmentation``; perceived labels are shown next to the
    true ones). Arguments are checked before any work.
    """
    get_task(task)
    if n < 1:
        raise ValueError(f"the demo needs at least 1 test trial, got n={n}")
    out = Path(out)
    check_output(out, force)
    missing = sorted({extra for module, extra in _NEEDS.items()
                      if importlib.util.find_spec(module) is None})
    if missing:
        raise RuntimeError(f"partwarp demo needs the {' and '.join(missing)} extra(s): "
                           "pip install 'partwarp[all]'")
    from threadpoolctl import threadpool_limits
    from tqdm import tqdm

    from partwarp.sim.world import World
    from partwarp.viz.report import save_overview_png, write_report_html

    config = BenchConfig(task, METHODS, n, seed, "wide", n_train=n_train,
                         segmentation=segmentation)
    cache = ModelCache(Path(cache_dir) if cache_dir is not None else None, progress)
    start = time.perf_counter()
    bench = prepare(config, trainer=cache.train, **train_options)
    prepared = time.perf_counter()
    _say(progress, f"demonstration recorded and checked, skills learned "
                   f"({prepared - start:.1f} s); transferring to {n} new objects ...")
    trials: list[TrialDetails] = []
    # one BLAS thread, as in the benchmark's workers: the same arithmetic, the same results
    with threadpool_limits(1), World() as world:
        for i in tqdm(range(n), desc="trials", unit="trial", disable=not progress,
                      file=sys.stderr):
            trials.append(run_trial_details(bench, i, world))
    tried = time.perf_counter()
    results = [r for t in trials for r in t.results]
    summaries = summarize(results, config.rows)
    _say(progress, f"writing {out / REPORT} and {out / OVERVIEW} ...")
    out.mkdir(parents=True, exist_ok=True)
    info = {"command": command} if command else {}
    timings = {"prepare_s": prepared - start, "trials_s": tried - prepared}
    report = write_report_html(out / REPORT, bench, trials, summaries, info, dict(cache.hits),
                               timings)
    overview = save_overview_png(out / OVERVIEW, bench, trials)
    timings["report_s"] = time.perf_counter() - tried
    return DemoResult(config, results, summaries, report, overview, dict(cache.hits), timings)


def _say(progress: bool, line: str) -> None:
    if progress:
        print(line, file=sys.stderr, flush=True)
