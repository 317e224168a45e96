"""``partwarp demo``: a small demo writes an offline HTML report and a PNG overview whose tables
hold the returned summaries; a second run reads its models from the cache and gives the same
results; bad arguments fail before any training; every panel is its own 3D view; the report
explains its terms; it renders in a headless browser at 1400 and 800 px, nothing blank or cut
off."""

from __future__ import annotations

import html
import json
import re

import numpy as np
import pytest
from headless import BROWSER, NO_BROWSER, coloured_fraction, render

from partwarp.cli import main

pytestmark = pytest.mark.xdist_group("demo")  # one worker runs the demo fixture, once
pytest.importorskip("pybullet")
pytest.importorskip("plotly")
pytest.importorskip("matplotlib")
SMALL = {"n_train": 3, "n_points": 1000, "cpd_points": 200}  # test-size models: fast to train


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    from partwarp.demo import run_demo

    root = tmp_path_factory.mktemp("demo")
    result = run_demo("mug-on-rack", n=1, out=root / "report", seed=0, progress=False,
                      cache_dir=root / "cache", **SMALL)
    return result, root


def test_a_small_demo_writes_an_offline_report_and_an_overview(demo):
    result, root = demo
    assert result.report == root / "report" / "report.html" and result.overview.is_file()
    assert result.overview.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert result.cached == {"mug": False, "rack": False}
    page = result.report.read_text()
    assert 'src="http' not in page and "https://cdn" not in " ".join(
        re.findall(r"<script[^>]*>", page))
    assert page.count("window.PlotlyConfig") == 1  # the plotly library, embedded once
    assert len(page) < 15e6
    tags = re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", page)
    assert not [t for t in tags if re.search(r"(src|href)=[\"']?(https?:)?//", t)]  # no fetch
    assert "PSW" in page and "IW" in page and "expert (oracle)" in page


def test_every_panel_is_its_own_3d_view(demo):
    result, _ = demo
    page = result.report.read_text()
    # the demonstration's 3 panels; per trial 3 fits, 3 planned placements, 3 after physics
    figures = re.findall(r'<div class="plot"><script type="application/json">(.*?)</script>',
                         page, re.S)
    assert len(figures) == 3 + 9 * result.config.trials
    layouts = [json.loads(f)["layout"] for f in figures]
    assert all("scene" in lay and not any(k.startswith("scene") and k != "scene" for k in lay)
               for lay in layouts)  # one scene, one camera each: each view turns on its own
    assert page.count("after physics: ") == len(result.config.rows) * result.config.trials
    assert page.count('class="grid" style="--columns:3"') == 2


def test_the_report_explains_its_terms_and_its_tables_read_as_text(demo):
    from partwarp.viz.report import GLOSSARY

    result, _ = demo
    page = result.report.read_text()
    terms = re.search(r'<dl id="terms">(.*?)</dl>', page, re.S).group(1)
    assert re.findall(r"<dt>(.*?)</dt>", terms) == [html.escape(t) for t in GLOSSARY]
    for term in ("clipping", "fell_off", "touches_table", "confidence", "oracle",
                 "the paper&#x27;s check", "train / wide", "PSW / IW"):
        assert term in terms
    config = dict(re.findall(r"<tr><td>(.*?)</td><td>(.*?)</td></tr>",
                             re.search(r'<table id="config">(.*?)</table>', page, re.S).group(1)))
    assert config["methods"] == "PSW, IW" and config["objects"] == "built-in"
    assert not [v for v in config.values() if re.search(r"[\[\]{}]", v)]  # no Python reprs
    versions = re.search(r'<table id="versions"><thead><tr>(.*?)</tr>', page).group(1)
    assert re.findall(r"<th>(.*?)</th>", versions) == ["item", "version or value"]


