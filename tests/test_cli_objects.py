"""``partwarp objects``: sample, import, show and families, as a user runs them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from partwarp.cli import main
from partwarp.objects import get_family
from partwarp.objects.saved import load_object


def test_sample_writes_parts_and_parameters_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "mugs"
    assert main(["objects", "sample", "mug", "--n", "2", "--dist", "wide", "--seed", "4",
                 "--out", str(out)]) == 0
    folders = sorted(out.iterdir())
    assert [f.name for f in folders] == ["mug_000", "mug_001"]
    saved = load_object(folders[1])
    fresh = get_family("mug").sample_many("wide", 2, seed=4)[1]
    assert saved.params == pytest.approx(fresh.params)
    assert np.array_equal(saved.parts["handle"].mesh.vertices, fresh.parts["handle"].mesh.vertices)
    assert json.loads((folders[0] / "object.json").read_text())["category"] == "mug"
    assert {p.name for p in folders[0].iterdir()} >= {"cup.obj", "handle.obj", "object.json"}

    before = (folders[0] / "cup.obj").stat().st_mtime_ns
    assert main(["objects", "sample", "mug", "--n", "1", "--out", str(out)]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert (folders[0] / "cup.obj").stat().st_mtime_ns == before  # nothing was touched


@pytest.mark.parametrize(("argv", "message"), [
    (["objects", "sample", "cat", "--out", "x"], "unknown object family 'cat'"),
    (["objects", "sample", "mug", "--dist", "huge", "--out", "x"], "unknown distribution"),
    (["objects", "sample", "mug", "--n", "0", "--out", "x"], "--n must be positive"),
    (["objects", "show", "mug", "--out", "x.jpg"], "must end in .png or .html"),
    (["objects", "show", "nothing_here", "--out", "x.png"], "neither a family"),
    (["objects", "import", "missing.obj", "--category", "mug", "--out", "x"], "does not exist"),
])
def test_bad_arguments_get_one_clear_error(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_import_segments_a_single_mesh_and_writes_the_parts(tmp_path):
    mug = get_family("mug").sample("train", np.random.default_rng(2))
    source = tmp_path / "mug.obj"
    mug.mesh().export(source)
    out = tmp_path / "imported"
    assert main(["objects", "import", str(source), "--category", "mug", "--no-collision",
                 "--out", str(out)]) == 0
    imported = load_object(out)
    assert imported.part_names == ("cup", "handle")
    handle_area = imported.parts["handle"].mesh.area
    assert handle_area == pytest.approx(mug.parts["handle"].mesh.area, rel=0.15)


def test_show_renders_a_png_and_an_offline_html(tmp_path):
    png, html = tmp_path / "mugs.png", tmp_path / "mugs.html"
    assert main(["objects", "show", "mug", "rack", "--n", "2", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert main(["objects", "show", "bowl", "--n", "1", "--out", str(html)]) == 0
    text = html.read_text()
    assert "Mesh3d" in text or "mesh3d" in text
    # opens offline: plotly.js is inlined, no script is fetched from the network
    assert "<script src=\"http" not in text and len(text) > 1_000_000
    assert main(["objects", "show", "bowl", "--n", "1", "--out", str(html)]) == 2  # no overwrite


def test_families_lists_every_family_with_ranges(capsys):
    assert main(["objects", "families"]) == 0
    text = capsys.readouterr().out
    for name in ("mug", "rack", "bowl", "teapot", "watering_can", "handle_reach", "narrow"):
        assert name in text


def test_observe_writes_what_the_benchmarks_cameras_see_of_objects_on_the_table(tmp_path,
                                                                               capsys):
    from partwarp.clouds import load_cloud
    from partwarp.sim.world import TABLE_Z

    out = tmp_path / "clouds"
    assert main(["objects", "observe", "mug", "rack", "--seed", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    clouds = {f"{p.parent.name}/{p.stem}": load_cloud(p) for p in sorted(out.glob("*/*.ply"))}
    assert set(clouds) == {"mug/cup", "mug/handle", "rack/trunk", "rack/branch"}
    mug = np.concatenate([clouds["mug/cup"], clouds["mug/handle"]])
    rack = np.concatenate([clouds["rack/trunk"], clouds["rack/branch"]])
    assert mug[:, 1].max() < -0.1 < 0.0 < rack[:, 1].min()  # where the benchmark's scenes put them
    assert np.mean(mug[:, 2] < TABLE_Z + 0.001) < 0.01  # on the table: its underside is unseen
    cameras = (out / "cameras.txt").read_text().split()
    assert len(cameras) == 4 and " ".join(f"--camera {c}" for c in cameras) in printed
    pytest.importorskip("pybullet")
    from partwarp.sim.cameras import rndf_cameras

    seen = np.array([[float(v) for v in c.split(",")] for c in cameras])
    assert np.allclose(seen, [c.position for c in rndf_cameras()], atol=0.001)

    assert main(["objects", "observe", "mug", "--out", str(out)]) == 2  # mug/ exists
    assert "pass --force" in capsys.readouterr().err
    assert main(["objects", "observe", "mug", "--format", "npy", "--out", str(out),
                 "--force"]) == 0
    assert load_cloud(out / "mug" / "handle.npy").shape[1] == 3


@pytest.mark.parametrize("families", [["mug", "rack", "bowl"], ["mug", "mug"]])
def test_observe_takes_one_or_two_different_families(tmp_path, capsys, families):
    assert main(["objects", "observe", *families, "--out", str(tmp_path / "x")]) == 2
    assert "one or two different families" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
