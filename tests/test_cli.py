"""The ``partwarp`` command as a whole: ``python -m partwarp``, help for every option, values
that start with '-', quiet runs, a demo table that fits a terminal."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

import partwarp
from partwarp.bench.summary import MethodSummary, short_table
from partwarp.cli import build_parser, main

SRC = Path(partwarp.__file__).parent.parent


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(SRC), "PARTWARP_CACHE": str(cwd / "cache")}
    return subprocess.run([sys.executable, "-m", "partwarp", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def _options(parser: argparse.ArgumentParser, name: str = "partwarp"):
    """(command, action) for every option and argument of every sub-command."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, subparser in action.choices.items():
                yield from _options(subparser, f"{name} {sub}")
        elif not isinstance(action, argparse._HelpAction | argparse._VersionAction):
            yield name, action


def test_python_dash_m_partwarp_runs_the_command(tmp_path):
    done = _run("objects", "families", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "### mug: parts cup, handle" in done.stdout
    assert _run("--version", cwd=tmp_path).stdout.strip() == f"partwarp {partwarp.__version__}"


def test_every_option_of_every_command_has_help_that_shows_its_default():
    missing, no_default = [], []
    for command, action in _options(build_parser()):
        name = "/".join(action.option_strings) or action.dest
        if not action.help:
            missing.append(f"{command} {name}")
        elif action.default is not None and action.nargs != 0 and action.default != []:
            text = action.help % {**vars(action), "prog": command}
            if str(action.default) not in text:
                no_default.append(f"{command} {name} (default {action.default})")
    assert not missing, f"options without help: {missing}"
    assert not no_default, f"help without the default: {no_default}"


def test_camera_positions_may_start_with_a_minus():
    args = build_parser().parse_args(
        ["skill", "transfer", "skill.npz", "--child", "cup=c.ply", "--parent", "p.npz",
         "--camera", "-0.72,0.36,0.55", "--camera", "-1e-1,-.5,-2", "--out", "p.json"])
    assert args.camera == ["-0.72,0.36,0.55", "-1e-1,-.5,-2"]
    assert args.child == ["cup=c.ply"]


def test_an_unknown_option_is_still_refused(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["skill", "transfer", "s.npz", "--child", "cup=c.ply",
                                   "--parent", "p.npz", "--out", "p.json", "-x,1"])
    assert "unrecognized arguments: -x,1" in capsys.readouterr().err


def test_the_simulator_prints_no_pybullet_banner():
    pytest.importorskip("pybullet")
    code = ("from partwarp.sim.cameras import rndf_cameras; from partwarp.sim.world import World;"
            " rndf_cameras(); World()")  # the two first uses of pybullet in a run
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert "pybullet build time" not in done.stdout + done.stderr


def _summary(method: str, failures: dict[str, int]) -> MethodSummary:
    return MethodSummary(method, 300, 260, 0.867, 0.020, 0.54, failures, 0.9, 0.963,
                         (0.73, 1.0), 0.73, 0.08, 0.0057)


def test_the_demo_table_fits_80_columns(monkeypatch, tmp_path, capsys):
    import partwarp.demo

    summaries = [_summary("psw", {"clipping": 39, "touches_table": 1}),
                 _summary("iw", {"clipping": 137, "fell_off": 123, "touches_table": 12,
                                 "touches_floor": 3, "stuck_upside_down": 1}),
                 _summary("oracle", {})]
    table = short_table(summaries)
    assert all(len(line) <= 80 for line in table.splitlines()), table
    assert "0.867 +- 0.020" in table and "clipping 39, touches_table 1" in table

    class Result:
        report, overview = tmp_path / "report.html", tmp_path / "overview.png"
        timings = {"prepare_s": 1.0}

    Result.summaries = summaries
    monkeypatch.setattr(partwarp.demo, "run_demo", lambda *a, **k: Result)
    assert main(["demo", "--n", "1", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(table + "\n") and "| method |" not in out
