"""The benchmark runner: identical trials for every method, results written as they finish.

:func:`prepare` trains the category models on ``n_train`` objects per category, makes the one
expert demonstration (on the first training pair; checked in the simulator) and learns one skill
per method. :func:`run_trial_details` draws trial ``i``'s test objects and poses from
``default_rng([seed, i])``, observes the scene once with the simulated cameras and gives the
same clouds to every method (each method's fit rng is ``[seed, i, crc32(method)]``), so a trial
depends only on the seed and its index; it keeps everything the trial made (scene, clouds,
transfers, outcomes), :func:`run_trial` only the :class:`TrialResult` per row. The oracle row is
the expert's placement on the test objects (:func:`partwarp.bench.expert.oracle_placement`).

Results file (JSON lines): a first line ``{"config": {...}}``, then one :class:`TrialResult`
per (trial, method) as trials finish, in any order. :func:`run_benchmark` skips the
(trial, method) pairs the file already holds, so an interrupted run resumes; it refuses a file
written with another configuration.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import sys
import time
import traceback
import zlib
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from partwarp.bench.expert import expert_demonstration, oracle_placement
from partwarp.bench.success import Outcome, check_placement
from partwarp.bench.tasks import PoseMode, Scene, Task, get_task, sample_scene
from partwarp.category import CategoryModel, train_category
from partwarp.objects import get_family
from partwarp.objects.base import PartObject
from partwarp.sim.cameras import DEFAULT_RESOLUTION, observe, rndf_cameras
from partwarp.sim.world import World
from partwarp.skill import (
    METHODS,
    Demonstration,
    Observation,
    Skill,
    Transfer,
    learn_skill,
    transfer,
)

ORACLE = "oracle"


@dataclass(frozen=True)
class BenchConfig:
    """What a benchmark run is; every field goes into the results file's first line.

    ``test_dist`` / ``train_dist``: the built-in distributions test and training objects come
    from (ignored for a category whose objects are given; ``objects`` then names their source);
    ``resolution``: camera image (width, height); ``depth_noise_m`` / ``drop``: see
    :func:`partwarp.sim.cameras.observe`; ``viewpoints``: the methods get the cameras'
    positions with the clouds (the fits' free-space term, ``FitOptions.viewpoints``), as a
    robot knows its cameras' extrinsics.
    """

    task: str
    methods: tuple[str, ...] = ("psw", "iw")
    trials: int = 300
    seed: int = 0
    test_dist: str = "wide"
    train_dist: str = "train"
    pose_mode: PoseMode = "upright"
    n_train: int = 5
    resolution: tuple[int, int] = DEFAULT_RESOLUTION
    depth_noise_m: float = 0.0
    drop: float = 0.0
    viewpoints: bool = True
    oracle: bool = True
    objects: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        get_task(self.task)
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods:
            raise ValueError(f"unknown method(s) {unknown or '(none given)'}; choose from "
                             f"{sorted(METHODS)}")
        if self.trials < 1 or self.n_train < 2:
            raise ValueError(f"need trials >= 1 and n_train >= 2, got {self.trials}, "
                             f"{self.n_train}")

    @property
    def rows(self) -> tuple[str, ...]:
        """The methods' names, then the oracle's if it is run."""
        return (*self.methods, ORACLE) if self.oracle else self.methods

    def to_dict(self) -> dict[str, Any]:
        record = asdict(self)
        record.update(methods=list(self.methods), resolution=list(self.resolution),
                      objects=dict(self.objects))
        return record


@dataclass(frozen=True)
class TrialResult:
    """One method on one trial. ``failure``: the success check's (None on success), or
    ``"error"`` with the exception in ``error``; ``timings`` in seconds (``transfer_s`` is the
    method's whole transfer); ``child`` / ``parent``: the test objects' parameters."""

    trial: int
    method: str
    success: bool
    failure: str | None
    error: str | None
    timings: Mapping[str, float]
    child: Mapping[str, Any]
    parent: Mapping[str, Any]
    penetration_m: float | None = None
    normal_force_n: float | None = None
    confidence: float | None = None
    paper_failure: str | None = None
    settled_m: float | None = None

    @property
    def paper_success(self) -> bool:
        """Success with clipping judged by the contact force alone, as the paper does
        (:mod:`partwarp.bench.success`)."""
        return self.error is None and self.paper_failure is None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, eq=False)
class Bench:
    """Everything a worker needs: the config, test objects given by the user (category ->
    objects; built-in families are sampled instead) and one skill per method; also the
    demonstration the skills were learned from and its scene (for reports)."""

    config: BenchConfig
    task: Task
    skills: Mapping[str, Skill]
    test_objects: Mapping[str, Sequence[PartObject]] = field(default_factory=dict)
    demo: Demonstration | None = None
    demo_scene: Scene | None = None


Trainer = Callable[..., CategoryModel]
"""Makes a category model: ``trainer(objects, rng, **train_options)``, like
:func:`partwarp.category.train_category`."""


def prepare(config: BenchConfig, train_objects: Mapping[str, Sequence[PartObject]] | None = None,
            test_objects: Mapping[str, Sequence[PartObject]] | None = None,
            world: World | None = None, trainer: Trainer = train_category,
            **train_options: Any) -> Bench:
    """Train models, make and check the demonstration, learn a skill per method.

    ``train_objects``: category -> objects replacing the built-in ``train_dist`` sample (the
    first ``n_train`` are used); ``trainer`` makes each category model, child first, from the
    run's rng (which the demonstration then goes on drawing from), with ``train_options``
    (default :func:`partwarp.category.train_category`; :class:`partwarp.demo.ModelCache`
    reads them from disk instead). Raises RuntimeError if the expert's demonstration fails the
    success check.
    """
    task = get_task(config.task)
    rng = np.random.default_rng(config.seed)
    given = dict(train_objects or {})
    objects = {c: list(given[c][:config.n_train]) if c in given
               else get_family(c).sample_many(config.train_dist, config.n_train, config.seed)
               for c in (task.child, task.parent)}
    models = {c: trainer(objs, rng, **train_options) for c, objs in objects.items()}
    child, parent = _demo_objects(task, objects, config)
    own_world = world is None
    world = World() if own_world else world
    try:
        scene = sample_scene(child, parent, rng)
        demo = expert_demonstration(world, task, scene, *_observe(world, scene, config, rng))
        outcome = check_placement(world, task, scene, demo.transform)
    finally:
        if own_world:
            world.close()
    if not outcome.success:
        raise RuntimeError(f"the expert's demonstration fails the success check "
                           f"({outcome.failure}); pick other training objects")
    skills = {m: learn_skill(demo, models[task.child], models[task.parent], method=m,
                             rng=np.random.default_rng([config.seed, _key(m)]),
                             mode=config.pose_mode) for m in config.methods}
    return Bench(config, task, skills, dict(test_objects or {}), demo, scene)


def _demo_objects(task: Task, objects: Mapping[str, Sequence[PartObject]],
                  config: BenchConfig) -> tuple[PartObject, PartObject]:
    """The first training pair, or built-in ``train_dist`` objects if it lacks task frames."""
    child, parent = objects[task.child][0], objects[task.parent][0]
    if task.has_frames(child, parent):
        return child, parent
    rng = np.random.default_rng(config.seed)
    return (get_family(task.child).sample(config.train_dist, rng),
            get_family(task.parent).sample(config.train_dist, rng))


def _key(name: str) -> int:
    """A stable integer per method name (Python's hash() changes between processes)."""
    return zlib.crc32(name.encode())


def _draw(bench: Bench, category: str, rng: np.random.Generator) -> PartObject:
    given = bench.test_objects.get(category)
    if given:
        return given[int(rng.integers(len(given)))]
    return get_family(category).sample(bench.config.test_dist, rng)


def _draw_pair(bench: Bench, rng: np.random.Generator, tries: int = 100
               ) -> tuple[PartObject, PartObject]:
    """Test child and parent; built-in pairs the task cannot be done with are redrawn (a handle
    hole narrower than the peg measures nothing about transfer). Users' objects are taken as
    given."""
    task = bench.task
    for _ in range(tries):
        child, parent = _draw(bench, task.child, rng), _draw(bench, task.parent, rng)
        if bench.test_objects or task.solvable(child, parent):
            return child, parent
    raise RuntimeError(f"no solvable {task.name} pair in {tries} draws")


@dataclass(frozen=True, eq=False)
class RowDetails:
    """One row of a trial in full: its result; the placement (4, 4; child start -> placed;
    None if the row raised before it had one); the method's transfer (None for the oracle or
    when it raised); the success check's outcome (None when the row raised)."""

    result: TrialResult
    placement: np.ndarray | None = None
    transfer: Transfer | None = None
    outcome: Outcome | None = None


@dataclass(frozen=True, eq=False)
class TrialDetails:
    """Everything one trial made: its scene, the observed clouds every method got (part ->
    (n, 3) world points, at the start poses) and row name -> :class:`RowDetails`."""

    index: int
    scene: Scene
    child_clouds: Mapping[str, np.ndarray]
    parent_clouds: Mapping[str, np.ndarray]
    rows: Mapping[str, RowDetails]

    @property
    def results(self) -> list[TrialResult]:
        """The rows' results, in row order."""
        return [row.result for row in self.rows.values()]


def run_trial(bench: Bench, index: int, world: World,
              rows: Sequence[str] | None = None) -> list[TrialResult]:
    """Trial ``index``: one result per row (method or oracle) in ``rows`` (default all)."""
    return run_trial_details(bench, index, world, rows).results


def run_trial_details(bench: Bench, index: int, world: World,
                      rows: Sequence[str] | None = None) -> TrialDetails:
    """Trial ``index`` with everything it made, rows (methods or oracle) in ``rows`` (default
    all); the results are those of :func:`run_trial`."""
    config, task = bench.config, bench.task
    rows = config.rows if rows is None else rows
    rng = np.random.default_rng([config.seed, index])
    child, parent = _draw_pair(bench, rng)
    scene = sample_scene(child, parent, rng, config.pose_mode)
    start = time.perf_counter()
    child_clouds, parent_clouds, views = _observe(world, scene, config, rng)
    observe_s = time.perf_counter() - start
    details = {}
    for row in rows:
        timings: dict[str, float] = {"observe_s": observe_s}
        moved = placement = outcome = None
        try:
            start = time.perf_counter()
            if row == ORACLE:
                if not task.has_frames(child, parent):
                    raise ValueError("the test objects lack the task frames the expert needs")
                placement = oracle_placement(world, task, scene)
            else:
                moved = transfer(bench.skills[row], Observation(child_clouds, views),
                                 Observation(parent_clouds, views),
                                 np.random.default_rng([config.seed, index, _key(row)]))
                placement = moved.placement
            timings["transfer_s"] = time.perf_counter() - start
            start = time.perf_counter()
            outcome = check_placement(world, task, scene, placement)
            timings["check_s"] = time.perf_counter() - start
        except Exception as exc:  # a failed transfer is a failed trial, recorded, not a crash
            result = TrialResult(index, row, False, "error", _describe(exc), timings,
                                 dict(child.params), dict(parent.params))
        else:
            result = TrialResult(index, row, outcome.success, outcome.failure, None, timings,
                                 dict(child.params), dict(parent.params), outcome.penetration_m,
                                 outcome.normal_force_n,
                                 None if moved is None else moved.confidence,
                                 outcome.paper_failure,
                                 None if moved is None else moved.settled_m)
        details[row] = RowDetails(result, placement, moved, outcome)
    return TrialDetails(index, scene, child_clouds, parent_clouds, details)


def _observe(world: World, scene: Scene, config: BenchConfig, rng: np.random.Generator
             ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray],
                        tuple[tuple[float, float, float], ...]]:
    """The scene's child and parent clouds as the four cameras see them at their start poses,
    and the cameras' positions if the methods are to know them (``config.viewpoints``)."""
    world.reset()
    bodies = [world.spawn(scene.child, scene.child_pose, fixed=True),
              world.spawn(scene.parent, scene.parent_pose, fixed=True)]
    cameras = rndf_cameras(config.resolution)
    child_clouds, parent_clouds = observe(world, cameras, bodies, rng, config.depth_noise_m,
                                          config.drop)
    views = tuple(tuple(c.position.tolist()) for c in cameras) if config.viewpoints else ()
    return child_clouds, parent_clouds, views


def _describe(exc: Exception) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})"


