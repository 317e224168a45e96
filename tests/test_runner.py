"""Runner claims: a pool worker killed in the middle of a run (or the run's own process, in the
middle of a write) loses no finished trial, and the rerun ends with every trial exactly once;
`--backend ray` without Ray says how to install it."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
from collections import Counter

import pytest

from partwarp.bench import BenchConfig, prepare, read_results, run_benchmark
from partwarp.bench.runner import ProcessBackend

pytest.importorskip("pybullet")
SMALL_MODELS = {"n_points": 1000, "cpd_points": 200}


def without_timings(results):
    return sorted((r.to_dict() | {"timings": None} for r in results),
                  key=lambda row: (row["trial"], row["method"]))


@pytest.fixture(scope="module")
def bench(trainer):
    config = BenchConfig("bowl-on-mug", methods=("psw",), trials=4, seed=0, test_dist="train")
    return prepare(config, trainer=trainer, **SMALL_MODELS)


class KillingBackend(ProcessBackend):
    """A pool of two whose first worker is killed (SIGKILL) once the first trial is in."""

    def map(self, bench, jobs):
        for i, trial in enumerate(super().map(bench, jobs)):
            if i == 0:
                os.kill(mp.active_children()[0].pid, signal.SIGKILL)
            yield trial


def test_a_killed_worker_loses_no_finished_trial_and_the_rerun_completes_each_once(
        bench, tmp_path):
    out = tmp_path / "trials.jsonl"
    with pytest.raises(RuntimeError, match="a worker died .* run the same command to resume"):
        run_benchmark(bench, out, progress=False, backend=KillingBackend(2))
    kept = read_results(out, bench.config)
    assert 1 <= len({r.trial for r in kept}) < bench.config.trials
    with out.open("a") as sink:  # and a write torn by a killed driver: not read, written over
        sink.write('{"trial": 5, "method": "ps')
    assert read_results(out, bench.config) == kept
    rerun = run_benchmark(bench, out, progress=False, backend=ProcessBackend(2))
    lines = [json.loads(line) for line in out.read_text().splitlines()[1:]]
    assert Counter((row["trial"], row["method"]) for row in lines) == Counter(
        {(t, m): 1 for t in range(bench.config.trials) for m in bench.config.rows})
    # the rows kept before the kill are those a run without one gives
    clean = run_benchmark(bench, None, progress=False)
    assert without_timings(rerun) == without_timings(clean)


def test_the_ray_backend_without_ray_says_how_to_install_it(monkeypatch, capsys, tmp_path):
    from partwarp.cli import main

    monkeypatch.setitem(__import__("sys").modules, "ray", None)  # `import ray` fails
    out = tmp_path / "trials.jsonl"
    assert main(["bench", "--task", "bowl-on-mug", "--backend", "ray", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("partwarp: error: the Ray backend needs Ray, which is not installed: "
                   "pip install 'partwarp[ray]'")
    assert not out.exists()


def test_an_address_needs_the_ray_backend(capsys):
    from partwarp.cli import main

    assert main(["bench", "--task", "bowl-on-mug", "--address", "10.0.0.1:6379"]) == 2
    assert "--address is the Ray cluster's: it needs --backend ray" in capsys.readouterr().err
