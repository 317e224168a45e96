"""A virtual depth camera: single-view, part-labelled, partial point clouds of meshes.

The camera is a pinhole (``fov_deg`` vertical field of view, ``width`` x ``height`` pixels).
Rendering is a z-buffer over dense surface samples: every part's surface is sampled densely
(``samples_per_pixel`` samples per pixel footprint at the object's distance), each sample is
projected, and a pixel keeps its nearest sample. Occlusion between parts falls out of the
shared z-buffer. Samples on faces turned away from the camera are dropped before the z-buffer:
on a watertight mesh they are always hidden, and at silhouettes, where the front surface is seen
edge-on and covers few samples per pixel, they would otherwise leak through. Random samples leave
a few pixels of a near surface empty (about exp(-samples_per_pixel)); a pixel more than
``hole_depth`` behind the nearest of its 8 neighbours is taken for such a hole and dropped, which
also trims one pixel off a far surface along an occluding edge. Depth noise is Gaussian along the
viewing ray.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import trimesh
from scipy.ndimage import minimum_filter

if TYPE_CHECKING:
    from partwarp.objects.base import PartObject

RNDF_YAWS = (20.0, 160.0, 210.0, 330.0)  # azimuths (deg) of the R-NDF layout's four cameras


@dataclass(frozen=True)
class Camera:
    """A pinhole depth camera at ``position`` looking at ``look_at`` (world, metres).

    ``up`` fixes the roll (the image's up direction). Defaults mimic the benchmark cameras of
    the R-NDF harness: 640 x 480 pixels, 60 degree field of view.
    """

    position: tuple[float, float, float]
    look_at: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    fov_deg: float = 60.0
    width: int = 640
    height: int = 480

    def rotation(self) -> np.ndarray:
        """(3, 3) world -> camera rotation; camera axes x right, y down, z forward."""
        forward = np.subtract(self.look_at, self.position).astype(np.float64)
        norm = np.linalg.norm(forward)
        if norm == 0:
            raise ValueError("camera position and look_at coincide")
        forward /= norm
        right = np.cross(forward, self.up)
        if np.linalg.norm(right) < 1e-9:
            raise ValueError("camera up vector is parallel to the viewing direction")
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        return np.stack([right, down, forward])

    @property
    def focal_px(self) -> float:
        return 0.5 * self.height / np.tan(np.radians(self.fov_deg) / 2.0)


def orbit_camera(target: np.ndarray, distance: float, azimuth_deg: float,
                 elevation_deg: float, **kwargs) -> Camera:
    """A camera ``distance`` metres from ``target``, at an azimuth (about +z) and an elevation."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    offset = distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    target = np.asarray(target, dtype=np.float64)
    return Camera(tuple(target + offset), tuple(target), **kwargs)


def observe(
    meshes: Mapping[str, trimesh.Trimesh],
    camera: Camera,
    rng: np.random.Generator,
    noise_std: float = 0.001,
    max_points: int | None = 2000,
    samples_per_pixel: float = 4.0,
    hole_depth: float = 0.01,
) -> dict[str, np.ndarray]:
    """What ``camera`` sees of ``meshes`` (part name -> mesh in the world frame).

    Returns part name -> (n_i, 3) visible points in the world frame (possibly (0, 3)), with
    Gaussian depth noise of ``noise_std`` metres. If more than ``max_points`` pixels see a
    part, a random subset of that size is kept (per part, so a small part keeps all it has).
    """
    if not meshes:
        raise ValueError("observe needs at least one mesh")
    R, origin, f = camera.rotation(), np.asarray(camera.position, np.float64), camera.focal_px
    names = list(meshes)
    # dense samples: the pixel footprint at the nearest vertex's depth sets the density
    depth_min = min(float(((np.asarray(m.vertices) - origin) @ R[2]).min())
                    for m in meshes.values())
    if depth_min <= 0:
        raise ValueError("a mesh lies (partly) behind the camera")
    pixel_area = (depth_min / f) ** 2
    samples, labels = [], []
    for i, name in enumerate(names):
        n = int(np.ceil(samples_per_pixel * meshes[name].area / pixel_area))
        pts, faces = trimesh.sample.sample_surface(meshes[name], max(n, 1), seed=rng)
        front = np.einsum("ij,ij->i", meshes[name].face_normals[faces], pts - origin) < 0
        samples.append(np.asarray(pts[front], dtype=np.float64))
        labels.append(np.full(int(front.sum()), i))
    pts, lab = np.concatenate(samples), np.concatenate(labels)
    cam = (pts - origin) @ R.T
    u = np.floor(f * cam[:, 0] / cam[:, 2] + camera.width / 2).astype(np.int64)
    v = np.floor(f * cam[:, 1] / cam[:, 2] + camera.height / 2).astype(np.int64)
    inside = (u >= 0) & (u < camera.width) & (v >= 0) & (v < camera.height)
    idx = np.flatnonzero(inside)
    pixel = v[idx] * camera.width + u[idx]
    # nearest sample per pixel: sort by (pixel, depth) and keep each pixel's first
    order = np.lexsort((cam[idx, 2], pixel))
    first = np.ones(len(order), dtype=bool)
    first[1:] = pixel[order][1:] != pixel[order][:-1]
    visible = idx[order[first]]
    depth = np.full(camera.height * camera.width, np.inf)
    depth[pixel[order[first]]] = cam[visible, 2]
    nearest = minimum_filter(depth.reshape(camera.height, camera.width), size=3).ravel()
    visible = visible[cam[visible, 2] <= nearest[pixel[order[first]]] + hole_depth]
    if max_points is not None:
        per_part = [np.flatnonzero(lab[visible] == i) for i in range(len(names))]
        visible = visible[np.sort(np.concatenate([
            rng.choice(k, max_points, replace=False) if len(k) > max_points else k
            for k in per_part]))]
    rays = pts[visible] - origin
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    noisy = pts[visible] + rays * rng.normal(scale=noise_std, size=(len(visible), 1))
    return {name: noisy[lab[visible] == i] for i, name in enumerate(names)}


def observe_objects(objects: Sequence[PartObject], rng: np.random.Generator,
                    distance: float = 1.0, elevation_deg: float = 25.0,
                    yaws: Sequence[float] = RNDF_YAWS, max_points: int | None = 600,
                    noise_std: float = 0.001
                    ) -> tuple[list[dict[str, np.ndarray]], tuple[tuple[float, ...], ...]]:
    """What cameras around the posed ``objects`` (world frame) see of each: one fused
    ``{part: (n, 3)}`` per object (the objects hide each other where they do; a part no camera
    saw is absent), and the cameras' positions. The cameras look at the centre of the objects'
    bounding boxes from ``distance`` m at ``elevation_deg``, one per azimuth in ``yaws``."""
    meshes = {f"{i}/{n}": p.mesh for i, obj in enumerate(objects) for n, p in obj.parts.items()}
    focus = np.mean([obj.mesh().bounds.mean(axis=0) for obj in objects], axis=0)
    cameras = [orbit_camera(focus, distance, yaw, elevation_deg) for yaw in yaws]
    views = [observe(meshes, c, rng, noise_std=noise_std, max_points=max_points)
             for c in cameras]
    clouds = [{n: np.concatenate([v[f"{i}/{n}"] for v in views]) for n in obj.parts
               if sum(len(v[f"{i}/{n}"]) for v in views)} for i, obj in enumerate(objects)]
    return clouds, tuple(c.position for c in cameras)
