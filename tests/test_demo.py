"""``partwarp demo``: a small demo writes an offline HTML report and a PNG overview whose tables
hold the returned summaries; a second run reads its models from the cache and gives the same
results; bad arguments fail before any training; the report renders in a headless browser."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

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
    # one 3D view of the demonstration and one per trial
    assert page.count('class="plotly-graph-div"') == 2
    assert "PSW" in page and "IW" in page and "expert (oracle)" in page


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
                                 "'mug-on-rack']"),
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


def _browser() -> str | None:
    return next(filter(None, map(shutil.which, ("chromium", "chromium-browser",
                                                "google-chrome"))), None)


@pytest.mark.slow
@pytest.mark.skipif(_browser() is None, reason="no chromium, chromium-browser or google-chrome "
                    "on PATH for the screenshot test")
def test_the_report_renders_its_3d_views_in_a_headless_browser(demo, tmp_path):
    import matplotlib.image

    result, _ = demo
    shot = tmp_path / "shot.png"
    subprocess.run([_browser(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                    "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader",
                    f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=15000",
                    "--window-size=1400,1000", f"--screenshot={shot}",
                    result.report.resolve().as_uri()],
                   check=True, capture_output=True, timeout=120)
    rgb = matplotlib.image.imread(shot)[..., :3]
    # the demonstration's view lies below the success table: its shaded, coloured meshes
    view = rgb[350:]
    saturated = (view.max(axis=-1) - view.min(axis=-1)) > 0.25
    assert saturated.sum() > 8000, "no coloured 3D view in the screenshot"  # page alone: ~2000
    colours = np.unique((view[saturated] * 255).astype(np.uint8), axis=0)
    assert len(colours) > 200, "the 3D view has too few shades to be a rendered scene"
