"""The saved-object format: writing and reading part-labelled objects (``save_object`` /
``load_object``).

A saved object is a directory holding:

- ``object.json``: ``{"format": "partwarp.object", "version": 1, "category": str,
  "parts": [names], "params": {...}, "frames": {name: 4x4 nested list}, "sizes": {name: m}}``;
- ``<part>.obj`` per part: the part's surface mesh, coordinates written with 17 significant
  digits so that vertices round-trip exactly;
- ``collision.npz`` (no pickled objects): per part, ``<part>/vertices`` (V, 3) float64 and
  ``<part>/faces`` (F, 3) int64 of all convex pieces stacked, with ``<part>/vertex_counts`` and
  ``<part>/face_counts`` (P,) int64 giving each piece's share (faces index the piece's own
  vertices).
"""

from __future__ import annotations

import io
import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from partwarp.fileformat import FormatError, load_arrays, parse_header, write_arrays
from partwarp.geometry import check_pose
from partwarp.objects.base import Part, PartObject

FORMAT_NAME = "partwarp.object"
FORMAT_VERSION = 1

_PART_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")



class ObjectFileError(FormatError):
    """A saved object directory that cannot be read: missing files, damaged, foreign, newer."""

def save_object(obj: PartObject, out_dir: str | Path, *, overwrite: bool = False) -> Path:
    """Write ``obj`` to the directory ``out_dir`` in the format of this module; returns it.

    An existing non-empty directory is refused (FileExistsError) unless ``overwrite``; then
    the files written here replace those of the same name, and the part meshes of an object
    saved there before (listed in its ``object.json``) are removed; other files stay.
    """
    out = Path(out_dir)
    for name in obj.parts:
        if not _PART_NAME.fullmatch(name):
            raise ValueError(f"part name {name!r} is not a safe file name (letters, digits, "
                             "'_' and '-', starting with a letter or digit)")
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise FileExistsError(f"{out}: directory is not empty; choose another directory "
                                  "or pass overwrite=True to replace the object saved there")
        _remove_saved_parts(out)
    header = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "category": obj.category,
        "parts": list(obj.parts),
        "params": dict(obj.params),
        "frames": {k: np.asarray(f, dtype=np.float64).tolist() for k, f in obj.frames.items()},
        "sizes": {k: float(v) for k, v in obj.sizes.items()},
    }
    try:
        text = json.dumps(header, indent=1, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"object params/frames/sizes cannot be written as JSON: {exc}") from exc
    out.mkdir(parents=True, exist_ok=True)
    for name, part in obj.parts.items():
        (out / f"{name}.obj").write_text(_obj_text(part.mesh))
    arrays: dict[str, np.ndarray] = {}
    for name, part in obj.parts.items():
        pieces = part.pieces
        arrays[f"{name}/vertices"] = _stack([p.vertices for p in pieces], (0, 3), np.float64)
        arrays[f"{name}/faces"] = _stack([p.faces for p in pieces], (0, 3), np.int64)
        arrays[f"{name}/vertex_counts"] = np.array([len(p.vertices) for p in pieces], np.int64)
        arrays[f"{name}/face_counts"] = np.array([len(p.faces) for p in pieces], np.int64)
    write_arrays(out / "collision.npz", arrays, compress=False)
    (out / "object.json").write_text(text)  # last: a directory with it is complete
    return out


def load_object(path: str | Path) -> PartObject:
    """Read an object written by :func:`save_object`; ObjectFileError names the file and fault."""
    folder = Path(path)
    header_file = folder / "object.json"
    header = _read_header(header_file)
    parts = {}
    arrays = load_arrays(folder / "collision.npz", what="npz", error=ObjectFileError)
    for name in header["parts"]:
        mesh = _read_obj(folder / f"{name}.obj")
        parts[name] = Part(name, mesh, _read_pieces(arrays, name, folder / "collision.npz"))
    try:
        frames = {k: check_pose(np.array(v, dtype=np.float64), name=f"frame {k!r}")
                  for k, v in header["frames"].items()}
        sizes = {k: float(v) for k, v in header["sizes"].items()}
    except (TypeError, ValueError, AttributeError) as exc:
        raise ObjectFileError(f"{header_file}: bad frames or sizes ({exc})") from exc
    return PartObject(header["category"], parts, header["params"], frames, sizes)


