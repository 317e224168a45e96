"""RGB-D cameras in the simulated world: fused, part-segmented, partial point clouds.

The four cameras follow the R-NDF protocol (:mod:`partwarp.observation` gives the layout),
looking at a focus point above the table. Images
come from PyBullet's CPU renderer (``ER_TINY_RENDERER``) with the segmentation mask
``object id + (link index + 1) << 24``, so every pixel names its body and, through
:attr:`~partwarp.sim.bodies.SimBody.link_parts`, its part: what a robot with a perfect part
segmenter would see. Depth pixels are unprojected to the world frame, cropped to the workspace
and fused over the cameras. ``DEFAULT_RESOLUTION`` is below R-NDF's 640 x 480 for speed
(docs/benchmark.md gives the measured effect).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from partwarp.geometry import transform_points
from partwarp.observation import (
    RNDF_DISTANCE_M,
    RNDF_ELEVATION_DEG,
    RNDF_FOV_DEG,
    RNDF_YAWS_DEG,
    Camera,
    Observation,
)
from partwarp.perception.frames import Frame
from partwarp.sim import load_pybullet
from partwarp.sim.bodies import SimBody
from partwarp.sim.world import TABLE_EXTENT, TABLE_Z, World

FOCUS = (0.45, 0.0, TABLE_Z + 0.1)
DEFAULT_RESOLUTION = (320, 240)
NEAR_M, FAR_M = 0.01, 10.0
# workspace crop: over the table, from 2 mm above its top (no table points) to 0.6 m above
WORKSPACE = (TABLE_EXTENT[0], TABLE_EXTENT[1], (TABLE_Z + 0.002, TABLE_Z + 0.6))
_LINK_SHIFT = 24  # PyBullet packs (link index + 1) into the segmentation value's high bits


def rndf_cameras(resolution: tuple[int, int] = DEFAULT_RESOLUTION,
                 focus: Sequence[float] = FOCUS) -> list[Camera]:
    """The four cameras of the R-NDF protocol looking at ``focus`` (world, m)."""
    pb = load_pybullet()
    width, height = resolution
    return [Camera.from_view_matrix(
        _matrix(pb.computeViewMatrixFromYawPitchRoll(list(focus), RNDF_DISTANCE_M, yaw,
                                                     -RNDF_ELEVATION_DEG, 0.0, 2)),
        fov_deg=RNDF_FOV_DEG, width=width, height=height) for yaw in RNDF_YAWS_DEG]


def projection_matrix(camera: Camera) -> np.ndarray:
    """(4, 4) OpenGL projection of ``camera`` with the renderer's near and far planes."""
    pb = load_pybullet()
    return _matrix(pb.computeProjectionMatrixFOV(camera.fov_deg, camera.width / camera.height,
                                                 NEAR_M, FAR_M))


def _matrix(flat: Sequence[float]) -> np.ndarray:
    """(4, 4) matrix from PyBullet's column-major list of 16."""
    return np.asarray(flat, dtype=np.float64).reshape(4, 4).T