# worker state: each process keeps its own bench copy and its own PyBullet client
_WORKER: dict[str, Any] = {}


def _init_worker(bench: Bench) -> None:
    from threadpoolctl import threadpool_limits

    _WORKER["limits"] = threadpool_limits(1)  # one core per worker, as many workers as cores
    _WORKER["bench"], _WORKER["world"] = bench, World()


def _work(job: tuple[int, tuple[str, ...]]) -> list[TrialResult]:
    index, rows = job
    return run_trial(_WORKER["bench"], index, _WORKER["world"], rows)


def run_benchmark(bench: Bench, out: str | Path | None = None, workers: int = 1,
                  progress: bool = True) -> list[TrialResult]:
    """Run every trial of ``bench.config`` (those not yet in ``out``); all results, old and new.

    ``workers`` > 1 runs trials in that many processes (fork where available, else spawn).
    """
    from tqdm import tqdm

    done = read_results(out, bench.config) if out is not None and Path(out).exists() else []
    have = {(r.trial, r.method) for r in done}
    jobs = [(i, missing) for i in range(bench.config.trials)
            if (missing := tuple(m for m in bench.config.rows if (i, m) not in have))]
    results = list(done)
    sink = _open_results(out, bench.config, append=bool(done)) if out is not None else None
    try:
        with tqdm(total=bench.config.trials, initial=bench.config.trials - len(jobs),
                  desc=f"{bench.config.task} ({', '.join(bench.config.rows)})",
                  disable=not progress, file=sys.stderr) as bar:
            for trial in _map(bench, jobs, workers):
                results.extend(trial)
                if sink is not None:
                    sink.writelines(json.dumps(r.to_dict()) + "\n" for r in trial)
                    sink.flush()
                bar.update()
    finally:
        if sink is not None:
            sink.close()
    return sorted(results, key=lambda r: (r.trial, bench.config.rows.index(r.method)))


