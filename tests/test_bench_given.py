"""The benchmark on users' objects: the expert hangs an imported mug on an imported rack from
the frames measured on their meshes, unsolvable pairs are redrawn, records and reports name
the objects' files, and where no oracle can exist the summary says so."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from partwarp.bench import BenchConfig, TrialResult, check_placement, oracle_placement
from partwarp.bench.report import report_markdown
from partwarp.bench.summary import demo_table, summarize, summary_table
from partwarp.bench.trial import draw_pair
from partwarp.geometry import line_distance, make_pose, transform_points, yaw_matrix
from partwarp.objects import get_family
from partwarp.objects.base import Part, PartObject
from partwarp.objects.importing import import_mesh
from partwarp.tasks import get_task, sample_scene


def _imported(built: PartObject, path) -> PartObject:
    """``built`` exported as one mesh and imported (split by the segmenter, frames measured),
    with ``built``'s collision pieces (CoACD would take a minute)."""
    built.mesh().export(path)
    obj = import_mesh(path, built.category, collision=False)
    assert np.allclose(obj.mesh().bounds, built.mesh().bounds, atol=1e-6)  # not moved
    return dataclasses.replace(obj, parts={n: Part(n, p.mesh, built.parts[n].pieces)
                                           for n, p in obj.parts.items()})


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """(mug, rack) imported from single meshes; the mug's handle turned away from +x."""
    folder = tmp_path_factory.mktemp("imported")
    mug = get_family("mug").sample("train", np.random.default_rng(0))
    rack = get_family("rack").sample("train", np.random.default_rng(0))
    return (_imported(mug.transformed(make_pose(yaw_matrix(1.3))), folder / "mug.obj"),
            _imported(rack, folder / "rack.obj"))


def test_the_expert_puts_the_peg_through_an_imported_mugs_handle(imported):
    mug, rack = imported
    task = get_task("mug-on-rack")
    assert task.has_frames(mug, rack) and task.solvable(mug, rack)
    pose = task.expert_pose(mug, rack)
    assert task.offset(mug, pose, rack, np.eye(4)) < 1e-3
    base, tip = rack.frames["peg_base"][:3, 3], rack.frames["peg_tip"][:3, 3]
    # the hole's axis along the peg, the handle above the cup: hung, not skewered
    opening = pose @ mug.frames["handle_opening"]
    assert abs(opening[:3, 2] @ (tip - base)) / np.linalg.norm(tip - base) > 0.999
    handle = transform_points(pose, mug.parts["handle"].mesh.vertices).mean(axis=0)
    cup = transform_points(pose, mug.parts["cup"].mesh.vertices).mean(axis=0)
    assert handle[2] > cup[2]
    surface = transform_points(pose, mug.mesh().sample(20000, seed=0))
    along = (surface - base) @ (tip - base) / np.linalg.norm(tip - base)
    beside = surface[(along > 0) & (along < np.linalg.norm(tip - base))]
    assert line_distance(beside, base, tip - base).min() > rack.sizes["peg_radius"] + 1e-3


def test_the_oracle_hangs_an_imported_mug_on_an_imported_rack_in_simulation(imported):
    pytest.importorskip("pybullet")
    from partwarp.sim.world import World

    task = get_task("mug-on-rack")
    scene = sample_scene(*imported, np.random.default_rng(3))
    with World() as world:
        placement = oracle_placement(world, task, scene)
        outcome = check_placement(world, task, scene, placement)
    assert outcome.success, outcome
    assert task.offset(scene.child, placement @ scene.child_pose, scene.parent,
                       scene.parent_pose) < 2e-3


def _narrowed(mug: PartObject) -> PartObject:
    return dataclasses.replace(mug, sizes={**mug.sizes, "handle_opening_width": 0.005})


def test_given_pairs_that_cannot_be_done_are_redrawn_and_none_at_all_is_an_error():
    task = get_task("mug-on-rack")
    good, bad = get_family("mug").sample_many("train", 2, 0)
    bad = _narrowed(bad)  # a hole 5 mm wide takes no peg
    rng = np.random.default_rng(0)
    drawn = [draw_pair(task, {"mug": [bad, good]}, "train", rng)[0] for _ in range(10)]
    assert all(child is good for child in drawn)
    # a mug without frames cannot be judged: taken as drawn (its trial has no oracle)
    unknown = dataclasses.replace(bad, frames={}, sizes={})
    assert draw_pair(task, {"mug": [unknown]}, "train", rng)[0] is unknown
    with pytest.raises(RuntimeError, match=r"no mug-on-rack pair of the test objects \(mug "
                       r"given, rack built-in train\) can be done: peg_fits_handle is false "
                       r"for all 5 pairs drawn"):
        draw_pair(task, {"mug": [bad]}, "train", rng, tries=5)


