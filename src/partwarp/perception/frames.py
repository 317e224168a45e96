"""RGB-D frames from calibrated cameras: the data perception starts from, and its folder format.

A frame is one camera's colour image, depth image, pinhole intrinsics and camera -> world pose.
Conventions: OpenCV's camera axes (x right, y down, z forward); pixel ``(u, v)`` is column
``u``, row ``v``, its centre at image coordinates ``(u, v)``; depth is the camera-frame z in
metres, 0 where the camera saw nothing. World frame: +z up, metres (the table is horizontal).

Folder format (docs/perception.md), one sub-folder per camera, read in name order::

    FRAMES/cam0/color.png     8-bit RGB
    FRAMES/cam0/depth.png     16-bit depth in millimetres (0 = no return), or depth.npy
                              (float, metres)
    FRAMES/cam0/camera.json   {"format": "partwarp.camera", "version": 1, "width", "height",
                               "fx", "fy", "cx", "cy", "camera_to_world": 4 x 4 rows}
    FRAMES/cam0/truth.png     optional, 16-bit: 1 + index into camera.json's "truth" names
                              ("object/part"), 0 for anything else (the benchmark writes it)
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from partwarp.conventions import OutputExistsError, check_writable
from partwarp.fileformat import FormatError, check_header
from partwarp.geometry import transform_points
from partwarp.observation import Camera

FORMAT, VERSION = "partwarp.camera", 1
MAX_DEPTH_M = 20.0  # a float depth beyond this is taken for millimetres, not metres
_RIGID_TOL = 1e-4


class FramesError(FormatError):
    """A frames folder (or one frame in it) that cannot be read: missing files, bad sizes or
    values, a camera pose that is not rigid."""


@dataclass(frozen=True, eq=False)
class Frame:
    """One calibrated RGB-D image: ``color`` (H, W, 3) uint8; ``depth`` (H, W) metres (0: no
    return); ``intrinsics`` (3, 3) pinhole matrix; ``camera_to_world`` (4, 4) rigid pose;
    ``truth`` (H, W) optional index into ``truth_names`` ("object/part") per pixel, -1 for
    none: the simulator's labels, for scoring a segmentation, never for making one."""

    color: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    camera_to_world: np.ndarray
    name: str = "camera"
    truth: np.ndarray | None = None
    truth_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        color = np.asarray(self.color)
        depth = np.asarray(self.depth, dtype=np.float64)
        where = f"frame {self.name!r}"
        if color.ndim != 3 or color.shape[2] != 3 or color.dtype != np.uint8:
            raise FramesError(f"{where}: colour must be an (H, W, 3) uint8 image, got "
                              f"{color.shape} {color.dtype}")
        if depth.shape != color.shape[:2]:
            raise FramesError(f"{where}: depth is {depth.shape[1]}x{depth.shape[0]} pixels but "
                              f"colour is {color.shape[1]}x{color.shape[0]}; they must match")
        if not np.isfinite(depth).all() or (depth < 0).any():
            raise FramesError(f"{where}: depth has NaN, infinite or negative values (use 0 "
                              "for pixels without a return)")
        if not (depth > 0).any():
            raise FramesError(f"{where}: depth is all zero: the camera saw nothing")
        if np.median(depth[depth > 0]) > MAX_DEPTH_M:
            raise FramesError(f"{where}: depth has a median of {np.median(depth[depth > 0]):.0f}"
                              " m; depth must be in metres (a 16-bit PNG in millimetres)")
        K = np.asarray(self.intrinsics, dtype=np.float64)
        if K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise FramesError(f"{where}: intrinsics must be a (3, 3) matrix with positive focal "
                              f"lengths, got {K.tolist()}")
        pose = np.asarray(self.camera_to_world, dtype=np.float64)
        _check_rigid(pose, where)
        object.__setattr__(self, "color", color)
        object.__setattr__(self, "depth", depth)
        object.__setattr__(self, "intrinsics", K)
        object.__setattr__(self, "camera_to_world", pose)
        if self.truth is not None:
            truth = np.asarray(self.truth, dtype=np.int64)
            if truth.shape != depth.shape or truth.max(initial=-1) >= len(self.truth_names):
                raise FramesError(f"{where}: truth labels must be (H, W) indices into its "
                                  f"{len(self.truth_names)} names")
            object.__setattr__(self, "truth", truth)

    @classmethod
    def from_camera(cls, camera: Camera, color: np.ndarray, depth: np.ndarray, *,
                    name: str = "camera", truth: np.ndarray | None = None,
                    truth_names: Sequence[str] = ()) -> Frame:
        """A frame of one of partwarp's cameras (square pixels, centred principal point)."""
        f = camera.focal_px
        K = np.array([[f, 0.0, (camera.width - 1) / 2], [0.0, f, (camera.height - 1) / 2],
                      [0.0, 0.0, 1.0]])
        return cls(color, depth, K, np.linalg.inv(camera.extrinsics), name, truth,
                   tuple(truth_names))

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.depth.shape[1], self.depth.shape[0]

    @property
    def position(self) -> np.ndarray:
        """(3,) the camera's centre, world frame."""
        return self.camera_to_world[:3, 3].copy()

    @property
    def valid(self) -> np.ndarray:
        """(H, W) bool: pixels with a depth return."""
        return self.depth > 0

    def world_points(self) -> np.ndarray:
        """(H, W, 3) world point of every pixel, NaN where there is no return."""
        h, w = self.depth.shape
        u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pixels = np.stack([u.ravel(), v.ravel(), np.ones(h * w)])
        rays = np.linalg.solve(self.intrinsics, pixels).T  # camera frame, z = 1
        points = transform_points(self.camera_to_world, rays * self.depth.reshape(-1, 1))
        points[~self.valid.ravel()] = np.nan
        return points.reshape(h, w, 3)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``pixels`` (n, 2) integer (u, v) of world ``points`` (n, 3), -1 outside the image or
        behind the camera, and their camera-frame depths ``z`` (n,)."""
        local = transform_points(np.linalg.inv(self.camera_to_world), points)
        z = local[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uvw = local @ self.intrinsics.T
            uv = np.rint(uvw[:, :2] / uvw[:, 2:]).astype(np.float64)
        w, h = self.size
        inside = (z > 0) & np.isfinite(uv).all(1)
        inside &= (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        pixels = np.full((len(points), 2), -1, dtype=np.int64)
        pixels[inside] = uv[inside].astype(np.int64)
        return pixels, z


def _check_rigid(pose: np.ndarray, where: str) -> None:
    """FramesError unless ``pose`` is a (4, 4) rigid transform (rotation, translation)."""
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise FramesError(f"{where}: camera_to_world must be a finite 4 x 4 matrix")
    R = pose[:3, :3]
    if (not np.allclose(R @ R.T, np.eye(3), atol=_RIGID_TOL)
            or not np.isclose(np.linalg.det(R), 1.0, atol=_RIGID_TOL)
            or not np.allclose(pose[3], [0, 0, 0, 1])):
        raise FramesError(f"{where}: camera_to_world is not a rigid transform (its rotation "
                          "must be orthonormal with determinant +1, its last row 0 0 0 1); "
                          "a pose with scale or shear is refused")


def save_frames(folder: str | Path, frames: Sequence[Frame], *, overwrite: bool = False,
                depth_format: str = "png") -> Path:
    """Write ``frames`` to ``folder`` in the frames format; ``depth_format`` "png" (16-bit mm)
    or "npy" (float metres). An existing non-empty folder is kept unless ``overwrite``."""
    from PIL import Image

    folder = check_writable(folder, folder=True)
    if depth_format not in ("png", "npy"):
        raise ValueError(f"depth_format must be 'png' or 'npy', got {depth_format!r}")
    if folder.exists() and any(folder.iterdir()) and not overwrite:
        raise OutputExistsError(f"{folder} exists and is not empty; pass overwrite (--force)")
    names = [f.name for f in frames]
    if len(set(names)) != len(names):
        raise ValueError(f"frames need distinct names to be saved, got {names}")
    for frame in frames:
        sub = folder / frame.name
        sub.mkdir(parents=True, exist_ok=True)
        Image.fromarray(frame.color).save(sub / "color.png")
        for stale in ("depth.png", "depth.npy", "truth.png"):
            (sub / stale).unlink(missing_ok=True)
        if depth_format == "png":
            millimetres = np.rint(frame.depth * 1000.0).clip(0, 65535).astype(np.uint16)
            Image.fromarray(millimetres).save(sub / "depth.png")
        else:
            np.save(sub / "depth.npy", frame.depth.astype(np.float32))
        K, w, h = frame.intrinsics, *frame.size
        meta = {"format": FORMAT, "version": VERSION, "width": w, "height": h,
                "fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2],
                "camera_to_world": frame.camera_to_world.tolist()}
        if frame.truth is not None:
            meta["truth"] = list(frame.truth_names)
            Image.fromarray((frame.truth + 1).astype(np.uint16)).save(sub / "truth.png")
        (sub / "camera.json").write_text(json.dumps(meta, indent=1) + "\n")
    return folder


def load_frames(folder: str | Path) -> list[Frame]:
    """The frames of ``folder`` (one sub-folder per camera, in name order), checked."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FramesError(f"{folder}: no such frames folder")
    subs = sorted(p for p in folder.iterdir() if (p / "camera.json").is_file())
    if not subs:
        raise FramesError(f"{folder}: no camera folders (each needs a camera.json; "
                          "docs/perception.md gives the format)")
    return [_load_frame(sub) for sub in subs]


