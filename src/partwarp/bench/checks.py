"""The simulator's verdict on a placement, by the task's kind of check."""

from __future__ import annotations

import numpy as np

from partwarp.bench.pour import check_pour
from partwarp.bench.success import Outcome, check_placement
from partwarp.sim.world import World
from partwarp.tasks import Scene, Task

CHECKS = {"hold": check_placement, "pour": check_pour}


def check(world: World, task: Task, scene: Scene, placement: np.ndarray) -> Outcome:
    """Judge ``placement`` (4, 4; child start -> placed) as ``task.check`` says."""
    return CHECKS[task.check](world, task, scene, placement)
