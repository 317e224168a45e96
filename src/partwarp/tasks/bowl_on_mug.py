"""Bowl on mug: the bowl resting on the mug's rim. The mug is released during the hold check (a
free body on the table), as in R-NDF's "remove the parent's hold", so a bowl that tips the mug
fails.

Expert: the bowl's axis on the mug's axis, its outside resting on the rim. Approach: straight
down. Offset: the rim's centre to the bowl's axis.
"""

from __future__ import annotations

import numpy as np

from partwarp.geometry import line_distance, make_pose, transform_points
from partwarp.objects.base import PartObject
from partwarp.tasks.base import CLEARANCE_M, Task, upwards


def bowl_on_mug_pose(bowl: PartObject, mug: PartObject) -> np.ndarray:
    """(4, 4) world pose of ``bowl`` (object frame) resting centred on ``mug`` (world, upright):
    the bowl's axis (through its ``rim`` frame, vertical) on the mug's rim centre."""
    rim = mug.frames["rim"][:3, 3]
    axis = bowl.frames["rim"][:2, 3]
    v = bowl.parts["bowl"].mesh.vertices
    r = np.linalg.norm(v[:, :2] - axis, axis=1)
    wide = r >= mug.sizes["rim_radius"]
    # the lowest height at which the bowl is as wide as the rim: it rests there
    height = float(v[wide, 2].min()) if wide.any() else 0.0
    return make_pose(None, rim - [axis[0], axis[1], height])


def bowl_wider_than_rim(bowl: PartObject, mug: PartObject) -> bool:
    """The bowl's outside is wider than the mug's rim, so it can rest on it."""
    return bowl.sizes["outer_radius"] >= mug.sizes["rim_radius"] + CLEARANCE_M


def rim_to_bowl_axis(bowl: PartObject, bowl_pose: np.ndarray, mug: PartObject,
                     mug_pose: np.ndarray) -> float:
    """Distance (m) of the mug's rim centre from the placed bowl's axis."""
    rim = (mug_pose @ mug.frames["rim"])[:3, 3]
    axis = bowl.frames["rim"]
    through = transform_points(bowl_pose, np.array([[axis[0, 3], axis[1, 3], 0.0]]))[0]
    return float(line_distance(rim[None], through, bowl_pose[:3, :3] @ axis[:3, 2])[0])


TASK = Task("bowl-on-mug", "bowl", "mug", bowl_on_mug_pose, upwards,
            (("rim", "outer_radius"), ("rim", "rim_radius")), parent_fixed=False,
            solvable=bowl_wider_than_rim, offset=rim_to_bowl_axis)
