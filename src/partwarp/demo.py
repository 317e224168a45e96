"""The demo: one demonstration, transferred with PSW and IW to new objects, as a report.

:func:`run_demo` trains (or reads cached) category models on built-in objects, records the
expert's demonstration in simulation, transfers it to ``n`` new ``wide`` objects with PSW and IW
and checks each placement in simulation, all through :func:`partwarp.bench.runner.prepare` and
:func:`~partwarp.bench.runner.run_trial_details`: trial ``i`` is the benchmark's trial ``i``
(``partwarp bench --task T --trials N --seed S`` gives the same results). It writes
``report.html`` (self-contained, opens offline) and ``overview.png`` into the output folder.

Models are cached by :class:`ModelCache` under ``models/`` of :func:`partwarp.cache.cache_root`,
one folder per category model, keyed by the training meshes, the state of the run's rng before
training, the training options and the partwarp version. The rng state after training is stored
with the model and restored on a hit, so what follows (the demonstration, the skills) is the
same as after training.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import shutil
import sys
import tempfile
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from partwarp import __version__
from partwarp.bench.runner import (
    BenchConfig,
    MethodSummary,
    TrialDetails,
    TrialResult,
    prepare,
    run_trial_details,
    summarize,
)
from partwarp.bench.tasks import get_task
from partwarp.cache import cache_root
from partwarp.category import CategoryModel, train_category
from partwarp.objects.base import PartObject
from partwarp.viz.report import REPORT_MARKER

REPORT, OVERVIEW = "report.html", "overview.png"
DEMO_FILES = (REPORT, OVERVIEW)
METHODS = ("psw", "iw")
CACHE_VERSION = 1  # bump when what a cache entry holds changes meaning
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


@dataclass
class ModelCache:
    """Category models trained once and read back from ``folder`` later (default
    ``cache_root() / "models"``); pass :meth:`train` as :func:`prepare`'s ``trainer``.

    ``hits``: category -> whether its model came from the cache, in training order;
    ``progress``: a line per category and training's progress bars on stderr.
    """

    folder: Path | None = None
    progress: bool = False
    hits: dict[str, bool] = field(default_factory=dict)

    def train(self, objects: Sequence[PartObject], rng: np.random.Generator,
              **options: Any) -> CategoryModel:
        """The model :func:`train_category` would make, from the cache when it holds it."""
        category = objects[0].category
        key = _model_key(objects, rng, options)
        entry = (self.folder or cache_root() / "models") / f"{category}-{key[:24]}"
        model = _read_entry(entry, key, rng)
        self.hits[category] = model is not None
        _say(self.progress, f"training {category} models (cached: no) ..." if model is None
             else f"{category} models (cached: yes): {entry}")
        if model is None:
            model = train_category(objects, rng, progress=self.progress, **options)
            _write_entry(entry, key, model, rng)
        return model


def _model_key(objects: Sequence[PartObject], rng: np.random.Generator,
               options: Mapping[str, Any]) -> str:
    digest = hashlib.sha256(json.dumps(
        {"cache_version": CACHE_VERSION, "partwarp": __version__,
         "category": objects[0].category, "rng": rng.bit_generator.state,
         "options": dict(options)}, sort_keys=True, default=repr).encode())
    for obj in objects:
        for name, part in obj.parts.items():
            digest.update(name.encode())
            digest.update(np.ascontiguousarray(part.mesh.vertices, np.float64).tobytes())
            digest.update(np.ascontiguousarray(part.mesh.faces, np.int64).tobytes())
    return digest.hexdigest()


def _read_entry(entry: Path, key: str, rng: np.random.Generator) -> CategoryModel | None:
    """The cached model (and ``rng`` moved to its state after training), or None."""
    try:
        stored = json.loads((entry / "cache.json").read_text())
        if stored["key"] != key:
            return None
        model = CategoryModel.load(entry)
    except (OSError, ValueError, KeyError):  # absent or damaged: train again
        return None
    rng.bit_generator.state = stored["rng_after"]
    return model


def _write_entry(entry: Path, key: str, model: CategoryModel, rng: np.random.Generator) -> None:
    """Write the entry into a temporary folder, then move it in place (a parallel run never
    reads half an entry)."""
    tmp = None
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=entry.parent, prefix=f".{entry.name}."))
        model.save(tmp, overwrite=True)
        (tmp / "cache.json").write_text(json.dumps(
            {"key": key, "partwarp": __version__, "rng_after": rng.bit_generator.state}) + "\n")
        if entry.exists():
            shutil.rmtree(entry)
        tmp.rename(entry)
    except OSError as exc:  # a cache that cannot be written costs time, not the run
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        warnings.warn(f"could not cache the {model.category} models in {entry} ({exc})",
                      stacklevel=3)


def check_output(out: Path, force: bool) -> None:
    """Refuse an output folder that holds anything but a previous demo report, or a previous
    report without ``force``."""
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{out} is a file, not a folder; choose another --out")
    if not out.is_dir():
        return
    foreign = sorted(p.name for p in out.iterdir() if p.name not in DEMO_FILES)
    report = out / REPORT
    if report.is_file() and REPORT_MARKER not in report.read_text(errors="replace")[:2000]:
        foreign.append(REPORT)
    if foreign:
        raise FileExistsError(f"{out} holds files that are not a partwarp demo report "
                              f"({', '.join(foreign)}); choose another --out")
    if any((out / f).exists() for f in DEMO_FILES) and not force:
        raise FileExistsError(f"{out} already holds a demo report; use --force to overwrite it")


def run_demo(task: str = "mug-on-rack", n: int = 5, out: str | Path = "partwarp-demo",
             seed: int = 0, force: bool = False, progress: bool = True, n_train: int = 5,
             cache_dir: str | Path | None = None, command: str | None = None,
             **train_options: Any) -> DemoResult:
    """Run the demo (module docstring) and write its report into ``out``.

    ``n``: test trials; ``n_train`` / ``train_options``: training objects per category and
    options for :func:`partwarp.category.train_category` (smaller models for quick runs);
    ``cache_dir``: where models are cached (default ``cache_root() / "models"``);
    ``command``: the command line, for the report. Arguments are checked before any work.
    """
    get_task(task)
    if n < 1:
        raise ValueError(f"--n must be at least 1, got {n}")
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

    config = BenchConfig(task, METHODS, n, seed, "wide", n_train=n_train)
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
