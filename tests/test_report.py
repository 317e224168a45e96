"""The report's pictures of the success check: the check records where the child came to rest
and where it penetrates; the planned and the after-physics panels show both, in one frame;
configuration values read as text; ``objects show`` lays labelled objects out in a grid that
fits the window (checked in headless Chromium at 1400 and 800 px)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from headless import BROWSER, NO_BROWSER, coloured_fraction, render

from partwarp.bench import check_placement, oracle_placement
from partwarp.bench.config import TrialResult
from partwarp.bench.trial import RowDetails, TrialDetails
from partwarp.geometry import make_pose
from partwarp.objects import get_family
from partwarp.sim.world import TABLE_Z, World
from partwarp.tasks import get_task, sample_scene

pytest.importorskip("pybullet")
pytest.importorskip("plotly")


@pytest.fixture(scope="module")
def hung():
    """A world, the mug-on-rack task, a scene and the expert's placement in it."""
    task = get_task("mug-on-rack")
    rng = np.random.default_rng([1, 0])
    scene = sample_scene(get_family("mug").sample("train", rng),
                         get_family("rack").sample("train", rng), rng)
    with World() as world:
        yield world, task, scene, oracle_placement(world, task, scene)


def _moved(placement: np.ndarray, offset) -> np.ndarray:
    return make_pose(None, offset) @ placement


def test_the_check_records_where_a_dropped_mug_came_to_rest(hung):
    world, task, scene, placement = hung
    high = _moved(placement, [0.0, 0.0, 0.3])  # above the rack: it falls past it
    outcome = check_placement(world, task, scene, high)
    planned = (high @ scene.child_pose)[:3, 3]
    assert outcome.failure in ("fell_off", "touches_table") and outcome.rest_pose is not None
    assert outcome.rest_pose[2, 3] < planned[2] - 0.2  # fell, to about the table
    assert abs(outcome.rest_pose[2, 3] - TABLE_Z) < 0.1
    assert outcome.parent_rest_pose is None  # the rack is held fixed
    assert len(outcome.penetrations) == 0


def test_the_check_records_where_a_mug_through_the_peg_penetrates(hung):
    world, task, scene, placement = hung
    outcome = check_placement(world, task, scene, _moved(placement, [0.0, 0.0, 0.012]))
    assert outcome.failure == "clipping"
    depths = outcome.penetrations[:, 3]
    assert depths.max() == pytest.approx(outcome.penetration_m)
    # the penetrating contacts lie on the mug, at its planned pose
    mug = scene.child.transformed(_moved(placement, [0.0, 0.0, 0.012]) @ scene.child_pose)
    lo, hi = mug.mesh().bounds
    assert np.all((outcome.penetrations[:, :3] > lo - 0.005)
                  & (outcome.penetrations[:, :3] < hi + 0.005))


def _row(world, task, scene, placement) -> RowDetails:
    outcome = check_placement(world, task, scene, placement)
    result = TrialResult(trial=0, method="oracle", success=outcome.success,
                         failure=outcome.failure, error=None, timings={}, child={}, parent={},
                         penetration_m=outcome.penetration_m, paper_failure=outcome.paper_failure)
    return RowDetails(result, placement, None, outcome)


def test_the_planned_and_the_rest_panels_show_the_penetration_and_the_fall(hung):
    from partwarp.viz.objects import part_colors
    from partwarp.viz.panels import PENETRATION_RED, _placement_panels

    world, task, scene, placement = hung
    colors = part_colors([scene.child, scene.parent])
    trial = TrialDetails(0, scene, None, None, {})
    through = _row(world, task, scene, _moved(placement, [0.0, 0.0, 0.012]))
    plan, _ = _placement_panels(None, trial, "oracle", through, colors)
    red = [layer for layer in plan.layers if layer.color == PENETRATION_RED]
    assert len(red) == 1 and np.array_equal(red[0].points, through.outcome.penetrations[:, :3])
    assert "clipping" in plan.title and "mm deep" in plan.title

    dropped = _row(world, task, scene, _moved(placement, [0.0, 0.0, 0.3]))
    plan, rest = _placement_panels(None, trial, "oracle", dropped, colors)
    assert not any(layer.color == PENETRATION_RED for layer in plan.layers)
    child = [layer for layer in rest.layers if layer.name.startswith("child at rest")]
    assert child and min(layer.points[:, 2].min() for layer in child) < TABLE_Z + 0.01
    assert "after physics" in rest.title and dropped.result.failure in rest.title


def test_configuration_values_read_as_text():
    from partwarp.viz.report import setting_text

    assert setting_text(["psw", "iw"]) == "PSW, IW"
    assert setting_text({}) == "built-in"
    assert setting_text({"mug": "my_mugs/"}) == "mug: my_mugs/"
    assert setting_text([640, 480]) == "640, 480"
    assert setting_text(True) == "yes" and setting_text(0.5) == "0.5"


def test_objects_show_writes_one_labelled_view_per_object(tmp_path):
    from partwarp.cli import main

    out = tmp_path / "objects.html"
    assert main(["objects", "show", "mug", "rack", "bowl", "--n", "3", "--out", str(out)]) == 0
    page = out.read_text()
    captions = re.findall(r"<figcaption>(.*?)<small>(.*?)</small></figcaption>", page)
    assert [c[0] for c in captions] == [f"{f} #{i} (wide, seed 0)" for f in ("mug", "rack", "bowl")
                                        for i in range(3)]
    assert captions[0][1].startswith("mug: cup, handle; cup_radius ")
    figures = re.findall(r'<script type="application/json">(.*?)</script>', page, re.S)
    assert len(figures) == 9 and page.count('class="grid fill"') == 1
    assert all(set(json.loads(f)["layout"]) >= {"scene"} and "scene2" not in json.loads(f)["layout"]
               for f in figures)


@pytest.mark.skipif(BROWSER is None, reason=NO_BROWSER)
@pytest.mark.parametrize("width", [1400, 800])
def test_objects_show_fits_every_object_in_the_window(tmp_path, width):
    from partwarp.cli import main

    out = tmp_path / "objects.html"
    assert main(["objects", "show", "mug", "rack", "bowl", "--n", "3", "--out", str(out)]) == 0
    rgb, layout = render(out, width, 2400, tmp_path)
    assert layout["scrollWidth"] <= layout["clientWidth"] == width  # no horizontal scroll
    plots = layout["plots"]
    assert len(plots) == 9 and max(box["y"] + box["h"] for box in plots) <= len(rgb)
    for box in plots:
        assert box["drawn"] and box["x"] >= 0 and box["x"] + box["w"] <= width + 0.5, box
        assert coloured_fraction(rgb, box) > 0.01, f"the view at {box} is blank"
