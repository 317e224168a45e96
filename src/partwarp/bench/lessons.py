"""Preparing a benchmark run: one lesson per demonstration, each learned from its own draw.

A lesson is what one demonstration teaches: its training objects are drawn, the category
models trained on them, the expert's demonstration recorded on a random scene (on the first
training pair; checked in the simulator) and one skill learned per method. Lesson ``d`` draws
everything from its own seed ``[seed, LESSON_STREAM, d]`` (its training objects from
``[seed, LESSON_STREAM, d, i]``), apart from the trials' streams ``[seed, i]``: the lessons of
a run with ``demos = K`` are the first K of any longer run's, and no trial's test objects repeat
a training draw. A method whose recipe trains its models otherwise (:func:`model_recipe`: IW's
on 10 objects, its whole-object model with dense CPD) gets models of its own, trained on the
first ``n`` of the same series from the stream ``[seed, LESSON_STREAM, d, MODELS_STREAM, n]``:
the run's own models, demonstration and other skills are what they are without it. A
cross-category task (one with a part map: watering cans taught by teapots) then trains the
child's own category models too, from the lesson's stream after its skills, and retargets
every skill onto them (:mod:`partwarp.skill.retarget`).
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import sys
from collections.abc import Callable, Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from partwarp.bench.checks import check
from partwarp.bench.config import BenchConfig, stream_key
from partwarp.bench.observe import observe_scene
from partwarp.bench.oracle import expert_demonstration
from partwarp.category import CategoryModel, train_category
from partwarp.objects import get_family
from partwarp.objects.base import PartObject
from partwarp.sim.world import World
from partwarp.skill import Demonstration, Skill, learn_skill
from partwarp.skill.method import get_method
from partwarp.skill.retarget import retarget
from partwarp.tasks import Scene, Task, get_task, sample_scene

LESSON_STREAM = stream_key("lesson")
MODELS_STREAM = stream_key("models")

Trainer = Callable[..., CategoryModel]
"""Makes a category model: ``trainer(objects, rng, **train_options)``, like
:func:`partwarp.category.train_category`."""


@dataclass(frozen=True, eq=False)
class Lesson:
    """One demonstration and what was learned from it: ``index`` in the run, the ``seed``
    entropy it was drawn from, the demonstration, its scene, one skill per method, and the
    run's own category models (category -> model; perception uses them)."""

    index: int
    seed: tuple[int, ...]
    demo: Demonstration
    scene: Scene
    skills: Mapping[str, Skill]
    models: Mapping[str, CategoryModel] = field(default_factory=dict)

    def decisions(self) -> dict[str, dict[str, Any]]:
        """Method -> what its skill decided from the demonstration (JSON-friendly)."""
        return {m: {"settle": s.settle, "relations": [list(p) for p in s.relations],
                    "weights": [round(w, 3) for w in s.weights]}
                for m, s in self.skills.items()}


@dataclass(frozen=True, eq=False)
class Bench:
    """Everything a worker needs: the config, the lessons (one per demonstration) and the test
    objects given by the user (category -> objects; built-in families are sampled instead);
    ``frames_to``: a folder the trials save their rendered RGB-D frames in, or None."""

    config: BenchConfig
    task: Task
    lessons: tuple[Lesson, ...]
    test_objects: Mapping[str, Sequence[PartObject]] = field(default_factory=dict)
    frames_to: Path | None = None

    def lesson(self, trial: int) -> Lesson:
        """The lesson whose skills trial ``trial`` uses."""
        return self.lessons[self.config.demo_of(trial)]


def prepare(config: BenchConfig, train_objects: Mapping[str, Sequence[PartObject]] | None = None,
            test_objects: Mapping[str, Sequence[PartObject]] | None = None, *,
            trainer: Trainer = train_category, workers: int = 1, progress: bool = False,
            frames_to: str | Path | None = None, **train_options: Any) -> Bench:
    """Learn ``config.demos`` lessons (module docstring), in ``workers`` processes.

    ``train_objects``: category -> objects replacing the built-in ``train_dist`` draws (the
    first ``n_train`` (or a method's own ``Method.n_train``) are used, by every lesson: then
    the lessons differ in their scenes);
    ``trainer`` makes each category model, child first, from the lesson's rng, which the
    demonstration then goes on drawing from (default :func:`partwarp.category.train_category`;
    :meth:`partwarp.cache.ModelCache.train` reads them from disk instead), with
    ``train_options``. ``frames_to``: a folder for the rendered RGB-D frames, the
    demonstrations' in ``demo_DD`` and the trials' in ``trial_TTTTT`` (the frames format).
    Raises RuntimeError if an expert's demonstration fails the success check.
    """
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    frames_to = None if frames_to is None else Path(frames_to)
    learn = partial(_learn_lesson, config, dict(train_objects or {}), trainer, train_options,
                    frames_to=frames_to)
    task = get_task(config.task)  # a lesson's steps: its category models, demonstration, skills
    models = len(set(task.trained)) * len(model_recipes(config))
    steps = models + 1 + len(config.methods)
    bar = tqdm(total=config.demos * steps, desc=f"{config.task}: learning from demonstrations",
               unit="step", disable=not progress, file=sys.stderr)
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    serial = workers == 1 or config.demos == 1
    lessons: list[Lesson] = []
    with bar, (nullcontext() if serial else mp.get_context(method).Pool(
            min(workers, config.demos), ignore_interrupts)) as pool:
        made = (pool.imap(learn, range(config.demos)) if pool
                else (learn(i, step=bar.update) for i in range(config.demos)))
        for lesson in made:
            lessons.append(lesson)
            bar.update(steps * len(lessons) - bar.n)  # a lesson from the pool: all its steps
    return Bench(config, task, tuple(lessons), dict(test_objects or {}), frames_to)


