"""What the benchmark's four cameras see of a scene, given alike to the demonstration and to
every method of a trial."""

from __future__ import annotations

import numpy as np

from partwarp.bench.config import BenchConfig
from partwarp.observation import Observation
from partwarp.sim.cameras import observe, rndf_cameras
from partwarp.sim.world import World
from partwarp.tasks import Scene


def observe_scene(world: World, scene: Scene, config: BenchConfig, rng: np.random.Generator
                  ) -> tuple[Observation, Observation]:
    """The scene's child and parent as the four cameras see them at their start poses, with the
    cameras' positions if the methods are to know them (``config.viewpoints``)."""
    world.reset()
    bodies = [world.spawn(scene.child, scene.child_pose, fixed=True),
              world.spawn(scene.parent, scene.parent_pose, fixed=True)]
    child, parent = observe(world, rndf_cameras(config.resolution), bodies, rng,
                            depth_noise_m=config.depth_noise_m, drop=config.drop)
    if not config.viewpoints:
        return child.without_viewpoints(), parent.without_viewpoints()
    return child, parent
