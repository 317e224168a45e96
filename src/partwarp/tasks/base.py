"""What a placement task is, and the random scenes every task is tried on (R-NDF protocol
ranges, docs/anchors.md).

Scenes: both objects upright on the table with a uniform random yaw, the parent at
x ~ U[0.4, 0.5], y ~ U[0.075, 0.2], the child at x ~ U[0.4, 0.5], y ~ U[-0.3, -0.2]. In the
``any`` pose variant the child is also tilted about a random horizontal axis by up to
``MAX_TILT_DEG`` and held in the air (a static body) with its lowest point ``HOLD_CLEARANCE_M``
above the table.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from partwarp.conventions import Mode
from partwarp.geometry import invert_pose, make_pose, transform_points, yaw_matrix
from partwarp.objects.base import PartObject
from partwarp.sim.world import TABLE_Z  # a constant: importing it needs no pybullet
from partwarp.skill.demonstration import Demonstration
from partwarp.skill.interaction import DELTA_M
from partwarp.skill.part_map import PartMap

X_RANGE = (0.4, 0.5)
PARENT_Y_RANGE = (0.075, 0.2)
CHILD_Y_RANGE = (-0.3, -0.2)
MAX_TILT_DEG = 60.0
HOLD_CLEARANCE_M = 0.05
CLEARANCE_M = 0.002  # room a solvable pair leaves between the parts that must pass each other


@dataclass(frozen=True)
class Task:
    """One placement task: child on parent.

    ``expert_pose(child, posed_parent)``: (4, 4) world pose of the child (object frame) placed
    on the parent already moved to its world pose; ``clearing(posed_parent)``: (k, 3) unit
    directions in which a small move may free a child that the expert's pose leaves touching
    the parent, the first being the reverse approach (the way it came);
    ``needs``: the names of the task frames and sizes that the expert, ``solvable`` and
    ``offset`` read, on the child and on the parent (objects without them get no oracle);
    ``parent_fixed``: the parent is static during the hold check; ``solvable(child, parent)``:
    whether the pair can be done at all (built-in test pairs that cannot are redrawn);
    ``offset(child, child_pose, parent, parent_pose)``: how far (m) a placement is from the
    task's ideal, finer than success; ``check``: how success is judged in the simulator
    (``"hold"``: the child must rest on the parent, :mod:`partwarp.bench.success`; ``"pour"``:
    liquid poured from the placed child must land in the parent, :mod:`partwarp.bench.pour`);
    ``learn_child``: the category whose demonstrations teach the skill, when it is not the
    child's (cross-category transfer), with ``part_map``: that category's part -> the child's
    part (parts without a counterpart take no part in the transfer; the benchmark retargets
    the skills onto the child's own category models, :mod:`partwarp.skill.retarget`).
    """

    name: str
    child: str
    parent: str
    expert_pose: Callable[[PartObject, PartObject], np.ndarray]
    clearing: Callable[[PartObject], np.ndarray]
    needs: tuple[tuple[str, ...], tuple[str, ...]]
    parent_fixed: bool
    solvable: Callable[[PartObject, PartObject], bool]
    offset: Callable[[PartObject, np.ndarray, PartObject, np.ndarray], float]
    check: str = "hold"
    interaction_m: float = DELTA_M
    learn_child: str | None = None
    part_map: PartMap | None = None

    @property
    def teacher(self) -> str:
        """The category the skill is demonstrated and learned on."""
        return self.learn_child or self.child

    @property
    def trained(self) -> tuple[str, ...]:
        """The categories a lesson trains models of: the teacher's and the parent's, and for
        cross-category transfer the child's own (the skills are retargeted onto them)."""
        return (self.teacher, self.parent, *((self.child,) if self.part_map else ()))

    def has_frames(self, child: PartObject, parent: PartObject) -> bool:
        """Whether the expert can place ``child`` on ``parent`` (both carry the task frames and
        sizes it needs), so that there is an oracle, a solvable check and an offset."""
        return not self.missing(child, parent)

    def missing(self, child: PartObject, parent: PartObject) -> list[str]:
        """The frames and sizes of :attr:`needs` that ``child`` or ``parent`` lacks, each as
        ``"<category> <name>"``."""
        return [f"{obj.category} {name}" for obj, role in ((child, "child"), (parent, "parent"))
                for name in self.lacking(obj, role)]

    def lacking(self, obj: PartObject, role: str) -> list[str]:
        """The frames and sizes of :attr:`needs` that ``obj`` lacks as the task's ``role``
        (``"child"`` or ``"parent"``)."""
        names = self.needs[("child", "parent").index(role)]
        return [name for name in names if name not in obj.frames and name not in obj.sizes]

    def approach(self, posed_parent: PartObject) -> np.ndarray:
        """(3,) unit direction the child moves in at the end of the expert's placement."""
        return -self.clearing(posed_parent)[0]

    def demonstrate(self, child: PartObject, parent: PartObject, child_start: np.ndarray,
                    parent_pose: np.ndarray, rng: np.random.Generator, *,
                    n_points: int = 1500) -> Demonstration:
        """The expert placing ``child`` (from world pose ``child_start``) on ``parent`` (at
        ``parent_pose``), pure geometry: complete surface samples of the posed parts."""
        posed_parent = parent.transformed(parent_pose)
        final = self.expert_pose(child, posed_parent)
        clouds = child.sample_part_points(n_points, rng)
        return Demonstration(child.category, posed_parent.category,
                             {n: transform_points(child_start, c) for n, c in clouds.items()},
                             posed_parent.sample_part_points(n_points, rng),
                             final @ invert_pose(child_start), tuple(self.approach(posed_parent)),
                             {"expert": True, "child": child.params,
                              "parent": posed_parent.params})


def surface_samples(mesh: trimesh.Trimesh, n: int) -> np.ndarray:
    """(n, 3) fixed surface samples of ``mesh``: an expert's pose from them is the same for the
    same mesh every time."""
    return trimesh.sample.sample_surface(mesh, n, seed=0)[0]


def upwards(_: PartObject) -> np.ndarray:
    """(1, 3) clearing directions of a child that comes away from its parent upwards (a bowl
    off a mug, a vessel held over one)."""
    return np.array([[0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Scene:
    """A trial's objects (object frames) and their start poses (4, 4; object -> world)."""

    child: PartObject
    parent: PartObject
    child_pose: np.ndarray
    parent_pose: np.ndarray


def sample_scene(child: PartObject, parent: PartObject, rng: np.random.Generator,
                 pose_mode: Mode = "upright") -> Scene:
    """Random start poses for ``child`` and ``parent`` (ranges in the module docstring)."""
    parent_pose = _on_table(rng, PARENT_Y_RANGE)
    child_pose = _on_table(rng, CHILD_Y_RANGE)
    if pose_mode == "any":
        axis_angle = rng.uniform(0, 2 * np.pi)
        tilt = Rotation.from_rotvec(np.radians(rng.uniform(0, MAX_TILT_DEG))
                                    * np.array([np.cos(axis_angle), np.sin(axis_angle), 0.0]))
        child_pose = make_pose(tilt.as_matrix() @ child_pose[:3, :3], child_pose[:3, 3])
        lowest = transform_points(child_pose, child.mesh().vertices)[:, 2].min()
        child_pose[2, 3] += TABLE_Z + HOLD_CLEARANCE_M - lowest
    elif pose_mode != "upright":
        raise ValueError(f"pose mode must be 'upright' or 'any', got {pose_mode!r}")
    return Scene(child, parent, child_pose, parent_pose)


def _on_table(rng: np.random.Generator, y_range: tuple[float, float]) -> np.ndarray:
    """(4, 4) upright pose with a random yaw, base on the table."""
    return make_pose(yaw_matrix(rng.uniform(-np.pi, np.pi)),
                     [rng.uniform(*X_RANGE), rng.uniform(*y_range), TABLE_Z])
