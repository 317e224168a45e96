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
from typing import TYPE_CHECKING

import numpy as np
import trimesh
from numpy.typing import ArrayLike
from scipy.ndimage import minimum_filter

from partwarp.conventions import RandomLike, as_generator
from partwarp.observation import (
    RNDF_DISTANCE_M,
    RNDF_ELEVATION_DEG,
    RNDF_YAWS_DEG,
    Camera,
    Observation,
    fuse,
    orbit_camera,
    yaw_to_azimuth,
)

if TYPE_CHECKING:
    from partwarp.objects.base import PartObject


def observe(
    meshes: Mapping[str, trimesh.Trimesh],
    camera: Camera,
    rng: RandomLike = 0,
    *,
    depth_noise_m: float = 0.001,
    max_points: int | None = 2000,
    samples_per_pixel: float = 4.0,
    hole_depth: float = 0.01,
) -> Observation:
    """What ``camera`` sees of ``meshes`` (part name -> mesh in the world frame).

    Returns the visible points of each part that the camera sees (world frame), with Gaussian
    depth noise of ``depth_noise_m`` metres, and the camera's position. If more than
    ``max_points`` pixels see a part, a random subset of that size is kept (per part, so a
    small part keeps all it has).
    """
    if not meshes:
        raise ValueError("observe needs at least one mesh")
    rng = as_generator(rng)
    R, origin, f = camera.rotation, camera.position, camera.focal_px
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
    noisy = pts[visible] + rays * rng.normal(scale=depth_noise_m, size=(len(visible), 1))
    seen = {name: noisy[lab[visible] == i] for i, name in enumerate(names)}
    return Observation({n: c for n, c in seen.items() if len(c)}, origin[None])


def observe_objects(objects: Sequence[PartObject], rng: RandomLike = 0, *,
                    distance: float = RNDF_DISTANCE_M,
                    elevation_deg: float = RNDF_ELEVATION_DEG,
                    yaws_deg: Sequence[float] = RNDF_YAWS_DEG, max_points: int | None = 600,
                    depth_noise_m: float = 0.001,
                    focus: ArrayLike | None = None) -> list[Observation]:
    """What cameras around the posed ``objects`` (world frame) see of each, fused over the
    cameras (the objects hide each other where they do). The cameras look at ``focus`` (world,
    m; default the centre of the objects' bounding boxes) from ``distance`` m at
    ``elevation_deg``, one per PyBullet yaw in ``yaws_deg`` (the simulator's R-NDF layout by
    default)."""
    rng = as_generator(rng)
    meshes = {f"{i}/{n}": p.mesh for i, obj in enumerate(objects) for n, p in obj.parts.items()}
    if focus is None:
        focus = np.mean([obj.mesh().bounds.mean(axis=0) for obj in objects], axis=0)
    cameras = [orbit_camera(focus, distance, yaw_to_azimuth(yaw), elevation_deg)
               for yaw in yaws_deg]
    views = [observe(meshes, c, rng, depth_noise_m=depth_noise_m, max_points=max_points)
             for c in cameras]
    return [fuse([Observation({n: v.clouds[f"{i}/{n}"] for n in obj.parts
                               if f"{i}/{n}" in v.clouds}, v.viewpoints) for v in views])
            for i, obj in enumerate(objects)]
