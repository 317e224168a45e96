"""README's command-line section runs as written, in order, in an empty folder."""

from __future__ import annotations

import os
import re
import resource
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

import partwarp

SRC = Path(partwarp.__file__).parent.parent
README = SRC.parent / "README.md"
SECTION = "## Command line"
BUDGET_S = 180  # issue 18: the section runs in under 3 minutes (on 2 cores)


def readme_commands() -> list[str]:
    """The commands of the bash block under README's command-line heading: continued lines
    joined, comments and blank lines left out."""
    text = README.read_text()
    section = text[text.index(SECTION + "\n"):]
    block = re.search(r"```bash\n(.*?)```", section, re.S)
    assert block, f"no bash block under {SECTION!r} in README.md"
    lines = block.group(1).replace("\\\n", " ").splitlines()
    commands = [shlex.join(shlex.split(line, comments=True)) for line in lines]
    return [c for c in commands if c]


def test_the_section_is_found_and_holds_only_partwarp_commands():
    commands = readme_commands()
    assert len(commands) >= 10
    assert all(c.startswith("partwarp ") for c in commands), commands


def _cpu_s() -> float:
    """User + system seconds of the finished child processes."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


@pytest.mark.slow
def test_readme_commands_run_verbatim_in_an_empty_folder(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(SRC), "PARTWARP_CACHE": str(tmp_path / "cache")}
    # `partwarp` is this interpreter's package, whether or not the console script is installed
    prelude = f'partwarp() {{ {shlex.quote(sys.executable)} -m partwarp "$@"; }}\n'
    start = _cpu_s()
    for command in readme_commands():
        done = subprocess.run(["bash", "-c", prelude + command], cwd=work, env=env,
                              capture_output=True, text=True, timeout=BUDGET_S)
        assert done.returncode == 0, f"{command}\n{done.stdout}\n{done.stderr}"
        assert "pybullet build time" not in done.stdout + done.stderr, command
    # CPU time, not wall time: a machine shared with other work must not fail the budget
    assert _cpu_s() - start < BUDGET_S
    # the cameras README gives `skill transfer` are those `objects observe` saw with
    cameras = re.findall(r"--camera (\S+)", " ".join(readme_commands()))
    assert cameras == (work / "clouds" / "cameras.txt").read_text().split()