def test_the_success_table_holds_the_returned_summaries(demo):
    result, _ = demo
    page = result.report.read_text()
    assert [s.method for s in result.summaries] == ["psw", "iw", "oracle"]
    for s in result.summaries:
        row = re.search(rf'<tr data-method="{s.method}">(.*?)</tr>', page).group(1)
        cells = re.findall(r"<td>(.*?)</td>", row)
        assert cells[1:4] == [str(s.trials), str(s.successes),
                              f"{s.rate:.3f} ± {s.standard_error:.3f}"]
        assert cells[5] == f"{s.paper_rate:.3f}"
        assert cells[6] == f"{s.median_transfer_s:.2f}"
        assert cells[7] == (", ".join(f"{k} {v}" for k, v in s.failures.items()) or "-")
    for r in result.results:
        row = re.search(rf'<tr data-trial="{r.trial}" data-method="{r.method}">(.*?)</tr>',
                        page).group(1)
        assert ("success" if r.success else r.failure) in row


def test_a_second_run_reads_the_cached_models_and_gives_the_same_results(demo, monkeypatch):
    from partwarp.demo import run_demo

    first, root = demo
    monkeypatch.setattr("partwarp.cache.train_category", _refuse_training)
    again = run_demo("mug-on-rack", n=1, out=root / "again", seed=0, progress=False,
                     cache_dir=root / "cache", **SMALL)
    assert again.cached == {"mug": True, "rack": True}
    keep = ("trial", "method", "success", "failure", "penetration_m", "confidence")
    assert [[getattr(r, k) for k in keep] for r in again.results] == \
        [[getattr(r, k) for k in keep] for r in first.results]


def _refuse_training(*args, **kwargs):
    raise AssertionError("training started")


@pytest.fixture
def no_training(monkeypatch):
    """Any argument check must come before training: fail the test if it starts."""
    monkeypatch.setattr("partwarp.demo.prepare", _refuse_training)


@pytest.mark.parametrize("args, message", [
    (["--task", "mug-on-table"], "unknown task 'mug-on-table'; choose from ['bowl-on-mug', "
                                 "'mug-on-rack', 'teapot-over-mug', 'watering-can-over-mug']"),
    (["--n", "0"], "--n must be at least 1, got 0"),
])
def test_bad_arguments_fail_before_training(tmp_path, capsys, no_training, args, message):
    assert main(["demo", *args, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("partwarp: error: ") and message in err


def test_a_folder_of_other_files_and_an_old_report_without_force_are_refused(
        tmp_path, capsys, no_training):
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    (other / "report.html").write_text("<html>someone else's</html>")
    assert main(["demo", "--out", str(other), "--force"]) == 2
    err = capsys.readouterr().err
    assert "not a partwarp demo report (notes.txt, report.html)" in err
    assert (other / "notes.txt").read_text() == "mine"

    old = tmp_path / "old"
    old.mkdir()
    (old / "overview.png").write_bytes(b"")
    assert main(["demo", "--out", str(old)]) == 2
    assert "pass --force" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif(BROWSER is None, reason=NO_BROWSER)
@pytest.mark.parametrize("width", [1400, 800])
def test_the_report_renders_every_view_in_a_headless_browser_without_cutting_any_off(
        demo, tmp_path, width):
    result, _ = demo
    rgb, layout = render(result.report, width, 4000, tmp_path)
    assert layout["scrollWidth"] <= layout["clientWidth"] == width  # no horizontal scroll
    plots = layout["plots"]
    assert len(plots) == 12 and max(box["y"] + box["h"] for box in plots) <= len(rgb)
    for box in plots:
        assert box["drawn"], f"a view at {box} was not drawn ({layout['waited_ms']} ms; " \
            f"page errors: {layout['errors']})"
        assert box["x"] >= 0 and box["x"] + box["w"] <= width + 0.5, f"{box} is cut off"
        assert box["w"] > width / 5
        assert coloured_fraction(rgb, box) > 0.01, f"the view at {box} is blank"
    # the page's coloured meshes, as before one view per figure
    view = rgb[350:]
    saturated = (view.max(axis=-1) - view.min(axis=-1)) > 0.25
    assert saturated.sum() > 8000, "no coloured 3D view in the screenshot"  # page alone: ~2000
    colours = np.unique((view[saturated] * 255).astype(np.uint8), axis=0)
    assert len(colours) > 200, "the 3D view has too few shades to be a rendered scene"
