"""Tasks: one registry with a clear error for an unknown name, importable without the
simulator (pybullet is an optional extra)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from partwarp.tasks import TASKS, get_task


def test_unknown_task_names_the_choices():
    with pytest.raises(ValueError, match=r"unknown task 'mug-on-table'; choose from "
                       r"\['bowl-on-mug', 'mug-on-rack', 'teapot-over-mug', "
                       r"'watering-can-over-mug'\]"):
        get_task("mug-on-table")
    assert all(get_task(name).name == name for name in TASKS)


def test_tasks_import_without_pybullet():
    code = "import sys; sys.modules['pybullet'] = None; import partwarp.tasks"  # blocks pybullet
    subprocess.run([sys.executable, "-c", code], check=True)
