"""Mug on rack: the mug's handle hung on the rack's peg; the rack stays fixed (as in R-NDF).

Expert: the mug's handle opening is centred on the rack's peg axis, ``HANG_ALONG`` of the way
from the trunk to the tip, the hole's axis along the peg, and the mug turned about the peg so
that its cup hangs below (handle side up), clear of the peg and the trunk. Approach: along the
peg, from the tip towards the trunk. Offset: the peg's axis to the centre of the handle opening.
"""

from __future__ import annotations

import numpy as np

from partwarp.geometry import line_distance, make_pose, transform_points
from partwarp.objects.base import PartObject
from partwarp.tasks.base import CLEARANCE_M, Task, surface_samples

HANG_ALONG = 0.8
SURFACE_SAMPLES = 5000


def hang_mug_pose(mug: PartObject, rack: PartObject, *, along: float = HANG_ALONG
                  ) -> np.ndarray:
    """(4, 4) world pose of ``mug`` (object frame) hung on ``rack`` (world frame)."""
    base, tip = rack.frames["peg_base"][:3, 3], rack.frames["peg_tip"][:3, 3]
    axis = (tip - base) / np.linalg.norm(tip - base)
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis  # world up, square to the peg
    up /= np.linalg.norm(up)
    # the opening frame's z (the hole's axis) along the peg, its x (handle -> cup) down
    opening = mug.frames["handle_opening"]
    R = np.column_stack([-up, np.cross(up, axis), axis]) @ opening[:3, :3].T
    pose = make_pose(R, base + along * (tip - base) - R @ opening[:3, 3])
    # centre the peg in the real gap between handle and wall (the opening frame sits at the
    # mid-height gap of the untapered loop): move the mug along ``up`` by half the imbalance
    gaps = [line_distance(transform_points(pose, surface_samples(mug.parts[n].mesh,
                                                                 SURFACE_SAMPLES)),
                          base, axis).min() for n in ("handle", "cup")]
    return make_pose(None, 0.5 * (gaps[1] - gaps[0]) * up) @ pose


def peg_directions(rack: PartObject) -> np.ndarray:
    """(3, 3): along the peg towards its tip (a hung mug comes off that way), then up and down
    square to the peg (the peg sits between handle and cup wall: one of them may touch it)."""
    axis = rack.frames["peg_tip"][:3, 3] - rack.frames["peg_base"][:3, 3]
    axis /= np.linalg.norm(axis)
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis
    up /= np.linalg.norm(up)
    return np.stack([axis, up, -up])


def peg_fits_handle(mug: PartObject, rack: PartObject) -> bool:
    """The peg passes through the handle's hole with 2 mm to spare on every side."""
    needed = 2 * (rack.sizes["peg_radius"] + CLEARANCE_M)
    return min(mug.sizes["handle_opening_width"], mug.sizes["handle_opening_height"]) >= needed


def peg_to_opening(mug: PartObject, mug_pose: np.ndarray, rack: PartObject,
                   rack_pose: np.ndarray) -> float:
    """Distance (m) of the placed handle opening's centre from the peg's axis."""
    opening = (mug_pose @ mug.frames["handle_opening"])[:3, 3]
    base, tip = ((rack_pose @ rack.frames[f])[:3, 3] for f in ("peg_base", "peg_tip"))
    return float(line_distance(opening[None], base, (tip - base) / np.linalg.norm(tip - base))[0])


TASK = Task("mug-on-rack", "mug", "rack", hang_mug_pose, peg_directions,
            (("handle_opening", "handle_opening_width", "handle_opening_height"),
             ("peg_base", "peg_tip", "peg_radius")), parent_fixed=True,
            solvable=peg_fits_handle, offset=peg_to_opening)
