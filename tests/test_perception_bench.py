"""The benchmark run from rendered RGB-D frames alone (``--segmentation``, ``--save-frames``)."""

from __future__ import annotations

import numpy as np
import pytest

from partwarp.bench import BenchConfig, prepare, run_trial_details
from partwarp.bench.observe import _click, _noisy
from partwarp.bench.report import report_markdown
from partwarp.bench.summary import summarize_perception
from partwarp.bench.trial import draw_pair
from partwarp.perception import load_frames, perceive, score
from partwarp.sim.cameras import render_frame, rndf_cameras
from partwarp.sim.world import World
from partwarp.tasks import get_task, sample_scene
from partwarp.viz.objects import part_colors
from partwarp.viz.panels import trial_panels

pytestmark = pytest.mark.xdist_group("perception-bench")


@pytest.fixture(scope="module", params=["models", "prompts"])
def perceived(request, trainer, tmp_path_factory):
    frames = tmp_path_factory.mktemp("frames")
    config = BenchConfig("mug-on-rack", ("psw",), trials=2, seed=3, test_dist="train",
                         segmentation=request.param, oracle=False)
    bench = prepare(config, trainer=trainer, frames_to=frames)
    with World() as world:
        trials = [run_trial_details(bench, i, world) for i in range(2)]
    return config, trials, frames, bench


def test_trials_run_from_the_frames_and_score_their_labels(perceived):
    config, trials, _, _ = perceived
    for trial in trials:
        result = trial.results[0]
        assert result.error is None, result.error
        assert set(result.labels) == {"child/cup", "child/handle", "parent/trunk",
                                      "parent/branch"}
        assert min(result.labels.values()) > 0.9, result.labels
        assert result.reprompt is False and result.timings["perceive_s"] > 0
        # the methods got perceived clouds, the report can show the true ones beside them
        assert set(trial.child_seen.clouds) == {"cup", "handle"}
        assert trial.truth_seen is not None and "cup" in trial.truth_seen[0].clouds
    summary = summarize_perception([t.results[0] for t in trials])
    assert summary is not None and summary.trials == 2 and summary.reprompt_rate == 0.0
    report = report_markdown(config, [t.results[0] for t in trials], "partwarp bench ...")
    assert f"Perception ({config.segmentation}), labels against the truth" in report
    assert "| child/handle |" in report


def test_the_report_shows_the_perceived_labels_beside_the_true_ones(perceived):
    config, trials, _, bench = perceived
    scene = trials[0].scene
    heading, panels = trial_panels(bench, trials[0], part_colors([scene.child, scene.parent]))[0]
    titles = [p.title for p in panels]
    assert titles[:2] == [f"perceived ({config.segmentation}): partial clouds by part",
                          "the same points by their true parts"]
    truth_layers = {layer.name for layer in panels[1].layers}
    assert {"true child: cup", "true child: handle", "true parent: trunk"} <= truth_layers


def test_the_frames_are_saved_for_the_demonstration_and_every_trial(perceived):
    _, _, frames, _ = perceived
    assert sorted(p.name for p in frames.iterdir()) == ["demo_00", "trial_00000", "trial_00001"]
    saved = load_frames(frames / "trial_00001")
    assert [f.name for f in saved] == ["cam0", "cam1", "cam2", "cam3"]
    assert saved[0].truth_names[0] == "child/cup"


def test_an_unknown_segmentation_is_refused():
    with pytest.raises(ValueError, match="segmentation must be one of"):
        BenchConfig("mug-on-rack", segmentation="sam")
    # a cross-category lesson trains the child's own model too (test_pour), which segments it
    assert BenchConfig("watering-can-over-mug", segmentation="models").segmentation == "models"


def test_frames_get_the_runs_depth_noise_and_dropped_pixels(perceived):
    _, _, frames, _ = perceived
    frame = load_frames(frames / "trial_00000")[0]
    config = BenchConfig("mug-on-rack", depth_noise_m=0.002, drop=0.1)
    noisy = _noisy(frame, config, np.random.default_rng(0))
    both = frame.valid & noisy.valid
    assert abs(1 - noisy.valid.sum() / frame.valid.sum() - 0.1) < 0.01
    change = (noisy.depth - frame.depth)[both]
    assert 0.0015 < change.std() < 0.0021 and abs(change.mean()) < 1e-4  # a ray's, projected


def test_clicks_on_the_cups_face_keep_the_handle_off_it():
    # seed 0, trial 75 at 640 x 480: clicks spread to the cup's outline once let the handle's
    # random walk take half the cup's face (accuracy 0.49)
    task, rng = get_task("mug-on-rack"), np.random.default_rng([0, 75])
    scene = sample_scene(*draw_pair(task, {}, "wide", rng), rng)
    with World() as world:
        bodies = {"child": world.spawn(scene.child, scene.child_pose, True),
                  "parent": world.spawn(scene.parent, scene.parent_pose, True)}
        frames = [render_frame(world, c, bodies, f"cam{i}")
                  for i, c in enumerate(rndf_cameras((640, 480)))]
    scored = score(perceive(frames, prompts=_click(frames, scene, rng)), frames)
    assert scored.accuracy["child/cup"] > 0.99 and scored.accuracy["child/handle"] > 0.9