def _result(trial: int, method: str, success: bool, failure: str | None = None,
            source: str = "mugs/a.obj") -> TrialResult:
    return TrialResult(trial=trial, method=method, success=success, failure=failure,
                       error="no expert placement: ..." if failure == "unavailable" else None,
                       timings={"transfer_s": 0.1}, child={"source": source}, parent={},
                       offset_m=None if failure == "unavailable" else 0.002)


def test_an_oracle_that_cannot_exist_is_unavailable_not_zero():
    results = [r for t in range(4) for r in (_result(t, "psw", t % 2 == 0),
                                              _result(t, "oracle", False, "unavailable"))]
    psw, oracle = summarize(results, ("psw", "oracle"))
    assert psw.rate == 0.5 and psw.trials == 4 and psw.unavailable == 0
    assert oracle.rate is None and oracle.trials == 0 and oracle.unavailable == 4
    assert oracle.rate_solvable is None and psw.rate_solvable is None
    table = summary_table([psw, oracle])
    oracle_line = next(line for line in table.splitlines() if line.startswith("| oracle"))
    assert "| unavailable |" in oracle_line and "0.000" not in oracle_line
    per_demo = demo_table(results, ("psw", "oracle")).splitlines()[-1]
    assert per_demo == "| 0 | 4 | 0.50 | unavailable |"
    # on some trials only: the rate is over the others, and says how many were left out
    results[1] = _result(0, "oracle", True)
    oracle = summarize(results, ("psw", "oracle"))[1]
    assert (oracle.rate, oracle.trials, oracle.unavailable) == (1.0, 1, 3)
    assert oracle.rate_cell() == "1.000 +- 0.000 (3 unavailable)"


def test_the_report_names_the_given_test_objects_and_their_files():
    config = BenchConfig("mug-on-rack", methods=("psw",), trials=4,
                         objects={"mug/test": "real/mugs (up y, scale 0.18)"})
    results = [r for t in range(4) for r in (
        _result(t, "psw", t != 3, None if t != 3 else "clipping", f"mugs/{'ab'[t % 2]}.obj"),
        _result(t, "oracle", False, "unavailable", f"mugs/{'ab'[t % 2]}.obj"))]
    report = report_markdown(config, results, "partwarp bench ...")
    title = report.splitlines()[0]
    assert "`wide`" not in title.split("rack")[0]
    assert "mug from `real/mugs (up y, scale 0.18)`" in title and "rack built-in `wide`" in title
    assert "| `mugs/a.obj` | 2 | 1.00 | unavailable |" in report
    assert "| `mugs/b.obj` | 2 | 0.50 | unavailable |" in report
    assert "Unavailable" in report and "Errors:" not in report
    built_in = report_markdown(BenchConfig("mug-on-rack", methods=("psw",), trials=4),
                               results, "partwarp bench ...")
    assert built_in.splitlines()[0].endswith("test objects `wide`")


@pytest.mark.parametrize(("argv", "message"), [
    (["--test-objects", "bowl=somewhere"], "mug-on-rack takes mug and rack objects, not 'bowl'"),
    (["--test-objects", "mug=somewhere", "--up", "rack=z"], "--up rack=z: no 'rack' objects"),
    (["--test-objects", "mug=somewhere", "--scale", "mug=big"], "--scale mug=big: expected a "
     "positive number, got 'big'"),
    (["--test-objects", "mug=somewhere", "--scale", "0.2", "--scale", "0.3"],
     "--scale is given twice for every category"),
    (["--test-objects", "mug=somewhere", "--up", "=y"], "--up takes VALUE or CATEGORY=VALUE"),
])
def test_bad_per_category_units_are_refused_before_any_work(argv, message, capsys):
    from partwarp.cli import main

    assert main(["bench", "--task", "mug-on-rack", *argv]) == 2
    assert message in capsys.readouterr().err


def test_a_cross_category_task_trains_on_its_teacher_and_on_its_own_category(capsys):
    from partwarp.cli import main

    assert main(["bench", "--task", "watering-can-over-mug", "--train-objects", "bowl=x"]) == 2
    assert ("--train-objects bowl=...: watering-can-over-mug takes teapot, mug and watering_can "
            "objects, not 'bowl'") in capsys.readouterr().err
