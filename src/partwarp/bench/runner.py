"""The benchmark runner: every trial not yet in the results file, in one or more processes,
results written as they finish. Trials already in the file are skipped, so an interrupted
run resumes; a file written with another configuration is refused
(:func:`partwarp.bench.results.read_results`).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from partwarp.bench.config import TrialResult
from partwarp.bench.lessons import Bench, ignore_interrupts
from partwarp.bench.results import open_results, read_results
from partwarp.bench.trial import run_trial
from partwarp.sim.world import World

# worker state: each process keeps its own bench copy and its own PyBullet client
_WORKER: dict[str, Any] = {}


def _init_worker(bench: Bench) -> None:
    from threadpoolctl import threadpool_limits

    _WORKER["limits"] = threadpool_limits(1)  # one core per worker, as many workers as cores
    _WORKER["bench"], _WORKER["world"] = bench, World()


def _init_pool_worker(bench: Bench) -> None:
    ignore_interrupts()
    _init_worker(bench)


def _work(job: tuple[int, tuple[str, ...]]) -> list[TrialResult]:
    index, rows = job
    return run_trial(_WORKER["bench"], index, _WORKER["world"], rows)


def run_benchmark(bench: Bench, out: str | Path | None = None, workers: int = 1,
                  progress: bool = True) -> list[TrialResult]:
    """Run every trial of ``bench.config`` (those not yet in ``out``); all results, old and new.

    ``workers`` > 1 runs trials in that many processes (fork where available, else spawn).
    """
    from tqdm import tqdm

    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    done = read_results(out, bench.config) if out is not None and Path(out).exists() else []
    have = {(r.trial, r.method) for r in done}
    jobs = [(i, missing) for i in range(bench.config.trials)
            if (missing := tuple(m for m in bench.config.rows if (i, m) not in have))]
    results = list(done)
    sink = open_results(out, bench.config, append=bool(done)) if out is not None else None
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
    with mp.get_context(method).Pool(workers, _init_pool_worker, (bench,)) as pool:
        yield from pool.imap_unordered(_work, jobs)
