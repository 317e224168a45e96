"""Benchmark claims: the success check accepts the expert's placements and rejects a mug
pushed through the rack or left in the air; runs are repeatable, resumable, and every task's
smoke run goes through end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from partwarp.bench import (
    BenchConfig,
    check_placement,
    oracle_placement,
    prepare,
    read_results,
    run_benchmark,
    run_trial,
    summarize,
)
from partwarp.bench.summary import summarize_perception
from partwarp.geometry import make_pose
from partwarp.objects import get_family
from partwarp.sim.cameras import rndf_cameras
from partwarp.sim.world import World
from partwarp.tasks import get_task, sample_scene

pytest.importorskip("pybullet")
SMALL_MODELS = {"n_points": 1000, "cpd_points": 200}  # test-size models: fast to train


@pytest.fixture(scope="module")
def world():
    with World() as w:
        yield w


def _scene(task_name: str, seed: int = 0):
    task = get_task(task_name)
    rng = np.random.default_rng([1, seed])
    return task, sample_scene(get_family(task.child).sample("train", rng),
                              get_family(task.parent).sample("train", rng), rng)


def _shifted(placement: np.ndarray, offset) -> np.ndarray:
    return make_pose(None, offset) @ placement


def _peg_up(scene) -> np.ndarray:
    rack = scene.parent.transformed(scene.parent_pose)
    axis = rack.frames["peg_tip"][:3, 3] - rack.frames["peg_base"][:3, 3]
    axis /= np.linalg.norm(axis)
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    return up / np.linalg.norm(up)


def test_the_experts_hung_mug_passes_every_check(world):
    task, scene = _scene("mug-on-rack")
    outcome = check_placement(world, task, scene, oracle_placement(world, task, scene))
    assert outcome.success and outcome.failure is None
    assert outcome.penetration_m < 1e-3


def test_a_mug_placed_through_the_rack_is_clipping(world):
    task, scene = _scene("mug-on-rack")
    # raise the hung mug until its cup wall (below the peg) sits on the peg's axis
    through = _shifted(oracle_placement(world, task, scene), 0.012 * _peg_up(scene))
    outcome = check_placement(world, task, scene, through)
    assert not outcome.success and outcome.failure == "clipping"
    # the paper's force-only check lets this 10 mm overlap pass: the push-out force is small
    assert outcome.penetration_m > 0.005 and outcome.paper_failure is None


def test_a_mug_in_the_air_beside_the_peg_falls_off(world):
    task, scene = _scene("mug-on-rack")
    rack = scene.parent.transformed(scene.parent_pose)
    peg = rack.frames["peg_tip"][:3, 3] - rack.frames["peg_base"][:3, 3]
    beside = np.cross(_peg_up(scene), peg)
    beside *= 0.12 / np.linalg.norm(beside)
    outcome = check_placement(world, task, scene,
                              _shifted(oracle_placement(world, task, scene), beside))
    # it drops to the table, where it may come to lean on the rack's foot
    assert not outcome.success and outcome.failure in ("fell_off", "touches_table")


def test_the_experts_bowl_rests_on_the_mug_and_one_in_the_air_falls(world):
    task, scene = _scene("bowl-on-mug")
    placement = oracle_placement(world, task, scene)
    assert check_placement(world, task, scene, placement).success
    aside = check_placement(world, task, scene, _shifted(placement, [0.0, -0.25, 0.05]))
    assert not aside.success and aside.failure == "fell_off"


# with --dist loadgroup, one worker runs every test of a bench: each bench is prepared once
@pytest.fixture(scope="module", params=[pytest.param(task, marks=pytest.mark.xdist_group(
    f"bench-{task}")) for task in ("mug-on-rack", "bowl-on-mug")])
def bench(request, trainer):
    config = BenchConfig(request.param, methods=("psw", "iw"), trials=2, seed=0,
                         test_dist="train")
    return prepare(config, trainer=trainer, **SMALL_MODELS)


@pytest.fixture(scope="module")
def smoke(bench, tmp_path_factory):
    """The bench's trials, run once into a results file: (the file, the results)."""
    out = tmp_path_factory.mktemp("smoke") / "trials.jsonl"
    return out, run_benchmark(bench, out, progress=False)