def render(world: World, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """``points`` (H*W, 3) world points of every pixel and ``seg`` (H*W,) segmentation values.

    Pixels that see nothing have ``seg`` -1 (their points lie on the far plane).
    """
    points, seg, _ = _render(world, camera)
    return points, seg


def render_frame(world: World, camera: Camera, bodies: Mapping[str, SimBody],
                 name: str = "camera") -> Frame:
    """What ``camera`` sees as an RGB-D :class:`~partwarp.perception.Frame` (table included),
    with the true label ``"<body name>/<part>"`` of every pixel showing one of ``bodies``."""
    points, seg, rgb = _render(world, camera)
    depth = transform_points(camera.extrinsics, points)[:, 2]
    depth[seg < 0] = 0.0
    body_ids, links = _bodies_and_links(seg)
    names: list[str] = []
    truth = np.full(len(seg), -1, dtype=np.int64)
    for body_name, body in bodies.items():
        for link, part in body.link_parts.items():
            label = f"{body_name}/{part}"
            if label not in names:
                names.append(label)
            truth[(seg >= 0) & (body_ids == body.body_id) & (links == link)] = names.index(label)
    shape = (camera.height, camera.width)
    return Frame.from_camera(camera, rgb, depth.reshape(shape), name=name,
                             truth=truth.reshape(shape), truth_names=names)


def _render(world: World, camera: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points (H*W, 3), segmentation values (H*W,) and colour (H, W, 3) uint8."""
    pb = load_pybullet()
    view, projection = camera.view_matrix(), projection_matrix(camera)
    _, _, rgba, depth, seg = pb.getCameraImage(
        camera.width, camera.height, view.T.reshape(-1).tolist(),
        projection.T.reshape(-1).tolist(), renderer=pb.ER_TINY_RENDERER,
        flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX, physicsClientId=world.client)
    w, h = camera.width, camera.height
    u, v = np.meshgrid((np.arange(w) + 0.5) / w, (np.arange(h) + 0.5) / h)
    # normalised device coordinates: x right, y up, z from the depth buffer's [0, 1]
    ndc = np.column_stack([2 * u.ravel() - 1, 1 - 2 * v.ravel(),
                           2 * np.asarray(depth, np.float64).ravel() - 1,
                           np.ones(w * h)])
    world_h = ndc @ np.linalg.inv(projection @ view).T
    rgb = np.asarray(rgba, np.uint8).reshape(h, w, 4)[:, :, :3]
    return world_h[:, :3] / world_h[:, 3:], np.asarray(seg, np.int64).ravel(), rgb


def observe(world: World, cameras: Sequence[Camera], bodies: Sequence[SimBody],
            rng: np.random.Generator | None = None, *, depth_noise_m: float = 0.0,
            drop: float = 0.0) -> list[Observation]:
    """What ``cameras`` see of every body, fused over the cameras: one observation per body.

    ``depth_noise_m``: std of Gaussian noise along each camera ray; ``drop``: fraction of
    points removed at random (both need ``rng``). Points outside ``WORKSPACE`` are cropped.
    A part no camera saw is absent from its body's observation.
    """
    if (depth_noise_m > 0 or drop > 0) and rng is None:
        raise ValueError("depth noise and dropped points need an rng")
    noise = rng if rng is not None else np.random.default_rng(0)  # unused without noise or drop
    gathered: list[dict[str, list[np.ndarray]]] = [{} for _ in bodies]
    ids = {b.body_id: i for i, b in enumerate(bodies)}
    for camera in cameras:
        points, seg = render(world, camera)
        seen = seg >= 0
        points, seg = points[seen], seg[seen]
        if depth_noise_m > 0:
            rays = points - camera.position
            rays /= np.linalg.norm(rays, axis=1, keepdims=True)
            points = points + rays * noise.normal(0.0, depth_noise_m, (len(points), 1))
        keep = _in_workspace(points)
        if drop > 0:
            keep &= noise.random(len(points)) >= drop
        points, seg = points[keep], seg[keep]
        body_ids, links = _bodies_and_links(seg)
        for body_id, i in ids.items():
            mine = body_ids == body_id
            for link in np.unique(links[mine]):
                part = bodies[i].link_parts[int(link)]
                gathered[i].setdefault(part, []).append(points[mine & (links == link)])
    viewpoints = np.array([c.position for c in cameras]).reshape(-1, 3)
    return [Observation({part: np.concatenate(chunks) for part, chunks in g.items()}, viewpoints)
            for g in gathered]


def _bodies_and_links(seg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The body id and the link index (-1: base) that segmentation values ``seg`` name."""
    return seg & ((1 << _LINK_SHIFT) - 1), (seg >> _LINK_SHIFT) - 1


def _in_workspace(points: np.ndarray) -> np.ndarray:
    """(n,) bool: inside the ``WORKSPACE`` box."""
    inside = np.ones(len(points), dtype=bool)
    for axis, (lo, hi) in enumerate(WORKSPACE):
        inside &= (points[:, axis] >= lo) & (points[:, axis] <= hi)
    return inside