def _map(bench: Bench, jobs: list[tuple[int, tuple[str, ...]]],
         workers: int) -> Iterator[list[TrialResult]]:
    if workers <= 1:
        _init_worker(bench)
        try:
            yield from map(_work, jobs)
        finally:
            _WORKER.pop("world").close()
            _WORKER.pop("limits").restore_original_limits()
        return
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    with mp.get_context(method).Pool(workers, _init_worker, (bench,)) as pool:
        yield from pool.imap_unordered(_work, jobs)


def _open_results(out: str | Path, config: BenchConfig, append: bool):
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    sink = path.open("a" if append else "w")
    if not append:
        sink.write(json.dumps({"config": config.to_dict()}) + "\n")
    return sink


def read_results(path: str | Path, config: BenchConfig | None = None) -> list[TrialResult]:
    """The trial results of a results file; with ``config``, check it was written with it."""
    lines = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    if not lines or "config" not in lines[0]:
        raise ValueError(f"{path}: not a benchmark results file (no config line)")
    if config is not None and lines[0]["config"] != json.loads(json.dumps(config.to_dict())):
        raise ValueError(f"{path}: written by a run with another configuration; use another "
                         "--out file or the same options")
    return [TrialResult(**line) for line in lines[1:]]


@dataclass(frozen=True)
class MethodSummary:
    """Success statistics of one row: ``rate`` +- ``standard_error`` (binomial), median
    transfer time (s) over trials without error, failure reason -> count,
    ``rate_solvable``: the success rate on the trials where the oracle succeeded (None
    without an oracle row), which sets geometrically impossible object pairs aside, and
    ``paper_rate``: the success rate with clipping judged as the paper does (by the contact
    force alone, :mod:`partwarp.bench.success`)."""

    method: str
    trials: int
    successes: int
    rate: float
    standard_error: float
    median_transfer_s: float | None
    failures: Mapping[str, int]
    rate_solvable: float | None = None
    paper_rate: float | None = None


