"""What the benchmark's four cameras see of a scene, given alike to the demonstration and to
every method of a trial.

``BenchConfig.segmentation`` says where the part labels come from: ``truth``, the simulator's
per-link labels (a perfect segmenter); ``models`` or ``prompts``, perception from the rendered
RGB-D frames alone (:mod:`partwarp.perception`; the prompts placed from the true masks of one
camera, as a user would click), scored against the truth.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from partwarp.bench.config import BenchConfig
from partwarp.category import CategoryModel
from partwarp.observation import Observation
from partwarp.perception import Frame, save_frames
from partwarp.perception.perceive import Perception, Score, perceive, score, true_clouds
from partwarp.perception.prompts import Prompts, best_prompt_frame, click_prompts
from partwarp.sim.cameras import observe, render_frame, rndf_cameras
from partwarp.sim.world import World
from partwarp.tasks import Scene

CLICKS = 3  # automatic prompts per part (the paper's users gave 2-5)


@dataclass(frozen=True, eq=False)
class Seen:
    """The child and the parent as the methods get them; with perception, its ``score``
    against the truth, the seconds it took, and ``truth``: the same points of the child and
    of the parent grouped by their true parts (:func:`partwarp.perception.perceive.true_clouds`)."""

    child: Observation
    parent: Observation
    score: Score | None = None
    perceive_s: float | None = None
    truth: tuple[Observation, Observation] | None = None


def observe_scene(world: World, scene: Scene, config: BenchConfig, rng: np.random.Generator,
                  models: Mapping[str, CategoryModel] | None = None,
                  frames_to: Path | None = None) -> Seen:
    """The scene's child and parent as the four cameras see them at their start poses, with the
    cameras' positions if the methods are to know them (``config.viewpoints``). ``models``:
    category -> model, for ``segmentation="models"``; ``frames_to``: a folder to save the
    rendered frames in (the frames format, :mod:`partwarp.perception.frames`)."""
    world.reset()
    bodies = {"child": world.spawn(scene.child, scene.child_pose, fixed=True),
              "parent": world.spawn(scene.parent, scene.parent_pose, fixed=True)}
    cameras = rndf_cameras(config.resolution)
    frames = None
    if frames_to is not None or config.segmentation != "truth":
        frames = [_noisy(render_frame(world, c, bodies, f"cam{i}"), config, rng)
                  for i, c in enumerate(cameras)]
        if frames_to is not None:
            save_frames(frames_to, frames, overwrite=True)
    if config.segmentation == "truth" or frames is None:
        child, parent = observe(world, cameras, list(bodies.values()), rng,
                                depth_noise_m=config.depth_noise_m, drop=config.drop)
        seen = Seen(child, parent)
    else:
        perception = _perceive(frames, scene, config, rng, models)
        truth = true_clouds(perception, frames)
        seen = Seen(perception.observation("child"), perception.observation("parent"),
                    score(perception, frames, _parts(scene)), perception.seconds,
                    (truth["child"], truth["parent"]))
    if not config.viewpoints:
        return dataclasses.replace(seen, child=seen.child.without_viewpoints(),
                                   parent=seen.parent.without_viewpoints())
    return seen


def _perceive(frames: list[Frame], scene: Scene, config: BenchConfig, rng: np.random.Generator,
              models: Mapping[str, CategoryModel] | None) -> Perception:
    if config.segmentation == "prompts":
        return perceive(frames, prompts=_click(frames, scene, rng), rng=rng)
    categories = {"child": scene.child.category, "parent": scene.parent.category}
    if models is None or any(c not in models for c in categories.values()):
        raise ValueError(f"segmentation {config.segmentation!r} needs models of "
                         f"{sorted(categories.values())}")
    modes = {"child": config.pose_mode, "parent": "upright"}
    return perceive(frames, {r: models[c] for r, c in categories.items()}, modes=modes, rng=rng)


def _click(frames: list[Frame], scene: Scene, rng: np.random.Generator) -> Prompts:
    """Prompts as a user would click them on the frame showing the objects' parts best:
    ``CLICKS`` pixels inside each part's true mask (a part that frame does not show gets none:
    it comes out missing)."""
    parts = _parts(scene)
    best = best_prompt_frame(frames, parts)
    return Prompts(frames[best].name, {name: click_prompts(frames[best], name, names, CLICKS, rng)
                                       for name, names in parts.items()})


def _parts(scene: Scene) -> dict[str, list[str]]:
    """Object name -> its parts, as perception names the scene's objects."""
    return {"child": list(scene.child.parts), "parent": list(scene.parent.parts)}


def _noisy(frame: Frame, config: BenchConfig, rng: np.random.Generator) -> Frame:
    """``frame`` with the run's depth noise (along each camera ray) and dropped pixels."""
    if config.depth_noise_m == 0 and config.drop == 0:
        return frame
    depth = frame.depth.copy()
    seen = depth > 0
    rays = np.linalg.norm(frame.world_points()[seen] - frame.position, axis=1)
    # a ray's length changes by the noise, its depth (camera z) in proportion
    depth[seen] += rng.normal(0.0, config.depth_noise_m, seen.sum()) * depth[seen] / rays
    depth[seen & (rng.random(depth.shape) < config.drop)] = 0.0
    return dataclasses.replace(frame, depth=np.maximum(depth, 0.0))
