"""Task frames and sizes measured on an object's part meshes: the frames and sizes that the
built-in families get from their parameters (``rim``, ``handle_opening``, ``peg_tip``, ...,
with the same names and meanings), found from the geometry of objects that come without
parameters (users' meshes, :mod:`partwarp.objects.importing`).

The object is upright (+z up, origin at the centre of its base). Bodies of revolution (a
mug's cup, a bowl, a rack's trunk, a teapot's body) get their axis from
:func:`partwarp.objects.revolution.fit_profile`; radii are medians over ``SECTORS`` sectors
of azimuth of each sector's largest (or smallest) distance from that axis, so a polygonal
body gets its mean radius and a stray vertex does not count.

- mug: ``rim`` (the cup's top on its axis; ``rim_radius`` outside, ``rim_inner_radius``
  inside, ``cup_height``) and the handle's hole (:func:`partwarp.objects.opening.find_opening`:
  ``handle_opening``, ``handle_top``, ``handle_bottom``, ``handle_opening_width`` / ``_height``,
  ``handle_thickness``);
- bowl: ``base``, ``rim`` (``rim_radius``: inside the rim, as built-in bowls),
  ``inside_bottom``, ``outer_radius``, ``height``, ``foot_radius``;
- rack: the peg's axis (principal direction of its side, centre and ``peg_radius`` from a
  circle fitted across it): ``peg_base`` where the axis leaves the trunk, ``peg_tip`` at the
  free end, ``trunk_top``; ``peg_length``, ``trunk_radius``, ``trunk_height``;
- teapot, watering can: ``top``, ``lid_knob``, ``spout_base`` / ``spout_tip`` (the spout's
  ends, along its centre line) and the handle's frames as for a mug; ``body_radius``,
  ``body_height`` and the handle's sizes.

Frames whose feature is not found (a handle with no hole) are left out, and a mesh too unlike
its kind to be measured at all gets none (with a warning): the object then has no oracle for
the tasks that need them.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping

import numpy as np
import trimesh

from partwarp.geometry import frame_from_axis, principal_axis
from partwarp.objects.opening import find_opening
from partwarp.objects.revolution import fit_profile

Frames = dict[str, np.ndarray]
Sizes = dict[str, float]

SAMPLES = 20000
PROFILE_SAMPLES = 5000  # of them for the body's axis: as good, and four times faster
SECTORS = 24
RIM_BAND = 0.02  # the rim: the top 2 % of a body's height (0.5 % for the inside edge)
INNER_RIM_BAND = 0.005
AXIS_BAND = 0.1  # near the axis: within 10 % of the rim's radius
SIDE_NORMAL = 0.5  # a peg's side: surface normals within 60 degrees of square to its axis
END_BAND_M = 1e-3  # a tube's end: its points within 1 mm of its farthest one
END_SHARE = 0.25  # a tube's direction at an end: that of its last quarter
UP = np.array([0.0, 0.0, 1.0])


def measure_frames(category: str, meshes: Mapping[str, trimesh.Trimesh]
                   ) -> tuple[Frames, Sizes]:
    """Task frames (name -> (4, 4) pose in the object frame) and sizes (name -> m) of an
    upright object of ``category`` made of ``meshes`` (part name -> mesh); empty for a
    category without measurements here or an object missing one of their parts."""
    measure = MEASUREMENTS.get(category)
    if measure is None or not set(measure[0]) <= set(meshes):
        return {}, {}
    try:
        return measure[1](meshes)
    except (ValueError, IndexError, np.linalg.LinAlgError) as exc:  # a mesh unlike its kind
        warnings.warn(f"the task frames of this {category} could not be measured ({exc}); "
                      "it has none, so no oracle", stacklevel=2)
        return {}, {}


def _mug(meshes: Mapping[str, trimesh.Trimesh]) -> tuple[Frames, Sizes]:
    cup = _samples(meshes["cup"])
    center = _axis(cup)
    top = float(cup[:, 2].max())
    rim = cup[cup[:, 2] >= top * (1 - RIM_BAND)]
    frames = {"rim": frame_from_axis([*center, top], UP)}
    rim_radius = _radius(rim, center, np.max)
    # the inside wall just below the top, without a lid or a liquid's surface across the cup
    below = rim[(rim[:, 2] < top * (1 - INNER_RIM_BAND))
                & (np.linalg.norm(rim[:, :2] - center, axis=1) > 0.5 * rim_radius)]
    sizes = {"rim_radius": rim_radius, "rim_inner_radius": _radius(below, center, np.min),
             "cup_height": top}
    _add_handle(frames, sizes, meshes["cup"], meshes["handle"], center)
    return frames, sizes


def _add_handle(frames: Frames, sizes: Sizes, body: trimesh.Trimesh, handle: trimesh.Trimesh,
                center: np.ndarray) -> None:
    """The handle's frames and sizes (as a built-in handle's), when it has a hole."""
    opening = find_opening(body, handle, center)
    if opening is None:
        return
    frames.update(handle_opening=frame_from_axis(opening.center, opening.axis),
                  handle_top=frame_from_axis(opening.top, opening.outward),
                  handle_bottom=frame_from_axis(opening.bottom, opening.outward))
    sizes.update(handle_opening_width=opening.width, handle_opening_height=opening.height,
                 handle_thickness=opening.thickness)


def _bowl(meshes: Mapping[str, trimesh.Trimesh]) -> tuple[Frames, Sizes]:
    points = _samples(meshes["bowl"])
    center = _axis(points)
    top = float(points[:, 2].max())
    rim_radius = _radius(points[points[:, 2] >= top * (1 - INNER_RIM_BAND)], center, np.min)
    radial = np.linalg.norm(points[:, :2] - center, axis=1)
    # near the axis: the foot's underside and the inside's bottom, the lowest point above it
    heights = points[radial <= AXIS_BAND * rim_radius, 2]
    inside_bottom = float(heights[heights > 0.5 * heights.max()].min())
    frames = {"base": frame_from_axis([*center, 0.0], UP),
              "rim": frame_from_axis([*center, top], UP),
              "inside_bottom": frame_from_axis([*center, inside_bottom], UP)}
    sizes = {"rim_radius": rim_radius, "outer_radius": _radius(points, center, np.max),
             "height": top,
             "foot_radius": _radius(points[points[:, 2] <= RIM_BAND * top], center, np.max)}
    return frames, sizes


def _rack(meshes: Mapping[str, trimesh.Trimesh]) -> tuple[Frames, Sizes]:
    trunk = _samples(meshes["trunk"])
    profile = fit_profile(trunk[:PROFILE_SAMPLES])
    points, faces = trimesh.sample.sample_surface(meshes["branch"], SAMPLES, seed=0)
    axis = principal_axis(points)[0]
    side = np.abs(meshes["branch"].face_normals[faces] @ axis) < SIDE_NORMAL
    on_axis, radius = _circle_across(points[side], axis)
    along = (points - on_axis) @ axis
    ends = on_axis + np.outer([along.min(), along.max()], axis)
    outward = np.linalg.norm(ends[:, :2] - profile.center, axis=1)
    if outward[0] > outward[1]:  # from the trunk to the free end
        axis, ends = -axis, ends[::-1]
    # where the axis leaves the trunk: its first point outside the trunk's radius, going out
    # from its point nearest the trunk's axis
    nearest = min(0.0, float((profile.center - ends[0, :2]) @ axis[:2])
                  / max(float(axis[:2] @ axis[:2]), 1e-6))
    s = np.linspace(nearest, float(np.linalg.norm(ends[1] - ends[0])), 4000)
    line = ends[0] + np.outer(s, axis)
    outside = (np.linalg.norm(line[:, :2] - profile.center, axis=1)
               >= profile.radius_at(line[:, 2]))
    base = line[np.argmax(outside)] if outside.any() else ends[0]
    height = float(trunk[:, 2].max())
    frames = {"peg_base": frame_from_axis(base, axis), "peg_tip": frame_from_axis(ends[1], axis),
              "trunk_top": frame_from_axis([*profile.center, height], UP)}
    sizes = {"peg_radius": radius, "peg_length": float(np.linalg.norm(ends[1] - base)),
             "trunk_radius": float(profile.radius_at(base[2:])[0]), "trunk_height": height}
    return frames, sizes


def _vessel(meshes: Mapping[str, trimesh.Trimesh]) -> tuple[Frames, Sizes]:
    body = _samples(meshes["body"])
    center = _axis(body)
    height = float(body[:, 2].max())
    frames = {"top": frame_from_axis([*center, height], UP)}
    sizes = {"body_radius": _radius(body, center, np.max), "body_height": height}
    if "lid" in meshes:
        lid = _samples(meshes["lid"])
        knob = lid[lid[:, 2] >= lid[:, 2].max() - END_BAND_M]
        frames["lid_knob"] = frame_from_axis([*knob[:, :2].mean(axis=0), lid[:, 2].max()], UP)
    spout, faces = trimesh.sample.sample_surface(meshes["spout"], SAMPLES, seed=0)
    normals = meshes["spout"].face_normals[faces]
    start = principal_axis(spout)[0]
    if (spout.mean(axis=0)[:2] - center) @ start[:2] < 0:
        start = -start  # from the body outwards
    base, inwards = _tube_end(spout, normals, -start)
    tip, pouring = _tube_end(spout, normals, start)
    frames.update(spout_base=frame_from_axis(base, -inwards),
                  spout_tip=frame_from_axis(tip, pouring))
    _add_handle(frames, sizes, meshes["body"], meshes["handle"], center)
    return frames, sizes


def _tube_end(points: np.ndarray, normals: np.ndarray, direction: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The centre (3,) of the end of a tube that lies farthest along ``direction`` and the
    unit direction (3,) of the tube there, pointing out of it. The direction is square to the
    side's surface normals over the last ``END_SHARE`` of the tube's length (refined a few
    times from ``direction``); the centre is the mean of the points within ``END_BAND_M`` of
    the farthest along it (the end cap, or the rim of an open end)."""
    length = float(np.ptp(points @ direction))
    tangent = direction
    for _ in range(3):
        reach = points @ tangent
        side = (reach >= reach.max() - END_SHARE * length) & (np.abs(normals @ tangent)
                                                              < SIDE_NORMAL)
        refined = np.linalg.svd(normals[side], full_matrices=False)[2][-1]
        tangent = refined if refined @ tangent > 0 else -refined
    reach = points @ tangent
    return points[reach >= reach.max() - END_BAND_M].mean(axis=0), tangent