def _load_frame(sub: Path) -> Frame:
    meta = _read_camera(sub / "camera.json")
    color = _read_image(sub / "color.png")
    if color.ndim == 2:
        color = np.repeat(color[:, :, None], 3, axis=2)
    color = color[:, :, :3].astype(np.uint8)
    if (sub / "depth.png").is_file():
        depth = _read_image(sub / "depth.png")
        if depth.ndim != 2 or depth.dtype.kind not in "ui" or depth.dtype.itemsize < 2:
            raise FramesError(f"{sub / 'depth.png'}: depth must be a 16-bit single-channel PNG "
                              f"in millimetres, got {depth.dtype} with shape {depth.shape}")
        depth = depth.astype(np.float64) / 1000.0
    elif (sub / "depth.npy").is_file():
        try:
            depth = np.load(sub / "depth.npy", allow_pickle=False).astype(np.float64)
        except (OSError, ValueError) as exc:
            raise FramesError(f"{sub / 'depth.npy'}: not a numpy array file ({exc})") from exc
    else:
        raise FramesError(f"{sub}: no depth.png or depth.npy")
    w, h = meta["width"], meta["height"]
    for what, image in (("colour", color), ("depth", depth)):
        if image.shape[:2] != (h, w):
            raise FramesError(f"{sub}: {what} is {image.shape[1]}x{image.shape[0]} pixels but "
                              f"camera.json says {w}x{h}")
    K = np.array([[meta["fx"], 0.0, meta["cx"]], [0.0, meta["fy"], meta["cy"]], [0, 0, 1.0]])
    truth, names = None, tuple(meta.get("truth", ()))
    if names and (sub / "truth.png").is_file():
        truth = _read_image(sub / "truth.png").astype(np.int64) - 1
    return Frame(color, depth, K, np.asarray(meta["camera_to_world"], dtype=np.float64),
                 sub.name, truth, names)


def _read_camera(path: Path) -> dict:
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise FramesError(f"{path}: not readable JSON ({exc})") from exc
    meta = check_header(meta, FORMAT, VERSION, path, FramesError)
    missing = [k for k in ("width", "height", "fx", "fy", "cx", "cy", "camera_to_world")
               if k not in meta]
    if missing:
        raise FramesError(f"{path}: missing {missing}")
    pose = np.asarray(meta["camera_to_world"], dtype=np.float64)
    _check_rigid(pose, str(path))
    return meta


def _read_image(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            return np.asarray(image)
    except FileNotFoundError as exc:
        raise FramesError(f"{path}: missing") from exc
    except (OSError, UnidentifiedImageError) as exc:
        raise FramesError(f"{path}: not a readable PNG ({exc})") from exc