def test_a_few_trial_smoke_run_writes_resumable_results(bench, smoke):
    config = bench.config
    out, results = smoke
    assert [(r.trial, r.method) for r in results] == [(t, m) for t in range(2)
                                                      for m in ("psw", "iw", "oracle")]
    assert all(r.error is None for r in results), [r.error for r in results]
    assert all(r.success for r in results if r.method == "oracle")
    assert all(r.timings["transfer_s"] > 0 for r in results)
    assert all(r.labels is None and r.reprompt is None for r in results)  # the truth's labels
    assert summarize_perception(results) is None
    assert json.loads(out.read_text().splitlines()[0])["config"]["task"] == config.task
    # a second run finds every trial done and adds nothing
    assert run_benchmark(bench, out, progress=False) == results
    assert len(read_results(out, config)) == len(results)
    rates = {s.method: s for s in summarize(results, config.rows)}
    assert rates["oracle"].rate == 1.0 and rates["psw"].trials == 2


def test_the_demonstration_is_what_the_cameras_saw(bench):
    demo = bench.lessons[0].demo
    np.testing.assert_array_equal(demo.viewpoints, [c.position for c in
                                                    rndf_cameras(bench.config.resolution)])
    # partial clouds: the child's underside, on the table, is never seen (a tenth of the points
    # of a complete mug or bowl would lie on it)
    child = np.concatenate(list(demo.child.values()))
    on_table = np.abs(child[:, 2] - bench.lessons[0].scene.child_pose[2, 3]) < 0.001
    assert on_table.mean() < 0.01


def test_skills_settle_on_a_set_down_bowl_and_not_on_a_hung_mug(bench):
    lesson = bench.lessons[0]
    rests = bench.config.task == "bowl-on-mug"
    assert [s.settle for s in lesson.skills.values()] == [rests, rests]
    assert lesson.decisions()["iw"] == {"settle": rests, "relations": [["whole", "whole"]],
                                        "weights": []}  # one relation: no weights


def test_iw_learns_with_models_of_its_own_recipe(bench):
    skills = bench.lessons[0].skills
    psw, iw = (skills[m].child_model.whole.metadata for m in ("psw", "iw"))
    assert (psw["n_examples"], iw["n_examples"]) == (bench.config.n_train, 10)
    parts = len(skills["iw"].child_model.part_names)  # dense: a part model's points per part
    assert iw["cpd"]["points"] == parts * psw["cpd"]["points"] == parts * SMALL_MODELS["cpd_points"]


def test_a_trial_depends_only_on_seed_and_index(world, bench, smoke):
    # trial 1 of the run (in the run's own world, after trial 0) against trial 1 alone, in a
    # world other tests have used
    first = next(r for r in smoke[1] if (r.trial, r.method) == (1, "iw"))
    again = run_trial(bench, 1, world, ("iw",))[0]
    assert first.child == again.child and first.parent == again.parent
    assert (first.success, first.failure, first.confidence) == (again.success, again.failure,
                                                                again.confidence)


@pytest.fixture(scope="module")
def two_demos(trainer):
    config = BenchConfig("bowl-on-mug", methods=("psw",), trials=4, seed=0, test_dist="train",
                         demos=2)
    return prepare(config, trainer=trainer, **SMALL_MODELS)


@pytest.fixture(scope="module")
def two_demo_run(two_demos, tmp_path_factory):
    """The trials of ``two_demos``, run once into a results file: (the file, the results)."""
    out = tmp_path_factory.mktemp("two_demos") / "trials.jsonl"
    return out, run_benchmark(two_demos, out, progress=False)


@pytest.mark.slow
@pytest.mark.xdist_group("bench-bowl-on-mug")  # its first demonstration's models are the bench's
def test_trials_are_split_among_the_demonstrations_and_summarised_per_demonstration(
        two_demos, two_demo_run):
    out, results = two_demo_run
    assert [(r.trial, r.demo) for r in results if r.method == "psw"] == [(0, 0), (1, 1), (2, 0),
                                                                          (3, 1)]
    assert [json.loads(line)["demo"] for line in out.read_text().splitlines()[1:]] == [
        r.demo for r in read_results(out)]
    # the two demonstrations were drawn apart: other training objects, another scene
    first, second = two_demos.lessons
    assert first.demo.info["child"] != second.demo.info["child"]
    assert not np.allclose(first.scene.parent_pose, second.scene.parent_pose)
    psw = summarize(results, two_demos.config.rows)[0]
    per_demo = [np.mean([r.success for r in results if r.method == "psw" and r.demo == d])
                for d in (0, 1)]
    assert psw.demo_rates == tuple(per_demo) and psw.worst_demo_rate == min(per_demo)
    assert psw.demo_spread == pytest.approx(np.std(per_demo))
    # the oracle centres the bowl on the rim to within a millimetre
    oracle = [r for r in results if r.method == "oracle"]
    assert all(r.offset_m is not None and r.offset_m < 0.001 for r in oracle)
    assert summarize(results, two_demos.config.rows)[1].median_offset_m < 0.001


