"""One benchmark trial: the same scene and the same clouds for every method.

:func:`run_trial_details` draws trial ``i``'s test objects and poses from
``default_rng([seed, i])``, observes the scene once with the simulated cameras and gives the
same clouds to every method, each with the skill of the trial's demonstration
(:meth:`partwarp.bench.lessons.Bench.lesson`; each method's fit rng is
``[seed, i, stream_key(method)]``), so a trial depends only on the seed, its index and its
demonstration; it keeps everything the trial made (scene, clouds, transfers, outcomes),
:func:`run_trial` only the :class:`TrialResult` per row. The oracle row is the expert's
placement on the test objects (:func:`partwarp.bench.oracle.oracle_placement`).
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from partwarp.bench.config import ORACLE, TrialResult, stream_key
from partwarp.bench.lessons import Bench
from partwarp.bench.observe import observe_scene
from partwarp.bench.oracle import oracle_placement
from partwarp.bench.success import Outcome, check_placement
from partwarp.objects import get_family
from partwarp.objects.base import PartObject
from partwarp.observation import Observation
from partwarp.sim.world import World
from partwarp.skill import Transfer, transfer
from partwarp.tasks import Scene, sample_scene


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
    """Everything one trial made: its scene, what every method saw of the child and the parent
    at their start poses, and row name -> :class:`RowDetails`."""

    index: int
    scene: Scene
    child_seen: Observation
    parent_seen: Observation
    rows: dict[str, RowDetails]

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
    child_seen, parent_seen = observe_scene(world, scene, config, rng)
    observe_s = time.perf_counter() - start
    lesson = bench.lesson(index)
    framed = task.has_frames(child, parent)
    details = {}
    for row in rows:
        timings: dict[str, float] = {"observe_s": observe_s}
        moved = placement = outcome = None
        try:
            start = time.perf_counter()
            if row == ORACLE:
                if not framed:
                    raise ValueError("the test objects lack the task frames the expert needs")
                placement = oracle_placement(world, task, scene)
            else:
                moved = transfer(lesson.skills[row], child_seen, parent_seen,
                                 rng=np.random.default_rng([config.seed, index, stream_key(row)]))
                placement = moved.placement
            timings["transfer_s"] = time.perf_counter() - start
            start = time.perf_counter()
            outcome = check_placement(world, task, scene, placement)
            timings["check_s"] = time.perf_counter() - start
        except Exception as exc:  # a failed transfer is a failed trial, recorded, not a crash
            result = TrialResult(trial=index, method=row, success=False, failure="error",
                                 error=_describe(exc), timings=timings, child=dict(child.params),
                                 parent=dict(parent.params), demo=lesson.index)
        else:
            result = TrialResult(
                trial=index, method=row, success=outcome.success, failure=outcome.failure,
                error=None, timings=timings, child=dict(child.params),
                parent=dict(parent.params), penetration_m=outcome.penetration_m,
                normal_force_n=outcome.normal_force_n,
                confidence=None if moved is None else moved.confidence,
                paper_failure=outcome.paper_failure,
                settled_m=None if moved is None else moved.settled_m, demo=lesson.index,
                offset_m=task.offset(child, placement @ scene.child_pose, parent,
                                     scene.parent_pose) if framed else None)
        details[row] = RowDetails(result, placement, moved, outcome)
    return TrialDetails(index, scene, child_seen, parent_seen, details)


def _describe(exc: Exception) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})"
