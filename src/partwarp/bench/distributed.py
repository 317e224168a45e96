"""Trials as Ray tasks, on a local Ray instance or on a cluster (docs/distributed.md).

The prepared bench goes into Ray's object store once per run; each trial is one task that gets
a reference to it, and each worker process reads it from the store at its first trial of the
run and keeps it, with its PyBullet world, for the next. Ray retries a task whose worker died
(up to :data:`RETRIES` times), so a killed worker costs a rerun of its trial, not the run.
Ray is optional (``pip install 'partwarp[ray]'``): this module imports it only when used.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Generator, Sequence
from functools import cache
from types import ModuleType, TracebackType
from typing import Any

from partwarp.bench.config import TrialResult
from partwarp.bench.lessons import Bench
from partwarp.bench.runner import WORKER_DIED, Job, run_job

INSTALL = "pip install 'partwarp[ray]'"
RETRIES = 3  # of a trial whose worker died
CONNECT_TIMEOUT_S = 5.0
WORKER_NICENESS = 0  # Ray's default, 15, starves its workers beside any other load: with
# other jobs on a 2-core machine a 60-trial run took up to 4 times the pool's time

# a Ray worker's bench: the object store's id of the bench it holds, and the bench
_HELD: dict[str, Any] = {}


def import_ray() -> ModuleType:
    """Ray, or RuntimeError saying how to install it."""
    try:
        import ray
    except ImportError:
        raise RuntimeError(f"the Ray backend needs Ray, which is not installed: {INSTALL}"
                           ) from None
    return ray


class RayBackend:
    """Trials as Ray tasks. As a context manager it connects: to the cluster at ``address``
    (``HOST:PORT`` of its head, ``ray://HOST:PORT`` for Ray Client, or ``auto`` for the one
    ``ray start`` made on this machine), or without one to a new local instance of ``workers``
    CPUs, which it stops on exit. A Ray session that is already open is used as it is."""

    def __init__(self, address: str | None = None, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.address, self.workers = address, workers
        self._started = False

    def __enter__(self) -> RayBackend:
        ray = import_ray()
        if ray.is_initialized():
            return self
        if self.address not in (None, "auto"):
            check_reachable(self.address)
        try:
            local: dict[str, Any] = {} if self.address else {
                "num_cpus": self.workers, "_system_config": {"worker_niceness": WORKER_NICENESS}}
            ray.init(address=self.address, include_dashboard=False, log_to_driver=False,
                     logging_level=logging.WARNING, **local)
        except ConnectionError as exc:
            raise RuntimeError(f"cannot connect to Ray at {self.address}: {exc}") from None
        self._started = True
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if self._started:
            import_ray().shutdown()
            self._started = False

    def map(self, bench: Bench, jobs: Sequence[Job]) -> Generator[list[TrialResult]]:
        ray = import_ray()
        if not ray.is_initialized():
            raise RuntimeError("RayBackend.map outside its `with` block: not connected to Ray")
        held = ray.put(bench)
        # the reference inside a list: Ray passes it as it is, and the worker reads the bench
        # once, not at every trial
        pending = [_remote(ray).remote([held], job) for job in jobs]
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])
        except ray.exceptions.RayTaskError as exc:  # not a method's error: those are rows
            raise RuntimeError(f"a trial raised on a Ray worker: {exc.cause!r}") from exc
        except ray.exceptions.RayError as exc:  # its retries spent
            raise RuntimeError(WORKER_DIED.format(str(exc).splitlines()[0])) from exc
        finally:  # stopped early: the trials not yet done are not run
            for ref in pending:
                ray.cancel(ref, force=True)


def check_reachable(address: str) -> None:
    """ValueError for an address that is not ``[ray://]HOST:PORT``, RuntimeError when nothing
    answers there (before any work, and faster than Ray's own retries)."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not (sep and host and port.isdigit()):
        raise ValueError(f"a Ray address is HOST:PORT, ray://HOST:PORT or auto, got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise RuntimeError(f"cannot reach Ray at {address}: {exc}") from None


@cache
def _remote(ray: ModuleType) -> Any:
    return ray.remote(num_cpus=1, max_retries=RETRIES)(_ray_job)


def _ray_job(held: list[Any], job: Job) -> list[TrialResult]:
    """In a Ray worker: ``job`` on the bench ``held[0]`` refers to."""
    key = held[0].hex()
    if _HELD.get("key") != key:
        import ray

        _HELD.update(key=key, bench=ray.get(held[0]))
    return run_job(_HELD["bench"], job)