@pytest.mark.slow
@pytest.mark.xdist_group("bench-bowl-on-mug")  # its first demonstration's models are the bench's
def test_an_interrupted_run_over_demonstrations_resumes_to_the_same_results(
        tmp_path, two_demos, two_demo_run):
    whole_file, whole = two_demo_run
    out = tmp_path / "interrupted.jsonl"
    lines = whole_file.read_text().splitlines()
    out.write_text("\n".join(lines[:4]) + "\n")  # the config line and three rows survived
    resumed = run_benchmark(two_demos, out, progress=False)
    assert [r.to_dict() | {"timings": None} for r in resumed] == [
        r.to_dict() | {"timings": None} for r in whole]


@pytest.mark.parametrize("demos", ["0", "-2", "7"])
def test_a_bad_number_of_demonstrations_is_refused_before_any_work(demos, capsys):
    from partwarp.cli import main

    assert main(["bench", "--task", "mug-on-rack", "--trials", "6", "--demos", demos]) == 2
    assert "--demos must be between 1 and --trials (6)" in capsys.readouterr().err
    with pytest.raises(ValueError, match="number of demonstrations"):
        BenchConfig("mug-on-rack", trials=6, demos=int(demos))


@pytest.mark.parametrize(("options", "message"), [
    ({"test_dist": "huge"}, "unknown distribution 'huge'"),
    ({"train_dist": "huge"}, "unknown distribution 'huge'"),
    ({"pose_mode": "sideways"}, "mode must be one of"),
    ({"resolution": (0, 240)}, "resolution must be two positive"),
    ({"drop": 1.0}, "dropped fraction in"),
])
def test_bad_settings_are_refused_when_the_config_is_made(options, message, tmp_path,
                                                          capsys):
    with pytest.raises(ValueError, match=message):
        BenchConfig("mug-on-rack", **options)
    if "test_dist" in options:  # on the command line too, before training, leaving no file
        from partwarp.cli import main

        out = tmp_path / "trials.jsonl"
        assert main(["bench", "--task", "mug-on-rack", "--test-dist", "huge", "--out",
                     str(out)]) == 2
        assert "unknown distribution 'huge'" in capsys.readouterr().err
        assert not out.exists()


def test_a_results_file_of_another_run_is_refused(tmp_path):
    out = tmp_path / "trials.jsonl"
    out.write_text(json.dumps({"config": BenchConfig("bowl-on-mug").to_dict()}) + "\n")
    with pytest.raises(ValueError, match="another configuration"):
        read_results(out, BenchConfig("mug-on-rack"))


def test_the_command_line_rejects_an_object_folder_without_its_category(capsys):
    from partwarp.cli import main

    assert main(["bench", "--task", "mug-on-rack", "--train-objects", "just_a_folder"]) == 2
    assert "CATEGORY=DIR" in capsys.readouterr().err


@pytest.mark.slow  # CoACD splits every imported part into convex pieces
def test_users_object_folders_run_end_to_end(tmp_path, world):
    from partwarp.objects.importing import load_objects
    from partwarp.objects.saved import save_object

    # a wide test mug that PSW hangs (the one of seed 5 clips the peg by 4 mm)
    for name, dist, n, seed in (("train", "train", 3, 0), ("test", "wide", 1, 6)):
        for i, mug in enumerate(get_family("mug").sample_many(dist, n, seed)):
            save_object(mug, tmp_path / name / f"mug_{i}")
    train, test = (load_objects(tmp_path / name, "mug") for name in ("train", "test"))
    assert len(train) == 3 and len(test) == 1
    config = BenchConfig("mug-on-rack", methods=("psw",), trials=1, n_train=3,
                         objects={"mug/train": "folder", "mug/test": "folder"})
    bench = prepare(config, {"mug": train}, {"mug": test}, **SMALL_MODELS)
    psw, oracle = run_trial(bench, 0, world)
    # with test-size models (3 training mugs, 1000 points) the skill's relation set flips with
    # small changes of the method: the clearance term added the cup's relation to the handle's
    # here, and this mug then grazes the peg (3 mm; 1.6 mm off its axis with the handle's alone,
    # 5.5 mm with both). Rates are the benchmark's to measure; this test asks that imported
    # folders go through every step and that PSW hangs the mug by its handle on the peg
    assert psw.error is None and psw.failure in (None, "clipping"), psw
    assert psw.offset_m is not None and psw.offset_m < 0.01, psw
    assert psw.timings["transfer_s"] > 0 and psw.timings["check_s"] > 0
    # the task frames measured on the imported meshes give the expert's placement
    assert oracle.success and oracle.offset_m is not None, oracle
    assert {k: psw.child[k] for k in ("source", "up", "scale")} == {
        "source": "test/mug_0", "up": "z", "scale": 1.0}



