"""What a robot sees: the camera model and the segmented, partial point clouds it yields.

One :class:`Camera` serves both renderers, the virtual depth camera
(:func:`partwarp.observe.observe`) and the simulator's RGB-D cameras
(:func:`partwarp.sim.cameras.observe`); both return :class:`Observation` objects, which the fits
(:func:`partwarp.object_fit.fit_object`, :func:`partwarp.warp.fit.fit_shape`) and skills take as
data. Camera positions are data, not solver settings: they travel with the clouds they made.

Conventions: world frame +z up, metres. A camera's ``extrinsics`` map world to camera
coordinates with x right, y down, z forward (OpenCV's convention); :meth:`Camera.view_matrix`
gives OpenGL's (y up, z backward) for PyBullet.

The R-NDF camera layout (four cameras at yaws 20 / 160 / 210 / 330 degrees in PyBullet's
convention, 25 degrees above the focus, 0.9 m away, 60 degree field of view) is written here
once, for both renderers.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from partwarp.geometry import check_points, transform_points

RNDF_YAWS_DEG = (20.0, 160.0, 210.0, 330.0)
RNDF_ELEVATION_DEG = 25.0
RNDF_DISTANCE_M = 0.9
RNDF_FOV_DEG = 60.0
_OPENGL_FLIP = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenCV <-> OpenGL camera axes (y, z flipped)


def yaw_to_azimuth(yaw_deg: float) -> float:
    """Azimuth (degrees about +z from +x) of a camera at PyBullet's ``yaw_deg``: its yaw
    turns the viewing direction, so the camera itself sits 90 degrees behind."""
    return yaw_deg - 90.0


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera: world -> camera ``extrinsics`` (4, 4; x right, y down, z forward),
    ``fov_deg`` vertical field of view, ``width`` x ``height`` pixels (R-NDF's defaults)."""

    extrinsics: np.ndarray
    fov_deg: float = RNDF_FOV_DEG
    width: int = 640
    height: int = 480

    def __post_init__(self) -> None:
        E = np.asarray(self.extrinsics, dtype=np.float64)
        if E.shape != (4, 4) or not np.isfinite(E).all():
            raise ValueError(f"camera extrinsics must be a finite (4, 4) matrix, got {E.shape}")
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"camera field of view must be in (0, 180) degrees, got "
                             f"{self.fov_deg}")
        if self.width < 1 or self.height < 1:
            raise ValueError(f"camera image size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "extrinsics", E)

    @classmethod
    def look_at(cls, position: ArrayLike, target: ArrayLike = (0.0, 0.0, 0.0),
                up: ArrayLike = (0.0, 0.0, 1.0), *, fov_deg: float = RNDF_FOV_DEG,
                width: int = 640, height: int = 480) -> Camera:
        """A camera at ``position`` looking at ``target`` (world, m); ``up`` fixes the roll."""
        position = np.asarray(position, dtype=np.float64)
        forward = np.subtract(target, position).astype(np.float64)
        norm = np.linalg.norm(forward)
        if norm == 0:
            raise ValueError("camera position and target coincide")
        forward /= norm
        right = np.cross(forward, np.asarray(up, dtype=np.float64))
        if np.linalg.norm(right) < 1e-9:
            raise ValueError("camera up vector is parallel to the viewing direction")
        right /= np.linalg.norm(right)
        R = np.stack([right, np.cross(forward, right), forward])
        E = np.eye(4)
        E[:3, :3], E[:3, 3] = R, -R @ position
        return cls(E, fov_deg, width, height)

    @classmethod
    def from_view_matrix(cls, view: ArrayLike, *, fov_deg: float = RNDF_FOV_DEG,
                         width: int = 640, height: int = 480) -> Camera:
        """A camera from an OpenGL view matrix (4, 4; y up, z backward), e.g. PyBullet's."""
        return cls(_OPENGL_FLIP @ np.asarray(view, dtype=np.float64), fov_deg, width, height)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) world -> camera rotation."""
        return self.extrinsics[:3, :3]

    @property
    def position(self) -> np.ndarray:
        """(3,) camera centre in the world frame."""
        return -self.extrinsics[:3, :3].T @ self.extrinsics[:3, 3]

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels)."""
        return float(0.5 * self.height / np.tan(np.radians(self.fov_deg) / 2.0))

    def view_matrix(self) -> np.ndarray:
        """(4, 4) OpenGL view matrix (world -> camera with y up, z backward)."""
        return _OPENGL_FLIP @ self.extrinsics


def orbit_camera(target: ArrayLike, distance: float, azimuth_deg: float, elevation_deg: float,
                 *, fov_deg: float = RNDF_FOV_DEG, width: int = 640, height: int = 480
                 ) -> Camera:
    """A camera ``distance`` m from ``target``, at an azimuth (about +z) and an elevation,
    looking at it."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    offset = distance * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    target = np.asarray(target, dtype=np.float64)
    return Camera.look_at(target + offset, target, fov_deg=fov_deg, width=width, height=height)


def no_viewpoints() -> np.ndarray:
    """(0, 3): the cameras are unknown."""
    return np.zeros((0, 3))


def as_viewpoints(views: ArrayLike | None) -> np.ndarray:
    """Camera positions as a checked (k, 3) float64 array; None or an empty sequence: (0, 3)."""
    arr = np.asarray(() if views is None else views, dtype=np.float64)
    return check_points(arr.reshape(0, 3) if arr.size == 0 else arr, "viewpoints", min_points=0)


@dataclass(frozen=True, eq=False)
class Observation:
    """What was seen of one object: segmented ``clouds`` (part -> (n, 3) world points; a part
    no camera saw is absent) and the ``viewpoints`` (k, 3) of the cameras that saw it, (0, 3)
    when unknown (complete clouds, or cameras not given): with them the fits add a free-space
    term (:class:`partwarp.warp.fit.FitOptions`)."""

    clouds: Mapping[str, np.ndarray]
    viewpoints: np.ndarray = field(default_factory=no_viewpoints)

    def __post_init__(self) -> None:
        clouds = {}
        for name, cloud in self.clouds.items():
            clouds[name] = check_points(cloud, f"the cloud of part {name!r}", min_points=0)
        object.__setattr__(self, "clouds", clouds)
        object.__setattr__(self, "viewpoints", as_viewpoints(self.viewpoints))

    def moved(self, pose: np.ndarray) -> Observation:
        """The same view of the object moved rigidly by ``pose`` (4, 4), its cameras with it."""
        return Observation({n: transform_points(pose, c) for n, c in self.clouds.items()},
                           transform_points(pose, self.viewpoints))

    def without_viewpoints(self) -> Observation:
        """The same clouds, cameras unknown."""
        return Observation(self.clouds)


def as_observation(seen: Observation | Mapping[str, np.ndarray]) -> Observation:
    """``seen`` as an :class:`Observation`: bare clouds (part -> (n, 3)) with cameras unknown."""
    return seen if isinstance(seen, Observation) else Observation(seen)


def fuse(views: Sequence[Observation]) -> Observation:
    """One observation of an object from several: each part's points stacked, every camera."""
    names = dict.fromkeys(n for v in views for n in v.clouds)
    return Observation({n: np.concatenate([v.clouds[n] for v in views if n in v.clouds])
                        for n in names},
                       np.concatenate([v.viewpoints for v in views]) if views
                       else no_viewpoints())
