"""What the benchmark's four cameras see of a scene, given alike to the demonstration and to
every method of a trial."""

from __future__ import annotations

import numpy as np

from partwarp.bench.config import BenchConfig
from partwarp.sim.cameras import observe, rndf_cameras
from partwarp.sim.world import World
from partwarp.tasks import Scene


def observe_scene(world: World, scene: Scene, config: BenchConfig, rng: np.random.Generator
                  ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray],
                             tuple[tuple[float, float, float], ...]]:
    """The scene's child and parent clouds as the four cameras see them at their start poses,
    and the cameras' positions if the methods are to know them (``config.viewpoints``)."""
    world.reset()
    bodies = [world.spawn(scene.child, scene.child_pose, fixed=True),
              world.spawn(scene.parent, scene.parent_pose, fixed=True)]
    cameras = rndf_cameras(config.resolution)
    child_clouds, parent_clouds = observe(world, cameras, bodies, rng, config.depth_noise_m,
                                          config.drop)
    views = tuple(tuple(c.position.tolist()) for c in cameras) if config.viewpoints else ()
    return child_clouds, parent_clouds, views
