"""Ray backend claims: Ray tasks give the process pool's rows, row for row, into the same
results file (a run resumes across backends); a Ray worker killed mid-run costs only a retry of
its trial; a sweep runs on Ray as on the pool; an unreachable cluster is refused before any
work; its workers are not niced below the process pool's. One local Ray instance (2 CPUs, started
as the backend starts one) serves the module; the tests skip without Ray."""

from __future__ import annotations

import json
import os
import signal
import time
from collections import Counter
from pathlib import Path

import pytest
from test_sweep import TWO_CELLS, check_two_cell_sweep, sweep, use_small_models

from partwarp.bench import BenchConfig, prepare, read_results, run_benchmark
from partwarp.bench.distributed import RayBackend
from partwarp.bench.runner import ProcessBackend

ray = pytest.importorskip("ray")
pytest.importorskip("pybullet")
pytestmark = pytest.mark.xdist_group("ray")  # one xdist worker, one Ray instance
SMALL_MODELS = {"n_points": 1000, "cpd_points": 200}


@pytest.fixture(scope="module", autouse=True)
def ray_session():
    with RayBackend(workers=2):
        yield


def test_the_local_instances_workers_run_at_the_drivers_priority():
    # Ray's default niceness (15) starves its workers beside any other load
    assert ray.get(ray.remote(lambda: os.nice(0)).remote()) == os.nice(0)


@pytest.fixture(scope="module")
def bench(trainer):
    config = BenchConfig("bowl-on-mug", methods=("psw",), trials=3, seed=0, test_dist="train")
    return prepare(config, trainer=trainer, **SMALL_MODELS)


@pytest.fixture(scope="module")
def pooled(bench, tmp_path_factory):
    """The bench's trials in a process pool of two, into a results file: (file, results)."""
    out = tmp_path_factory.mktemp("pool") / "trials.jsonl"
    return out, run_benchmark(bench, out, progress=False, backend=ProcessBackend(2))


def rows_of(path: Path) -> list[dict]:
    """A results file's lines (config first), timings aside, trials in order."""
    config, *rows = (json.loads(line) for line in path.read_text().splitlines())
    return [config, *sorted((r | {"timings": None} for r in rows),
                            key=lambda r: (r["trial"], r["method"]))]


def test_ray_tasks_write_the_process_pools_rows_row_for_row(bench, pooled, tmp_path):
    out = tmp_path / "trials.jsonl"
    with RayBackend() as backend:  # the module's session, used as it is
        results = run_benchmark(bench, out, progress=False, backend=backend)
    assert ray.is_initialized()
    assert rows_of(out) == rows_of(pooled[0])
    assert [r.to_dict() | {"timings": None} for r in results] == [
        r.to_dict() | {"timings": None} for r in pooled[1]]


def test_a_run_started_in_the_pool_is_resumed_by_ray(bench, pooled, tmp_path):
    out = tmp_path / "trials.jsonl"
    out.write_text("\n".join(pooled[0].read_text().splitlines()[:3]) + "\n")  # 2 rows kept
    with RayBackend() as backend:
        run_benchmark(bench, out, progress=False, backend=backend)
    assert Counter((r.trial, r.method) for r in read_results(out, bench.config)) == Counter(
        {(t, m): 1 for t in range(bench.config.trials) for m in bench.config.rows})
    assert rows_of(out) == rows_of(pooled[0])


class KillingRay(RayBackend):
    """Kills (SIGKILL) a Ray worker in the middle of a trial once the first trial is in."""

    def map(self, bench, jobs):
        for i, trial in enumerate(super().map(bench, jobs)):
            if i == 0:
                os.kill(_busy_worker(), signal.SIGKILL)
            yield trial


def _busy_worker() -> int:
    """A Ray worker running a trial (Ray titles its process after the task it runs)."""
    for _ in range(200):
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                title = Path(f"/proc/{pid}/cmdline").read_bytes()
            except OSError:
                continue
            if title.startswith(b"ray::_ray_job"):
                return int(pid)
        time.sleep(0.01)
    raise AssertionError("no Ray worker was running a trial")


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds Ray's workers in /proc")
def test_a_killed_ray_worker_costs_a_retry_of_its_trial_and_every_trial_is_there_once(
        bench, pooled, tmp_path):
    out = tmp_path / "trials.jsonl"
    with KillingRay() as backend:
        run_benchmark(bench, out, progress=False, backend=backend)
    assert rows_of(out) == rows_of(pooled[0])


def test_an_unreachable_cluster_is_refused_before_any_work(capsys, tmp_path, monkeypatch):
    from partwarp.cli import main

    monkeypatch.setattr("partwarp.bench.prepare", lambda *a, **k: pytest.fail("trained"))
    out = tmp_path / "trials.jsonl"
    assert main(["bench", "--task", "bowl-on-mug", "--backend", "ray", "--address",
                 "127.0.0.1:9", "--out", str(out)]) == 2
    assert "cannot reach Ray at 127.0.0.1:9" in capsys.readouterr().err
    assert main(["bench", "--task", "bowl-on-mug", "--backend", "ray", "--address",
                 "head-node"]) == 2
    assert "a Ray address is HOST:PORT" in capsys.readouterr().err
    assert not out.exists()


def test_a_sweep_runs_its_cells_as_ray_tasks(tmp_path, monkeypatch):
    use_small_models(monkeypatch)
    assert sweep(tmp_path, TWO_CELLS, "--backend", "ray") == 0
    check_two_cell_sweep(tmp_path / "out")
    assert ray.is_initialized()  # the module's session, used and left open
