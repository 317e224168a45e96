"""`partwarp sweep` claims: a grid becomes one `partwarp bench` run per cell, each in its own
results file that a rerun resumes, and one summary table whose rows are the cells' own
summaries; a bad sweep file or a folder of another sweep is refused before any work."""

from __future__ import annotations

import json
from dataclasses import asdict

import pytest

from partwarp.bench import read_results, summarize
from partwarp.cli import main

SMALL_MODELS = {"n_points": 1000, "cpd_points": 200}
TWO_CELLS = """
[fixed]
task = "bowl-on-mug"
methods = "psw"
trials = 1
test-dist = "train"

[grid]
options = ["plain", "noisy"]

[options.plain]

[options.noisy]
depth-noise = 0.001
"""


def use_small_models(monkeypatch) -> None:
    """The command's models at test size (through the run's model cache)."""
    from partwarp.cache import ModelCache

    train = ModelCache.train
    monkeypatch.setattr(ModelCache, "train", lambda self, objects, rng, **options: train(
        self, objects, rng, **options, **SMALL_MODELS))


@pytest.fixture
def small_models(monkeypatch):
    use_small_models(monkeypatch)


@pytest.fixture
def no_training(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("training started")

    monkeypatch.setattr("partwarp.bench.prepare", refuse)


def sweep(tmp_path, text: str, *flags: str) -> int:
    (tmp_path / "sweep.toml").write_text(text)
    return main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(tmp_path / "out"),
                 "--quiet", *flags])


def check_two_cell_sweep(folder):
    """The summary of ``folder``'s two-cell sweep: a row per cell, each the cell's own."""
    table = json.loads((folder / "summary.json").read_text())["cells"]
    assert [c["name"] for c in table] == ["options-plain", "options-noisy"]
    markdown = (folder / "summary.md").read_text().splitlines()
    assert markdown[0] == "| options | trials | psw | oracle | results |"
    for cell, line in zip(table, markdown[2:], strict=True):
        own = json.loads((folder / f"{cell['name']}.json").read_text())
        results = read_results(folder / cell["results"])
        assert own["config"]["depth_noise_m"] == (0.001 if "noisy" in cell["name"] else 0.0)
        assert cell["summary"] == own["summary"] == json.loads(json.dumps(
            [asdict(s) for s in summarize(results, ("psw", "oracle"))]))
        assert sorted((r.trial, r.method) for r in results) == [
            (0, "oracle"), (0, "psw")]
        rates = [f"{s['rate']:.3f} +- {s['standard_error']:.3f}" for s in own["summary"]]
        assert line == f"| {cell['settings']['options']} | 1 | {' | '.join(rates)} | " \
                       f"[{cell['results']}]({cell['results']}) |"


@pytest.mark.xdist_group("bench-bowl-on-mug")  # its models are test_bench's bowl-on-mug ones
def test_a_two_cell_sweep_ends_with_one_table_of_the_cells_own_summaries(tmp_path,
                                                                         small_models):
    pytest.importorskip("pybullet")
    assert sweep(tmp_path, TWO_CELLS) == 0
    folder = tmp_path / "out"
    check_two_cell_sweep(folder)
    # a rerun resumes every cell: nothing is run again, no row added
    before = {p.name: p.read_text() for p in folder.glob("*.jsonl")}
    assert sweep(tmp_path, TWO_CELLS) == 0
    assert {p.name: p.read_text() for p in folder.glob("*.jsonl")} == before


@pytest.mark.parametrize(("text", "message"), [
    (TWO_CELLS.replace("trials = 1", "trails = 1"), "unknown key(s) ['trails'] in [fixed]"),
    (TWO_CELLS.replace("[fixed]", "[fixd]"), "unknown table(s) ['fixd']"),
    (TWO_CELLS + "workers = 2\n", "unknown key(s) ['workers'] in [options.noisy]"),
    ('[fixed]\ntask = "bowl-on-mug"\n', "the grid is empty (no [grid] values)"),
    ('[grid]\ntask = ["bowl-on-mug"]\nseed = []\n', "the grid is empty (['seed'])"),
    ('[grid]\nseed = 3\ntask = ["bowl-on-mug"]\n', "grid.seed must be a list of values"),
    ('[grid]\ntask = ["mug-on-shelf"]\n',
     "cell task-mug-on-shelf: argument --task: invalid choice: 'mug-on-shelf'"),
    ('[grid]\nseed = [0, 1]\n', "cell seed-0: the following arguments are required: --task"),
    ('[fixed]\ntask = "bowl-on-mug"\n[grid]\nseed = [0, 0]\n', "two cells are both named"),
    ('[fixed]\ntask = "bowl-on-mug"\nseed = 1\n[grid]\nseed = [0]\n',
     "['seed'] are both in [fixed] and in [grid]"),
    ('[grid]\ntask = ["bowl-on-mug"]\nno-oracle = ["yes"]\n', "no-oracle is a flag: true or"),
    (TWO_CELLS.replace('options = ["plain", "noisy"]', 'options = ["plain"]'),
     "option set(s) ['noisy'] are not in grid.options"),
    (TWO_CELLS.replace('"plain", "noisy"', '"plain", "loud"'), "grid.options names ['loud']"),
    (TWO_CELLS.replace("trials = 1", "trials = 1\ndemos = 3"),
     "cell options-plain: --demos must be between 1 and --trials (1), got 3"),
    ("[grid\n", "sweep.toml: "),
])
def test_a_bad_sweep_file_is_refused_with_what_is_wrong_before_any_work(
        tmp_path, capsys, no_training, text, message):
    assert sweep(tmp_path, text) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_folder_of_another_sweep_is_refused_and_force_starts_afresh(tmp_path, capsys,
                                                                        no_training):
    out = tmp_path / "out"
    out.mkdir()
    other = {"cells": [{"name": "seed-7", "settings": {"seed": 7}, "bench": []}]}
    (out / "sweep.json").write_text(json.dumps(other))
    (out / "seed-7.jsonl").write_text("{}\n")
    (out / "notes.txt").write_text("mine")
    assert sweep(tmp_path, TWO_CELLS) == 2
    assert "holds the results of another sweep" in capsys.readouterr().err
    assert (out / "seed-7.jsonl").exists()
    with pytest.raises(AssertionError, match="training started"):
        sweep(tmp_path, TWO_CELLS, "--force")
    # the other sweep's files are gone, this sweep's cells are recorded, other files are kept
    assert not (out / "seed-7.jsonl").exists() and (out / "notes.txt").read_text() == "mine"
    cells = json.loads((out / "sweep.json").read_text())["cells"]
    assert [c["name"] for c in cells] == ["options-plain", "options-noisy"]
    assert cells[1]["bench"] == ["--task", "bowl-on-mug", "--methods", "psw", "--trials", "1",
                                 "--test-dist", "train", "--depth-noise", "0.001"]
