"""The placement tasks, one module each (the two pouring tasks share one), and the random
scenes they are tried on."""

from partwarp.tasks import bowl_on_mug, mug_on_rack, pouring
from partwarp.tasks.base import Scene, Task, sample_scene

TASKS: dict[str, Task] = {t.name: t for t in (mug_on_rack.TASK, bowl_on_mug.TASK,
                                              pouring.TEAPOT_TASK, pouring.WATERING_CAN_TASK)}


def get_task(name: str) -> Task:
    """The task called ``name`` (a key of :data:`TASKS`)."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; choose from {sorted(TASKS)}")
    return TASKS[name]


__all__ = ["TASKS", "Scene", "Task", "get_task", "sample_scene"]
