"""Importing users' meshes as part-labelled objects.

Mesh import (``load_mesh``) reads one file, turns it upright (+z up), scales it to metres and
repairs it (:mod:`partwarp.objects.repair`); it never refuses a mesh only because it is not
watertight. ``load_part_folder`` reads one file per part, ``import_mesh`` splits one mesh with
a geometric segmenter (:mod:`partwarp.objects.segment`), ``load_objects`` reads a folder of
either.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from partwarp.objects.base import Part, PartObject
from partwarp.objects.convex import part_pieces
from partwarp.objects.registry import FAMILIES
from partwarp.objects.repair import repair_mesh
from partwarp.objects.segment import SEGMENTERS, segment_mesh

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")

BASE_HEIGHT_FRACTION = 0.005
"""Vertices within this fraction of the height above the lowest one form the object's base."""

# Rotation that takes the named source up axis to +z (the smallest rotation; -z flips about x).
# For "y" this is +90 deg about x: (x, y, z) -> (x, -z, y).
_UP_ROTATIONS = {
    "z": Rotation.identity(),
    "-z": Rotation.from_euler("x", 180, degrees=True),
    "y": Rotation.from_euler("x", 90, degrees=True),
    "-y": Rotation.from_euler("x", -90, degrees=True),
    "x": Rotation.from_euler("y", -90, degrees=True),
    "-x": Rotation.from_euler("y", 90, degrees=True),
}


# ---------------------------------------------------------------------------------------------
# Single meshes


def load_mesh(path: str | Path, *, up: str = "z", scale: float = 1.0) -> trimesh.Trimesh:
    """Read a mesh file (obj, ply, stl, glb, gltf, off), make it +z up in metres, repair it.

    ``up`` names the file's up direction (``x``, ``y``, ``z``, ``-x``, ``-y``, ``-z``; ShapeNet
    and glTF are ``y``), which is rotated onto +z (``y``: (x, y, z) -> (x, -z, y)); ``scale``
    then multiplies all coordinates (e.g. 0.001 for a file in millimetres). Scenes are
    concatenated into one mesh. Repairs are those of
    :func:`partwarp.objects.repair.repair_mesh`; the result may still be open
    (``is_watertight`` False), which is accepted.

    Raises ValueError naming the file when it is missing, not a readable mesh, has no faces or
    has NaN / inf vertices, or when ``up`` / ``scale`` are invalid.
    """
    path = Path(path)
    rotation = up_rotation(up)
    if not np.isfinite(scale) or scale <= 0:
        raise ValueError(f"scale must be a positive number, got {scale}")
    if not path.is_file():
        raise ValueError(f"{path}: no such mesh file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"{path}: unsupported mesh format {path.suffix!r}; "
                         f"use one of {', '.join(MESH_SUFFIXES)}")
    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise ValueError(f"{path}: not a readable mesh ({type(exc).__name__}: {exc})") from exc
    if not isinstance(loaded, trimesh.Trimesh):
        raise ValueError(f"{path}: contains no triangle mesh (got {type(loaded).__name__})")
    if len(loaded.faces) == 0:
        raise ValueError(f"{path}: not a mesh, or a mesh without faces")
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise ValueError(f"{path}: {bad} vertices have NaN or inf coordinates")
    vertices = rotation.apply(vertices) * scale
    return repair_mesh(trimesh.Trimesh(vertices, loaded.faces, process=False))


def up_rotation(up: str) -> Rotation:
    """The rotation taking the source up axis ``up`` (e.g. ``"y"``, ``"-x"``) onto +z."""
    if up not in _UP_ROTATIONS:
        raise ValueError(f"up must be one of {sorted(_UP_ROTATIONS)}, got {up!r}")
    return _UP_ROTATIONS[up]


def base_center(meshes: list[trimesh.Trimesh]) -> np.ndarray:
    """The centre of the base of the object made of ``meshes``: a (3,) point.

    x and y: centre of the bounding box of the base (the vertices within
    ``BASE_HEIGHT_FRACTION`` of the height above the lowest one), so a protruding handle or
    spout does not pull it off the body's axis; z: the lowest vertex.
    """
    points = np.vstack([m.vertices for m in meshes])
    z_min, z_max = points[:, 2].min(), points[:, 2].max()
    base = points[points[:, 2] <= z_min + BASE_HEIGHT_FRACTION * (z_max - z_min)]
    xy = 0.5 * (base[:, :2].min(axis=0) + base[:, :2].max(axis=0))
    return np.array([xy[0], xy[1], z_min])


# ---------------------------------------------------------------------------------------------
# Part-labelled objects from users' files