def summarize(results: Sequence[TrialResult], rows: Sequence[str]) -> list[MethodSummary]:
    """One :class:`MethodSummary` per row, in ``rows`` order."""
    solved = {r.trial for r in results if r.method == ORACLE and r.success}
    has_oracle = any(r.method == ORACLE for r in results)
    summaries = []
    for row in rows:
        mine = [r for r in results if r.method == row]
        n, k = len(mine), sum(r.success for r in mine)
        on_solved = [r.success for r in mine if r.trial in solved]
        rate = k / n if n else math.nan
        times = [r.timings["transfer_s"] for r in mine if "transfer_s" in r.timings]
        summaries.append(MethodSummary(
            row, n, k, rate, math.sqrt(rate * (1 - rate) / n) if n else math.nan,
            float(np.median(times)) if times else None,
            dict(Counter(r.failure for r in mine if r.failure).most_common()),
            float(np.mean(on_solved)) if has_oracle and on_solved else None,
            float(np.mean([r.paper_success for r in mine])) if n else None))
    return summaries


def summary_table(summaries: Sequence[MethodSummary]) -> str:
    """A Markdown table of the summaries."""
    lines = ["| method | trials | success | success where the oracle succeeds | "
             "success by the paper's check | median transfer (s) | failures |",
             "|---|---|---|---|---|---|---|"]
    for s in summaries:
        time_s = "-" if s.median_transfer_s is None else f"{s.median_transfer_s:.2f}"
        failures = ", ".join(f"{k} {v}" for k, v in s.failures.items()) or "-"
        solvable = "-" if s.rate_solvable is None else f"{s.rate_solvable:.3f}"
        paper = "-" if s.paper_rate is None else f"{s.paper_rate:.3f}"
        lines.append(f"| {s.method} | {s.trials} | {s.rate:.3f} +- {s.standard_error:.3f} | "
                     f"{solvable} | {paper} | {time_s} | {failures} |")
    return "\n".join(lines)