@pytest.fixture
def no_training(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("training started")

    monkeypatch.setattr("partwarp.bench.prepare", refuse)


def test_a_report_or_summary_is_overwritten_only_with_force(tmp_path, monkeypatch, capsys,
                                                            no_training):
    from partwarp.cli import main

    for flag in ("--report", "--json"):
        old = tmp_path / f"old{flag}"
        old.write_text("kept")
        argv = ["bench", "--task", "mug-on-rack", flag, str(old)]
        assert main(argv) == 2  # once overwritten after the whole run
        assert f"{old} exists; pass --force to overwrite" in capsys.readouterr().err
        assert old.read_text() == "kept"
        with pytest.raises(AssertionError, match="training started"):
            main([*argv, "--force"])


@pytest.mark.parametrize(("argv", "message"), [
    (["--resolution", "320x"], "--resolution takes WIDTHxHEIGHT"),  # once int('') after parsing
    (["--methods", "psw,nope"], "unknown method(s) ['nope']"),
    (["--workers", "0"], "--workers must be at least 1, got 0"),
    (["--workers", "-1"], "--workers must be at least 1, got -1"),
])
def test_bad_values_are_refused_before_any_work_leaving_no_file(tmp_path, capsys, no_training,
                                                                 argv, message):
    from partwarp.cli import main

    out, report = tmp_path / "trials.jsonl", tmp_path / "report.md"
    assert main(["bench", "--task", "mug-on-rack", *argv, "--out", str(out), "--report",
                 str(report)]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_rerun_says_what_it_resumes_and_another_runs_file_is_refused_first(
        tmp_path, monkeypatch, capsys, no_training):
    from partwarp.bench.config import TrialResult
    from partwarp.cli import main

    out = tmp_path / "trials.jsonl"
    rows = [TrialResult(trial=t, method=m, success=True, failure=None, error=None, timings={},
                        child={}, parent={}).to_dict()
            for t, methods in ((0, ("psw", "iw", "oracle")), (1, ("psw",))) for m in methods]
    out.write_text("\n".join(json.dumps(line) for line in [
        {"config": BenchConfig("mug-on-rack", trials=3).to_dict()}, *rows]) + "\n")
    with pytest.raises(AssertionError, match="training started"):
        main(["bench", "--task", "mug-on-rack", "--trials", "3", "--out", str(out)])
    assert f"resuming {out}: 1 of 3 trials already done" in capsys.readouterr().err
    # a file of another run: refused before training (once after it)
    assert main(["bench", "--task", "mug-on-rack", "--trials", "4", "--out", str(out)]) == 2
    assert "another configuration" in capsys.readouterr().err


def test_learning_says_what_it_trains_or_reads_and_its_bar_advances(tmp_path, capsys,
                                                                     monkeypatch):
    from tqdm import tqdm

    from partwarp.cache import ModelCache

    bars = []

    def recorded(*args, **kwargs):  # the lessons' bar, with every update it gets
        bar = tqdm(*args, **kwargs)
        bars.append((bar.total, []))
        update = bar.update
        bar.update = lambda n=1: (bars[-1][1].append(n), update(n))[1]
        return bar

    monkeypatch.setattr("partwarp.bench.lessons.tqdm", recorded)
    config = BenchConfig("bowl-on-mug", methods=("psw",), trials=1, test_dist="train",
                         n_train=2)
    for _ in range(2):
        prepare(config, trainer=ModelCache(tmp_path, progress=True).train, progress=True,
                **SMALL_MODELS)
    # a step per model, the demonstration and the skill (once one step for all: 0 % until done)
    assert [(total, [n for n in updates if n]) for total, updates in bars] == [(4, [1] * 4)] * 2
    first, second = capsys.readouterr().err.split("learning from demonstrations: 100%", 1)
    assert "training bowl models (2 objects)" in first and "from the cache" not in first
    assert "bowl models from the cache" in second and "mug models from the cache" in second


@pytest.mark.parametrize(("argv", "says"), [
    ([], True), (["--quiet"], False),
    (["--workers", "2", "--demos", "2"], False),  # lessons in a pool: quiet, not interleaved
])
def test_the_command_trains_through_the_cache_and_says_so_unless_quiet(monkeypatch, argv, says):
    from partwarp.cache import ModelCache
    from partwarp.cli import main

    trainers = []

    def stop(*args, trainer, **kwargs):
        trainers.append(trainer)
        raise RuntimeError("stopped before training")

    monkeypatch.setattr("partwarp.bench.prepare", stop)
    assert main(["bench", "--task", "mug-on-rack", "--trials", "2", *argv]) == 2
    cache = trainers[0].__self__
    assert isinstance(cache, ModelCache) and cache.progress is says
