"""The benchmark runner: every trial not yet in the results file, on a backend, results written
as they finish. Trials already in the file are skipped, so an interrupted run resumes, on
either backend; a file written with another configuration is refused
(:func:`partwarp.bench.results.read_results`).

A backend only runs trials: :class:`ProcessBackend` in this process or a pool of processes,
:class:`partwarp.bench.distributed.RayBackend` as Ray tasks. What to run, the results file and
the progress bar are :func:`run_benchmark`'s, the same for both.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import sys
from collections.abc import Generator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from threadpoolctl import threadpool_limits

from partwarp.bench.config import TrialResult
from partwarp.bench.lessons import Bench, ignore_interrupts
from partwarp.bench.results import open_results, read_results
from partwarp.bench.trial import run_trial
from partwarp.sim.world import World

Job = tuple[int, tuple[str, ...]]
"""A trial to run: its index and the rows (methods, oracle) the results file lacks of it."""

WORKER_DIED = ("a worker died before its trial finished ({}); the results file keeps every "
               "finished trial: run the same command to resume")

# a worker's state: its PyBullet client and its BLAS limit, made at its first trial; the pool's
# workers also keep the bench they were started with
_WORKER: dict[str, Any] = {}


class Backend(Protocol):
    """Where trials run: :meth:`map` yields each job's results as its trial finishes, in any
    order."""

    def map(self, bench: Bench, jobs: Sequence[Job]) -> Generator[list[TrialResult]]: ...


def run_job(bench: Bench, job: Job) -> list[TrialResult]:
    """``job``'s results, in this worker process's world (made at its first trial; one BLAS
    thread: one core per worker, and the same arithmetic in any process)."""
    if "world" not in _WORKER:
        _WORKER["limits"], _WORKER["world"] = threadpool_limits(1), World()
    return run_trial(bench, job[0], _WORKER["world"], job[1])


@dataclass(frozen=True)
class ProcessBackend:
    """Trials in this process (``workers`` = 1) or in a pool of ``workers`` processes (fork
    where available, else spawn), each with its own copy of the bench."""

    workers: int = 1

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ValueError(f"workers must be at least 1, got {self.workers}")

    def map(self, bench: Bench, jobs: Sequence[Job]) -> Generator[list[TrialResult]]:
        if self.workers == 1:
            with threadpool_limits(1), World() as world:
                for index, rows in jobs:
                    yield run_trial(bench, index, world, rows)
            return
        method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        pool = ProcessPoolExecutor(self.workers, mp.get_context(method),
                                   initializer=_init_pool_worker, initargs=(bench,))
        futures = [pool.submit(_pool_job, job) for job in jobs]
        finished = False
        try:
            for future in as_completed(futures):
                yield future.result()
            finished = True
        except BrokenProcessPool as exc:  # a worker killed: the trials in flight are lost
            raise RuntimeError(WORKER_DIED.format(exc)) from exc
        finally:
            if not finished:  # stopped early (Ctrl-C, an error): no trial goes on running
                # Python 3.14 has pool.terminate_workers(); before it, the pool's processes
                for process in (getattr(pool, "_processes", None) or {}).values():
                    process.terminate()
            pool.shutdown(wait=finished, cancel_futures=True)


def _init_pool_worker(bench: Bench) -> None:
    ignore_interrupts()
    _WORKER["bench"] = bench


def _pool_job(job: Job) -> list[TrialResult]:
    return run_job(_WORKER["bench"], job)


def run_benchmark(bench: Bench, out: str | Path | None = None, workers: int = 1,
                  progress: bool = True, backend: Backend | None = None) -> list[TrialResult]:
    """Run every trial of ``bench.config`` (those not yet in ``out``); all results, old and new.

    ``backend``: where the trials run (default ``ProcessBackend(workers)``); each trial's rows
    are written to ``out`` as it finishes, so a run that stops keeps every finished trial.
    """
    from tqdm import tqdm

    backend = backend or ProcessBackend(workers)
    done = read_results(out, bench.config) if out is not None and Path(out).exists() else []
    have = {(r.trial, r.method) for r in done}
    jobs = [(i, missing) for i in range(bench.config.trials)
            if (missing := tuple(m for m in bench.config.rows if (i, m) not in have))]
    results = list(done)
    sink = open_results(out, bench.config, append=bool(done)) if out is not None else None
    try:
        with tqdm(total=bench.config.trials, initial=bench.config.trials - len(jobs),
                  desc=f"{bench.config.task} ({', '.join(bench.config.rows)})",
                  disable=not progress, file=sys.stderr) as bar, \
                closing(backend.map(bench, jobs)) as finished:
            for trial in finished:
                results.extend(trial)
                if sink is not None:  # one write per trial: a trial is in the file or not
                    sink.write("".join(json.dumps(r.to_dict()) + "\n" for r in trial))
                    sink.flush()
                bar.update()
    finally:
        if sink is not None:
            sink.close()
    return sorted(results, key=lambda r: (r.trial, bench.config.rows.index(r.method)))