def load_objects(folder: str | Path, category: str, *, up: str = "z",
                 scale: float = 1.0) -> list[PartObject]:
    """Every object in ``folder``: sub-folders of part meshes, then single mesh files.

    Sub-folders are read by :func:`load_part_folder`, mesh files by :func:`import_mesh`, both
    in sorted order, with ``up`` and ``scale`` as in :func:`load_mesh`.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder of objects")
    entries = sorted(folder.iterdir())
    objects = [load_part_folder(p, category, up=up, scale=scale) for p in entries if p.is_dir()]
    objects += [import_mesh(p, category, up=up, scale=scale) for p in entries
                if p.is_file() and p.suffix.lower() in MESH_SUFFIXES]
    if not objects:
        raise ValueError(f"{folder}: no object folders or mesh files")
    return objects


def load_part_folder(path: str | Path, category: str | None = None, *, up: str = "z",
                     scale: float = 1.0, recenter: bool = True, collision: bool = True,
                     cache_dir: str | Path | None = None) -> PartObject:
    """An object from a folder holding one mesh file per part (part name = file stem).

    E.g. ``kettle_3/{body,handle,lid,spout}.obj``. ``category`` defaults to the folder's name.
    When it names a known family (``partwarp.objects.FAMILIES``), every part of the family must
    be present (one ValueError lists the missing and the found parts) and other mesh files
    are ignored with a warning; parts then follow the family's order, otherwise the files'
    sorted order. Files that are not meshes (by suffix, e.g. ``.mtl``, ``.json``) are ignored.
    ``up`` and ``scale`` are as in :func:`load_mesh`. ``recenter`` moves all parts by one
    translation so the origin is at the centre of the base (:func:`base_center`).
    ``collision`` computes convex pieces per part (:func:`partwarp.objects.convex.convex_pieces`,
    cached in ``cache_dir``); without it parts have no pieces.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder of part meshes")
    files: dict[str, Path] = {}
    for file in sorted(folder.iterdir()):
        if file.is_file() and file.suffix.lower() in MESH_SUFFIXES:
            if file.stem in files:
                raise ValueError(f"{folder}: two mesh files for part {file.stem!r}: "
                                 f"{files[file.stem].name} and {file.name}")
            files[file.stem] = file
    category = folder.name if category is None else category
    family = FAMILIES.get(category)
    if family is not None:
        missing = [p for p in family.part_names if p not in files]
        if missing:
            raise ValueError(
                f"{folder}: category {category!r} needs parts {list(family.part_names)}; "
                f"missing {missing} (found mesh files for {sorted(files)})"
            )
        extra = sorted(set(files) - set(family.part_names))
        if extra:
            warnings.warn(f"{folder}: ignoring mesh files {extra}, not parts of {category!r}",
                          stacklevel=2)
        files = {p: files[p] for p in family.part_names}
    elif not files:
        raise ValueError(f"{folder}: no mesh files ({', '.join(MESH_SUFFIXES)})")
    meshes = {name: load_mesh(file, up=up, scale=scale) for name, file in files.items()}
    return _assemble(category, meshes, recenter, collision, cache_dir)


def import_mesh(path: str | Path, category: str, *, up: str = "z", scale: float = 1.0,
                recenter: bool = True, collision: bool = True,
                cache_dir: str | Path | None = None) -> PartObject:
    """An object from one mesh file, split into the category's parts.

    Categories with a geometric segmenter (``partwarp.objects.segment.SEGMENTERS``: mug, rack)
    are split by it; a known family with a single part takes the whole mesh as that part.
    Other categories raise ValueError (use :func:`load_part_folder` with one file per part).
    Arguments are as in :func:`load_part_folder`; the file is read by :func:`load_mesh`.
    """
    family = FAMILIES.get(category)
    single_part = family is not None and len(family.part_names) == 1
    if category not in SEGMENTERS and not single_part:
        raise ValueError(
            f"no geometric segmenter for category {category!r} (available: "
            f"{sorted(SEGMENTERS)}); put one mesh file per part in a folder and use "
            "load_part_folder"
        )
    mesh = load_mesh(path, up=up, scale=scale)
    meshes = ({family.part_names[0]: mesh} if family is not None and single_part
              else segment_mesh(mesh, category))
    return _assemble(category, meshes, recenter, collision, cache_dir)


def _assemble(category: str, meshes: Mapping[str, trimesh.Trimesh], recenter: bool,
              collision: bool, cache_dir: str | Path | None) -> PartObject:
    if recenter:
        offset = -base_center(list(meshes.values()))
        meshes = {name: _translated(m, offset) for name, m in meshes.items()}
    pieces = part_pieces(meshes, cache_dir) if collision else {name: () for name in meshes}
    parts = {name: Part(name, m, pieces[name]) for name, m in meshes.items()}
    return PartObject(category, parts)


def _translated(mesh: trimesh.Trimesh, offset: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(mesh.vertices + offset, mesh.faces.copy(), process=False)
