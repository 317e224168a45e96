"""Scripted demonstrations from the objects' task frames (pure geometry, no simulator).

Objects are given in their object frames with world poses; the demonstration's clouds are
surface samples of the posed parts.

- :func:`hang_mug`: the mug's handle opening is centred on the rack's peg axis, ``along`` of
  the way from the trunk to the tip, the hole's axis along the peg, and the mug turned about
  the peg so that its cup hangs below (handle side up), clear of the peg and the trunk.
  Approach: along the peg, from the tip towards the trunk.
- :func:`bowl_on_mug`: the bowl's axis on the mug's axis, its outside resting on the rim.
  Approach: straight down.
"""

from __future__ import annotations

import numpy as np
import trimesh

from partwarp.geometry import invert_pose, line_distance, make_pose, transform_points
from partwarp.objects.base import PartObject
from partwarp.skill.demonstration import DOWN, Demonstration

HANG_ALONG = 0.8
SURFACE_SAMPLES = 5000


def hang_mug_pose(mug: PartObject, rack: PartObject, along: float = HANG_ALONG) -> np.ndarray:
    """(4, 4) world pose of ``mug`` (object frame) hung on ``rack`` (world frame)."""
    base, tip = rack.frames["peg_base"][:3, 3], rack.frames["peg_tip"][:3, 3]
    axis = (tip - base) / np.linalg.norm(tip - base)
    up = np.array([0.0, 0.0, 1.0]) - axis[2] * axis  # world up, square to the peg
    up /= np.linalg.norm(up)
    # the mug's +x (cup -> handle) points up, its +y (the opening's axis) along the peg
    R = np.column_stack([up, axis, np.cross(up, axis)])
    opening = mug.frames["handle_opening"][:3, 3]
    pose = make_pose(R, base + along * (tip - base) - R @ opening)
    # centre the peg in the real gap between handle and wall (the opening frame sits at the
    # mid-height gap of the untapered loop): move the mug along ``up`` by half the imbalance
    gaps = [line_distance(transform_points(pose, _surface(mug.parts[n].mesh)), base, axis).min()
            for n in ("handle", "cup")]
    return make_pose(None, 0.5 * (gaps[1] - gaps[0]) * up) @ pose


def _surface(mesh: trimesh.Trimesh) -> np.ndarray:
    """(SURFACE_SAMPLES, 3) fixed surface samples (the same mesh always gives the same pose)."""
    return trimesh.sample.sample_surface(mesh, SURFACE_SAMPLES, seed=0)[0]


def bowl_on_mug_pose(bowl: PartObject, mug: PartObject) -> np.ndarray:
    """(4, 4) world pose of ``bowl`` (object frame) resting centred on ``mug`` (world, upright)."""
    rim = mug.frames["rim"][:3, 3]
    v = bowl.parts["bowl"].mesh.vertices
    r = np.linalg.norm(v[:, :2], axis=1)
    wide = r >= mug.sizes["rim_radius"]
    # the lowest height at which the bowl is as wide as the rim: it rests there
    height = float(v[wide, 2].min()) if wide.any() else 0.0
    return make_pose(None, rim - [0.0, 0.0, height])


def hang_mug(mug: PartObject, rack: PartObject, mug_start: np.ndarray, rack_pose: np.ndarray,
             rng: np.random.Generator, n_points: int = 1500,
             along: float = HANG_ALONG) -> Demonstration:
    """A demonstration of hanging ``mug`` (from world pose ``mug_start``) on the posed rack."""
    posed_rack = rack.transformed(rack_pose)
    final = hang_mug_pose(mug, posed_rack, along)
    peg = posed_rack.frames["peg_base"][:3, 3] - posed_rack.frames["peg_tip"][:3, 3]
    return _demo(mug, posed_rack, mug_start, final, peg / np.linalg.norm(peg), n_points, rng)


def bowl_on_mug(bowl: PartObject, mug: PartObject, bowl_start: np.ndarray,
                mug_pose: np.ndarray, rng: np.random.Generator,
                n_points: int = 1500) -> Demonstration:
    """A demonstration of putting ``bowl`` (from world pose ``bowl_start``) on the posed mug."""
    posed_mug = mug.transformed(mug_pose)
    final = bowl_on_mug_pose(bowl, posed_mug)
    return _demo(bowl, posed_mug, bowl_start, final, np.asarray(DOWN), n_points, rng)


def _demo(child: PartObject, parent: PartObject, start: np.ndarray, final: np.ndarray,
          approach: np.ndarray, n_points: int, rng: np.random.Generator) -> Demonstration:
    clouds = child.sample_part_points(n_points, rng)
    return Demonstration(child.category, parent.category,
                         {n: transform_points(start, c) for n, c in clouds.items()},
                         parent.sample_part_points(n_points, rng), final @ invert_pose(start),
                         tuple(approach), {"expert": True, "child": child.params,
                                           "parent": parent.params})
