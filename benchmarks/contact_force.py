"""How the first-step contact force of the success check grows with overlap, per task.

Oracle placements on built-in `train` scenes are pushed into the parent by a few millimetres
(the mug up, into the peg; the bowl down, into the rim); for each shift the table gives the
child's mass, the deepest penetration at placement and the summed normal force after one step,
and the verdicts of our check (penetration <= 2 mm and force <= 50 N) and of the paper's
(force alone). It is why the benchmark reports both (docs/benchmark.md).

    python benchmarks/contact_force.py --scenes 3 --out benchmarks/results/contact_force.md
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from partwarp.bench import check_placement, oracle_placement
from partwarp.bench.success import MAX_NORMAL_FORCE_N, MAX_PENETRATION_M
from partwarp.geometry import make_pose
from partwarp.objects import get_family
from partwarp.sim.world import World
from partwarp.tasks import get_task, sample_scene

sys.path.insert(0, str(Path(__file__).parent))
from common import header, write_lines  # noqa: E402

SHIFTS_MM = (0, 2, 4, 8, 12)


def _into_parent(task_name: str, scene) -> np.ndarray:
    """Unit direction that pushes the placed child into its parent."""
    if task_name == "bowl-on-mug":
        return np.array([0.0, 0.0, -1.0])
    rack = scene.parent.transformed(scene.parent_pose)
    axis = rack.frames["peg_tip"][:3, 3] - rack.frames["peg_base"][:3, 3]
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis / (axis @ axis)
    return up / np.linalg.norm(up)  # the hung mug's cup wall moves up into the peg


def _mass(world: World, body: int) -> float:
    import pybullet as pb

    links = range(-1, pb.getNumJoints(body, physicsClientId=world.client))
    return sum(pb.getDynamicsInfo(body, link, physicsClientId=world.client)[0] for link in links)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=3)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    lines = header("First-step contact force against overlap", argv)
    lines += [f"Our check: penetration <= {MAX_PENETRATION_M * 1e3:.0f} mm and force <= "
              f"{MAX_NORMAL_FORCE_N:.0f} N; the paper's: the force alone.", "",
              "| task | scene | child mass (kg) | shift (mm) | penetration (mm) | force (N) | "
              "ours | paper's |", "|---|---|---|---|---|---|---|---|"]
    with World() as world:
        for task_name in ("mug-on-rack", "bowl-on-mug"):
            task = get_task(task_name)
            for i in range(args.scenes):
                rng = np.random.default_rng([2, i])
                scene = sample_scene(get_family(task.child).sample("train", rng),
                                     get_family(task.parent).sample("train", rng), rng)
                placement = oracle_placement(world, task, scene)
                direction = _into_parent(task_name, scene)
                for mm in SHIFTS_MM:
                    outcome = check_placement(world, task, scene,
                                              make_pose(None, direction * mm / 1e3) @ placement)
                    world.reset()
                    mass = _mass(world, world.spawn(scene.child, scene.child_pose).body_id)
                    lines.append(
                        f"| {task_name} | {i} | {mass:.3f} | {mm} | "
                        f"{outcome.penetration_m * 1e3:.1f} | {outcome.normal_force_n:.1f} | "
                        f"{outcome.failure or 'success'} | {outcome.paper_failure or 'success'} |")
    write_lines(args.out, lines)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