def _read_header(file: Path) -> dict[str, Any]:
    if not file.is_file():
        raise ObjectFileError(f"{file}: missing; not a saved partwarp object directory")
    try:
        text = file.read_text()
    except UnicodeDecodeError as exc:
        raise ObjectFileError(f"{file}: not valid JSON ({exc})") from exc
    header = parse_header(text, FORMAT_NAME, FORMAT_VERSION, where=file, error=ObjectFileError)
    expected = {"category": str, "parts": list, "params": dict, "frames": dict, "sizes": dict}
    for key, kind in expected.items():
        if not isinstance(header.get(key), kind):
            raise ObjectFileError(f"{file}: field {key!r} missing or not a {kind.__name__}")
    bad = [p for p in header["parts"] if not isinstance(p, str) or not _PART_NAME.fullmatch(p)]
    if bad or not header["parts"]:
        raise ObjectFileError(f"{file}: part list {header['parts']!r} is empty or has bad names")
    return header


def _read_pieces(arrays: Mapping[str, np.ndarray], name: str,
                 file: Path) -> tuple[trimesh.Trimesh, ...]:
    try:
        vertices = arrays[f"{name}/vertices"]
        faces = arrays[f"{name}/faces"]
        vertex_counts = arrays[f"{name}/vertex_counts"]
        face_counts = arrays[f"{name}/face_counts"]
    except KeyError as exc:
        raise ObjectFileError(f"{file}: no collision pieces for part {name!r} ({exc})") from exc
    if (vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3
            or vertex_counts.sum() != len(vertices) or face_counts.sum() != len(faces)
            or len(vertex_counts) != len(face_counts)):
        raise ObjectFileError(f"{file}: inconsistent collision arrays for part {name!r}")
    pieces = []
    for v, f in zip(np.split(vertices, np.cumsum(vertex_counts)[:-1]),
                    np.split(faces, np.cumsum(face_counts)[:-1]), strict=True):
        if len(v) == 0:  # np.split of a part without pieces
            continue
        if f.min() < 0 or f.max() >= len(v):
            raise ObjectFileError(f"{file}: piece of part {name!r} has face indices out of range")
        pieces.append(trimesh.Trimesh(v, f, process=False))
    return tuple(pieces)


def _read_obj(file: Path) -> trimesh.Trimesh:
    if not file.is_file():
        raise ObjectFileError(f"{file}: missing part mesh")
    try:
        mesh = trimesh.load(file, file_type="obj", force="mesh", process=False,
                            maintain_order=True)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise ObjectFileError(f"{file}: not a readable OBJ mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ObjectFileError(f"{file}: not a mesh with faces")
    return mesh


def _remove_saved_parts(folder: Path) -> None:
    try:
        old = _read_header(folder / "object.json")
    except ValueError:
        return  # not a saved object: nothing of ours to clean up
    for name in old["parts"]:
        (folder / f"{name}.obj").unlink(missing_ok=True)


def _obj_text(mesh: trimesh.Trimesh) -> str:
    buffer = io.StringIO()
    np.savetxt(buffer, mesh.vertices, fmt="v %.17g %.17g %.17g")  # 17 digits: exact float64
    np.savetxt(buffer, mesh.faces + 1, fmt="f %d %d %d")
    return buffer.getvalue()


def _stack(arrays: list[np.ndarray], empty_shape: tuple[int, int], dtype) -> np.ndarray:
    if not arrays:
        return np.zeros(empty_shape, dtype=dtype)
    return np.vstack(arrays).astype(dtype)