def _circle_across(points: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, float]:
    """A point (3,) on the axis of the cylinder through (n, 3) ``points`` along unit ``axis``,
    and its radius: a least-squares circle (x^2 + y^2 = 2 a x + 2 b y + c) in the plane
    square to ``axis``."""
    helper = UP if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    mean = points.mean(axis=0)
    xy = np.column_stack([(points - mean) @ e1, (points - mean) @ e2])
    design = np.column_stack([2 * xy, np.ones(len(xy))])
    (a, b, c), *_ = np.linalg.lstsq(design, (xy**2).sum(axis=1), rcond=None)
    return mean + a * e1 + b * e2, float(np.sqrt(c + a**2 + b**2))


def _radius(points: np.ndarray, center: np.ndarray,
            statistic: Callable[[np.ndarray], float]) -> float:
    """The median over sectors of azimuth about ``center`` of each sector's ``statistic``
    (np.max or np.min) of the points' distance from the axis."""
    offset = points[:, :2] - center
    radial = np.linalg.norm(offset, axis=1)
    sector = np.floor((np.arctan2(offset[:, 1], offset[:, 0]) + np.pi) / (2 * np.pi)
                      * SECTORS).astype(int) % SECTORS
    return float(np.median([statistic(radial[sector == k]) for k in np.unique(sector)]))


def _axis(points: np.ndarray) -> np.ndarray:
    """(2,) xy of the vertical axis of the body of revolution through ``_samples`` points."""
    return fit_profile(points[:PROFILE_SAMPLES]).center


def _samples(mesh: trimesh.Trimesh) -> np.ndarray:
    """(SAMPLES + V, 3): surface samples from a fixed seed, and the vertices (a polygonal
    body's corners are its extremes)."""
    points = trimesh.sample.sample_surface(mesh, SAMPLES, seed=0)[0]
    return np.vstack([points, mesh.vertices[np.unique(mesh.faces)]])


MEASUREMENTS: dict[str, tuple[tuple[str, ...],
                              Callable[[Mapping[str, trimesh.Trimesh]], tuple[Frames, Sizes]]]] = {
    "mug": (("cup", "handle"), _mug),
    "bowl": (("bowl",), _bowl),
    "rack": (("trunk", "branch"), _rack),
    "teapot": (("body", "spout", "handle"), _vessel),
    "watering_can": (("body", "spout", "handle"), _vessel),
}
"""Category -> (the parts its measurement needs, the measurement)."""
