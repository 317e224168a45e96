"""One benchmark trial: the same scene and the same clouds for every method.

:func:`run_trial_details` draws trial ``i``'s test objects and poses from
``default_rng([seed, i])``, observes the scene once with the simulated cameras and gives the
same clouds to every method, each with the skill of the trial's demonstration
(:meth:`partwarp.bench.lessons.Bench.lesson`; each method's fit rng is
``[seed, i, stream_key(method)]``), so a trial depends only on the seed, its index and its
demonstration; it keeps everything the trial made (scene, clouds, transfers, outcomes),
:func:`run_trial` only the :class:`TrialResult` per row. The oracle row is the expert's
placement on the test objects (:func:`partwarp.bench.oracle.oracle_placement`); on objects
without the task's frames it cannot exist and its row says ``unavailable``.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from partwarp.bench.checks import check
from partwarp.bench.config import ORACLE, UNAVAILABLE, TrialResult, stream_key
from partwarp.bench.lessons import Bench
from partwarp.bench.observe import Seen, observe_scene
from partwarp.bench.oracle import oracle_placement
from partwarp.bench.success import Outcome
from partwarp.objects import get_family
from partwarp.objects.base import PartObject
from partwarp.observation import Observation
from partwarp.sim.world import World
from partwarp.skill import Transfer, transfer
from partwarp.tasks import Scene, Task, sample_scene

DRAW_TRIES = 100


def _draw(test_objects: Mapping[str, Sequence[PartObject]], category: str, dist: str,
          rng: np.random.Generator) -> PartObject:
    given = test_objects.get(category)
    if given:
        return given[int(rng.integers(len(given)))]
    return get_family(category).sample(dist, rng)


def draw_pair(task: Task, test_objects: Mapping[str, Sequence[PartObject]], dist: str,
              rng: np.random.Generator, tries: int = DRAW_TRIES) -> tuple[PartObject, PartObject]:
    """A test child and parent, from ``test_objects`` (category -> objects) or else built-in
    ``dist``; pairs the task cannot be done with are redrawn (a handle hole narrower than the
    peg measures nothing about transfer), built-in or given. A pair without the task's frames
    cannot be judged and is taken as drawn. RuntimeError after ``tries`` unsolvable draws."""
    for _ in range(tries):
        child = _draw(test_objects, task.child, dist, rng)
        parent = _draw(test_objects, task.parent, dist, rng)
        if not task.has_frames(child, parent) or task.solvable(child, parent):
            return child, parent
    sources = ", ".join(f"{c} {'given' if c in test_objects else f'built-in {dist}'}"
                        for c in (task.child, task.parent))
    raise RuntimeError(f"no {task.name} pair of the test objects ({sources}) can be done: "
                       f"{task.solvable.__name__} is false for all {tries} pairs drawn; give "
                       "test objects that fit each other")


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
    at their start poses, row name -> :class:`RowDetails`, and with perception the seen
    points of the child and the parent by their true parts (:attr:`Seen.truth`)."""

    index: int
    scene: Scene
    child_seen: Observation
    parent_seen: Observation
    rows: dict[str, RowDetails]
    truth_seen: tuple[Observation, Observation] | None = None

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
    child, parent = draw_pair(task, bench.test_objects, config.test_dist, rng)
    scene = sample_scene(child, parent, rng, config.pose_mode)
    lesson = bench.lesson(index)
    start = time.perf_counter()
    frames_to = None if bench.frames_to is None else bench.frames_to / f"trial_{index:05d}"
    unseen: ValueError | None = None
    try:
        seen = observe_scene(world, scene, config, rng, lesson.models, frames_to)
    except ValueError as exc:  # perception found no object: the methods' rows fail with it
        unseen, seen = exc, Seen(Observation({}), Observation({}))
    child_seen, parent_seen = seen.child, seen.parent
    observe_s = time.perf_counter() - start
    labels = None if seen.score is None else dict(seen.score.accuracy)
    reprompt = None if seen.score is None else seen.score.needs_reprompt
    missing = task.missing(child, parent)
    details = {}
    for row in rows:
        timings: dict[str, float] = {"observe_s": observe_s}
        if seen.perceive_s is not None:
            timings["perceive_s"] = seen.perceive_s
        moved = placement = outcome = None
        try:
            start = time.perf_counter()
            if row == ORACLE:
                if missing:
                    raise _Unavailable(f"no expert placement: the test objects lack "
                                       f"{', '.join(missing)}")
                placement = oracle_placement(world, task, scene)
            elif unseen is not None:
                raise unseen
            else:
                moved = transfer(lesson.skills[row], child_seen, parent_seen,
                                 rng=np.random.default_rng([config.seed, index, stream_key(row)]))
                placement = moved.placement
            timings["transfer_s"] = time.perf_counter() - start
            start = time.perf_counter()
            outcome = check(world, task, scene, placement)
            timings["check_s"] = time.perf_counter() - start
        except Exception as exc:  # a failed transfer is a failed trial, recorded, not a crash
            result = TrialResult(trial=index, method=row, success=False,
                                 failure=UNAVAILABLE if isinstance(exc, _Unavailable) else "error",
                                 error=_describe(exc), timings=timings, child=dict(child.params),
                                 parent=dict(parent.params), demo=lesson.index, labels=labels,
                                 reprompt=reprompt)
        else:
            result = TrialResult(
                trial=index, method=row, success=outcome.success, failure=outcome.failure,
                error=None, timings=timings, child=dict(child.params),
                parent=dict(parent.params), penetration_m=outcome.penetration_m,
                normal_force_n=outcome.normal_force_n,
                confidence=None if moved is None else moved.confidence,
                paper_failure=outcome.paper_failure,
                settled_m=None if moved is None else moved.settled_m, demo=lesson.index,
                poured=outcome.poured, spilled=outcome.spilled, labels=labels, reprompt=reprompt,
                offset_m=task.offset(child, placement @ scene.child_pose, parent,
                                     scene.parent_pose) if not missing else None)
        details[row] = RowDetails(result, placement, moved, outcome)
    return TrialDetails(index, scene, child_seen, parent_seen, details, seen.truth)


class _Unavailable(Exception):
    """A row that cannot run on the trial's objects (the oracle without task frames)."""


def _describe(exc: Exception) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})"
