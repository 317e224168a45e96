"""What every command does with an output it cannot write and with Ctrl-C: one line each,
said before any work (exit 2), or saying what was kept (exit 130)."""

from __future__ import annotations

import os

import pytest

from partwarp.cli import main
from partwarp.conventions import check_writable

# each command with its output under a file ("blocker"), so that it cannot be written
COMMANDS = {
    "demo": ["demo", "--out", "blocker/demo"],
    "bench --out": ["bench", "--task", "mug-on-rack", "--out", "blocker/trials.jsonl"],
    "bench --json": ["bench", "--task", "mug-on-rack", "--json", "blocker/summary.json"],
    "bench --report": ["bench", "--task", "mug-on-rack", "--report", "blocker/report.md"],
    "models train": ["models", "train", "mug", "--n", "2", "--out", "blocker/models"],
    "models fit": ["models", "fit", "handle.npz", "--cloud", "handle.ply", "--out",
                   "blocker/fit.json"],
    "objects sample": ["objects", "sample", "mug", "--n", "1", "--out", "blocker/mugs"],
    "objects import": ["objects", "import", "blocker", "--category", "mug", "--out",
                       "blocker/mug"],
    "objects show": ["objects", "show", "mug", "--out", "blocker/mugs.png"],
    "skill demo": ["skill", "demo", "--out", "blocker/demo.npz"],
    "skill learn": ["skill", "learn", "--demo", "demo.npz", "--models", "models", "--out",
                    "blocker/skill.npz"],
    "skill transfer": ["skill", "transfer", "skill.npz", "--child", "cup=cup.ply", "--parent",
                       "rack.npz", "--out", "blocker/placement.json"],
    "perceive": ["perceive", "frames", "--category", "mug", "--models", "models", "--out",
                 "blocker/clouds"],
}


@pytest.fixture
def no_work(monkeypatch):
    """The expensive steps of the commands: reaching one fails the test."""
    def refuse(*args, **kwargs):
        raise AssertionError("work started before the output was checked")

    for name in ("partwarp.demo.prepare", "partwarp.bench.prepare",
                 "partwarp.perception.load_frames",
                 "partwarp.category.train_category", "partwarp.objects.base.Family.sample",
                 "partwarp.tasks.sample_scene"):
        monkeypatch.setattr(name, refuse)


@pytest.mark.parametrize("argv", COMMANDS.values(), ids=COMMANDS.keys())
def test_an_output_that_cannot_be_written_is_refused_before_any_work(tmp_path, monkeypatch,
                                                                     capsys, no_work, argv):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "blocker").write_text("a file, not a folder")
    assert main(argv) == 2
    err = capsys.readouterr().err
    # once a traceback, for demo and bench after all the work
    assert err.startswith("partwarp: error: cannot write blocker/") and err.count("\n") == 1
    assert "blocker is a file, not a folder" in err


def test_what_cannot_be_written_is_said_without_creating_anything(tmp_path):
    (tmp_path / "file").write_text("")
    assert check_writable(tmp_path / "new" / "deeper" / "out.json") == (
        tmp_path / "new" / "deeper" / "out.json")
    assert not (tmp_path / "new").exists()
    with pytest.raises(ValueError, match="cannot write the file .*: it is a folder"):
        check_writable(tmp_path)
    with pytest.raises(ValueError, match="cannot write the folder .*: it is a file"):
        check_writable(tmp_path / "file", folder=True)
    with pytest.raises(ValueError, match="file is a file, not a folder"):
        check_writable(tmp_path / "file" / "a" / "b.npz")
    if os.geteuid() != 0:  # root may write anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(ValueError, match="locked is not writable"):
            check_writable(locked / "out" / "fit.json")


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


def _interrupt_while_writing(args):
    args.out.write_text("half")
    raise KeyboardInterrupt


@pytest.mark.parametrize(("command", "run", "line"), [
    ("skill demo", _interrupt, "partwarp: interrupted; nothing was written\n"),
    ("skill demo", _interrupt_while_writing,
     "partwarp: interrupted while writing blocker/demo.npz; it may be incomplete\n"),
    ("bench --report", _interrupt, "partwarp: interrupted; no trial results were kept (with "
                                   "--out FILE they are, and a rerun resumes)\n"),
    ("bench --out", _interrupt, "partwarp: interrupted; no trial had finished; "
                                "blocker/trials.jsonl was not written\n"),
])
def test_ctrl_c_ends_with_one_line_saying_what_was_kept(tmp_path, monkeypatch, capsys, command,
                                                        run, line):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "blocker").mkdir()
    group, *_ = command.split()
    function = "_bench" if group == "bench" else f"_{command.split()[1]}"
    monkeypatch.setattr(f"partwarp.cli.{group}.{function}", run)
    assert main(COMMANDS[command]) == 130  # once a KeyboardInterrupt traceback
    assert capsys.readouterr().err == line


def test_an_interrupted_benchmark_says_its_results_file_resumes(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "blocker").mkdir()
    (tmp_path / "blocker" / "trials.jsonl").write_text('{"config": {}}\n')
    monkeypatch.setattr("partwarp.cli.bench._bench", _interrupt)
    assert main(COMMANDS["bench --out"]) == 130
    assert capsys.readouterr().err == ("partwarp: interrupted; blocker/trials.jsonl holds the "
                                       "trials finished so far; run the same command to "
                                       "resume\n")


@pytest.mark.parametrize(("argv", "message"), [
    (["perceive", "frames", "--category", "mug", "--out", "c"], "--category needs --models"),
    (["perceive", "frames", "--out", "c"], "name the objects: --category"),
    (["perceive", "frames", "--category", "mug", "--models", "m", "--sam", "s.pth", "--out",
      "c"], "--sam segments prompts"),
    (["perceive", "frames", "--prompts", "none.json", "--out", "c"], "no such prompts file"),
    (["perceive", "frames", "--category", "mug", "--models", "m", "--box", "rack=0,0,0,1,1,1",
      "--out", "c"], "--box takes CATEGORY=X0,Y0,Z0,X1,Y1,Z1"),
    (["perceive", "frames", "--category", "mug", "--category", "mug", "--models", "m", "--out",
      "c"], "each --category names one object"),
])
def test_perceive_names_what_is_missing(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert message in capsys.readouterr().err
