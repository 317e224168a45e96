"""A demonstration: where a child object A started, where the parent B stood, and how A moved.

File format (``partwarp.demonstration``, version 1): one ``.npz`` without pickled objects,
holding ``child/<part>`` and ``parent/<part>`` (n, 3) float64 start clouds (world frame,
metres), ``transform`` (4, 4) float64 (A's start -> final pose, ``x_final = T @ x_start``),
optionally ``viewpoints`` (k, 3) float64 (world positions of the cameras that made the clouds)
and ``meta``: a JSON string ``{"format", "version", "child_category", "parent_category",
"approach", "info"}``. :func:`load_rndf` imports the relational-NDF demonstration files.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from partwarp.fileformat import FormatError, read_npz, write_npz
from partwarp.geometry import check_points, check_pose, invert_pose, make_pose, rotation_angle
from partwarp.observation import Observation, as_viewpoints, no_viewpoints

FORMAT_NAME = "partwarp.demonstration"
FORMAT_VERSION = 1
MIN_MOTION_M = 1e-4  # a "demonstration" that moves A less than this (m, or rad) shows nothing
DOWN = (0.0, 0.0, -1.0)


class DemonstrationFileError(FormatError):
    """A demonstration file that cannot be read: corrupt, foreign, or from a newer version."""


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstration of placing child A relative to parent B.

    ``child`` / ``parent``: part name -> (n, 3) start clouds in the world frame; ``transform``
    (4, 4): moves A from its start to its final pose; ``approach`` (3,): unit direction A moves
    in during the last centimetres (world frame; default straight down), used for the
    pre-placement pose; ``viewpoints``: positions (world) of the cameras that saw the clouds,
    if known (empty for complete clouds or unknown cameras): learning then fits the
    demonstration as transfers fit new objects, with the free-space term, so that both fits
    err alike on what the cameras could not see; ``info``: JSON-friendly notes (source file,
    object parameters).
    """

    child_category: str
    parent_category: str
    child: Mapping[str, np.ndarray]
    parent: Mapping[str, np.ndarray]
    transform: np.ndarray
    approach: tuple[float, float, float] = DOWN
    info: Mapping[str, Any] = field(default_factory=dict)
    viewpoints: np.ndarray = field(default_factory=no_viewpoints)

    def __post_init__(self) -> None:
        for side, clouds in (("child", self.child), ("parent", self.parent)):
            if not clouds:
                raise ValueError(f"the demonstration's {side} has no part clouds")
            for name, cloud in clouds.items():
                check_points(cloud, f"{side} part {name!r}")
        T = check_pose(self.transform, "demonstration transform")
        if (np.linalg.norm(T[:3, 3]) < MIN_MOTION_M
                and rotation_angle(np.eye(3), T[:3, :3]) < MIN_MOTION_M):
            raise ValueError("the demonstration transform is the identity: the child never moved, "
                             "so it shows no placement")
        a = np.asarray(self.approach, dtype=np.float64)
        if a.shape != (3,) or not np.isclose(np.linalg.norm(a), 1.0, atol=1e-6):
            raise ValueError(f"approach must be a unit 3-vector, got {self.approach!r}")
        object.__setattr__(self, "viewpoints", as_viewpoints(self.viewpoints))

    def observations(self) -> tuple[Observation, Observation]:
        """The child and the parent at their start poses, as the cameras saw them."""
        return (Observation(self.child, self.viewpoints),
                Observation(self.parent, self.viewpoints))

    def save(self, path: str | Path) -> Path:
        """Write the ``.npz`` file (format in the module docstring)."""
        path = Path(path)
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION,
                "child_category": self.child_category, "parent_category": self.parent_category,
                "approach": [float(v) for v in self.approach], "info": dict(self.info)}
        arrays = {"transform": np.asarray(self.transform, np.float64),
                  **{f"child/{n}": np.asarray(c, np.float64) for n, c in self.child.items()},
                  **{f"parent/{n}": np.asarray(c, np.float64) for n, c in self.parent.items()}}
        if len(self.viewpoints):
            arrays["viewpoints"] = np.asarray(self.viewpoints, np.float64)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_npz(path, meta, arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Demonstration:
        """Read a file written by :meth:`save`; DemonstrationFileError says what is wrong."""
        meta, arrays = read_npz(path, FORMAT_NAME, FORMAT_VERSION, error=DemonstrationFileError)
        clouds: dict[str, dict[str, np.ndarray]] = {"child": {}, "parent": {}}
        for key, value in arrays.items():
            side, _, part = key.partition("/")
            if side in clouds:
                clouds[side][part] = value
        try:
            return cls(meta["child_category"], meta["parent_category"], clouds["child"],
                       clouds["parent"], arrays["transform"], tuple(meta["approach"]),
                       meta.get("info", {}), arrays.get("viewpoints", no_viewpoints()))
        except (KeyError, ValueError) as exc:
            raise DemonstrationFileError(f"{path}: not a valid demonstration ({exc})") from exc


def pose_from_position_quaternion(pose: np.ndarray) -> np.ndarray:
    """(4, 4) pose from a 7-vector: position (x, y, z) then quaternion (x, y, z, w)."""
    p = np.asarray(pose, dtype=np.float64).reshape(-1)
    if p.shape != (7,):
        raise ValueError(f"a position + xyzw quaternion pose has 7 numbers, got {p.size}")
    return make_pose(Rotation.from_quat(p[3:]), p[:3])


def segment_cloud(cloud: np.ndarray, category: str) -> dict[str, np.ndarray]:
    """An unsegmented upright cloud as part -> points: the category's segmenter, or one part."""
    from partwarp.objects import get_family
    from partwarp.objects.segment import SEGMENTERS, segment_points

    if category in SEGMENTERS:
        return segment_points(cloud, category)
    parts = get_family(category).part_names
    if len(parts) != 1:
        raise ValueError(f"{category} has parts {parts} but no segmenter; give segmented clouds")
    return {parts[0]: check_points(cloud, f"{category} cloud")}


def load_rndf(path: str | Path, child_category: str, parent_category: str,
              approach: tuple[float, float, float] = DOWN) -> Demonstration:
    """Import a relational-NDF demonstration ``.npz``.

    Reads ``multi_obj_start_pcd`` (start clouds), ``multi_obj_start_obj_pose`` and
    ``multi_obj_final_obj_pose`` (position + xyzw quaternion), each a dict keyed ``parent`` /
    ``child``; ``multi_obj_final_pcd`` is not needed (it is the start cloud moved). These
    entries are pickled Python dicts, so this function loads with ``allow_pickle=True``: only
    import files from a source you trust. The unsegmented clouds go through the category's
    segmenter (:func:`segment_cloud`).
    """
    try:
        with np.load(path, allow_pickle=True) as data:  # R-NDF stores dicts as object arrays
            entries = {k: data[k].item() for k in ("multi_obj_start_pcd",
                                                    "multi_obj_start_obj_pose",
                                                    "multi_obj_final_obj_pose")}
    except (OSError, ValueError, EOFError, KeyError) as exc:
        raise DemonstrationFileError(f"{path}: not an R-NDF demonstration ({exc})") from exc
    try:
        clouds = entries["multi_obj_start_pcd"]
        start = pose_from_position_quaternion(entries["multi_obj_start_obj_pose"]["child"])
        final = pose_from_position_quaternion(entries["multi_obj_final_obj_pose"]["child"])
        child, parent = clouds["child"], clouds["parent"]
    except (KeyError, TypeError, ValueError) as exc:
        raise DemonstrationFileError(f"{path}: R-NDF entries are malformed ({exc})") from exc
    return Demonstration(child_category, parent_category, segment_cloud(child, child_category),
                         segment_cloud(parent, parent_category), final @ invert_pose(start),
                         approach, {"source": str(path), "format": "rndf"})