def ignore_interrupts() -> None:
    """In a pool's worker: leave Ctrl-C to the parent, which stops the pool (else every worker
    prints a traceback)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class Recipe(NamedTuple):
    """How a method's category models are trained."""

    n_train: int  # objects per category
    dense_whole: bool  # the whole-object model's CPD is dense (``train_category``'s)
    cpd_alpha: float | None  # None: ``train_shape_model``'s default


def model_recipe(config: BenchConfig, method: str) -> Recipe:
    """The recipe of ``method``'s models (``Method.n_train``, ``Method.dense_whole``,
    ``Method.cpd_alpha``; the run's ``n_train`` where the method names none)."""
    m = get_method(method)
    return Recipe(m.n_train or config.n_train, m.dense_whole, m.cpd_alpha)


def model_recipes(config: BenchConfig) -> tuple[Recipe, ...]:
    """The recipes of the run's models: the run's own first, then the methods' own."""
    recipes = [Recipe(config.n_train, False, None)] + [model_recipe(config, m)
                                                      for m in config.methods]
    return tuple(dict.fromkeys(recipes))


def _learn_lesson(config: BenchConfig, given: Mapping[str, Sequence[PartObject]],
                  trainer: Trainer, train_options: Mapping[str, Any], index: int, *,
                  frames_to: Path | None = None, step: Callable[[], object] = lambda: None
                  ) -> Lesson:
    """Lesson ``index``; ``step()`` after each of its models, its demonstration and each skill."""
    task = get_task(config.task)
    seed = (config.seed, LESSON_STREAM, index)
    rng = np.random.default_rng(seed)
    # one BLAS thread, as in the trials' workers: the same arithmetic in any process
    with threadpool_limits(1), World() as world:
        recipes = model_recipes(config)
        objects = {n: {c: _drawn(config, given, c, n, seed) for c in (task.teacher, task.parent)}
                   for n, *_ in recipes}
        models: dict[Recipe, dict[str, CategoryModel]] = {}
        for recipe in recipes:  # the run's own first, from the lesson's stream
            own = recipe != recipes[0]
            stream = (np.random.default_rng([*seed, MODELS_STREAM, recipe.n_train]) if own
                      else rng)
            models[recipe] = {}
            for category, objs in objects[recipe.n_train].items():
                models[recipe][category] = trainer(objs, stream, **train_options,
                                                   **_options_of(recipe))
                step()
        child, parent = _demo_objects(task, objects[config.n_train], config, rng)
        scene = sample_scene(child, parent, rng)
        seen = observe_scene(world, scene, config, rng, models[recipes[0]],
                             None if frames_to is None else frames_to / f"demo_{index:02d}")
        demo = expert_demonstration(world, task, scene, seen.child, seen.parent)
        outcome = check(world, task, scene, demo.transform)
        if not outcome.success:
            raise RuntimeError(f"demonstration {index}: the expert's placement fails the success "
                               f"check ({outcome.failure}); pick other training objects")
        step()
        skills = {}
        for m in config.methods:
            trained = models[model_recipe(config, m)]
            skills[m] = learn_skill(demo, trained[task.teacher], trained[task.parent], method=m,
                                    rng=np.random.default_rng([*seed, stream_key(m)]),
                                    mode=config.pose_mode, delta=task.interaction_m)
            step()
        if task.part_map is not None:  # after the demonstration: its draws stay as they were
            for recipe in recipes:
                objs = _drawn(config, given, task.child, recipe.n_train, seed)
                models[recipe][task.child] = trainer(objs, rng, **train_options,
                                                     **_options_of(recipe))
                step()
            skills = {m: retarget(s, models[model_recipe(config, m)][task.child], task.part_map)
                      for m, s in skills.items()}
    return Lesson(index, seed, demo, scene, skills, models[recipes[0]])


def _options_of(recipe: Recipe) -> dict[str, Any]:
    """The trainer's options for a recipe (none for the run's own: its cache keys stay as
    before)."""
    return {**({"dense_whole": True} if recipe.dense_whole else {}),
            **({"alpha": recipe.cpd_alpha} if recipe.cpd_alpha is not None else {})}


def _drawn(config: BenchConfig, given: Mapping[str, Sequence[PartObject]], category: str, n: int,
           seed: tuple[int, ...]) -> list[PartObject]:
    """A lesson's first ``n`` training objects of ``category``: given, or built-in draws."""
    if category in given:
        return list(given[category][:n])
    return get_family(category).sample_many(config.train_dist, n, seed)


def _demo_objects(task: Task, objects: Mapping[str, Sequence[PartObject]], config: BenchConfig,
                  rng: np.random.Generator) -> tuple[PartObject, PartObject]:
    """The first training pair, or built-in ``train_dist`` objects if it lacks task frames."""
    child, parent = objects[task.teacher][0], objects[task.parent][0]
    if task.has_frames(child, parent):
        return child, parent
    return (get_family(task.teacher).sample(config.train_dist, rng),
            get_family(task.parent).sample(config.train_dist, rng))
