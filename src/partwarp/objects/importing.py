"""Importing users' meshes as part-labelled objects.

Mesh import (``load_mesh``) reads one file, turns it upright (+z up), scales it to metres and
repairs it (:mod:`partwarp.objects.repair`); it never refuses a mesh only because it is not
watertight, but refuses an empty, degenerate or flat one. ``load_part_folder`` reads one file
per part, ``import_mesh`` splits one mesh with a geometric segmenter
(:mod:`partwarp.objects.segment`), ``load_objects`` reads a folder of either. The two object
readers check the object: its size must be plausible for the category
(:mod:`partwarp.objects.plausible`), its up axis is detected from the geometry or checked
against it (:mod:`partwarp.objects.upright`), and a split that looks wrong gets a warning.
What they found is in the object's ``params``: ``up`` (the file's axis that became +z),
``up_detected``, ``up_evidence``, ``scale``, ``size_cm`` (upright bounding box) and, for a
split mesh, ``segmentation`` (:class:`partwarp.objects.segment.SegmentStats`). Imported
objects get the task frames and sizes measured on their parts (:mod:`partwarp.objects.frames`).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from partwarp.objects.base import Part, PartObject
from partwarp.objects.convex import part_pieces
from partwarp.objects.frames import measure_frames
from partwarp.objects.plausible import check_size, segmentation_warnings
from partwarp.objects.registry import FAMILIES
from partwarp.objects.repair import repair_mesh
from partwarp.objects.segment import SEGMENTERS, segment_mesh, segment_stats
from partwarp.objects.sources import read_settings, resolve_category
from partwarp.objects.upright import AUTO, UpAxis, resolve_up, up_rotation

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")

BASE_HEIGHT_FRACTION = 0.005
"""Vertices within this fraction of the height above the lowest one form the object's base."""

FLAT_RATIO = 1e-6
"""A mesh whose thinnest spread is below this fraction of its widest is flat (degenerate)."""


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

    Raises ValueError naming the file when it is missing, not a readable mesh, has no faces,
    has NaN / inf vertices, only zero-area faces or all its vertices in one plane, or when
    ``up`` / ``scale`` are invalid (``up`` is one of the six axes: detecting it needs the
    category, :func:`import_mesh` and :func:`load_part_folder` do).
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
    raw = trimesh.Trimesh(vertices, loaded.faces, process=False)
    if not (raw.area_faces > 0).any():
        raise ValueError(f"{path}: degenerate mesh: all {len(raw.faces)} faces have zero area")
    mesh = repair_mesh(raw)
    spread = np.linalg.svd(mesh.vertices - mesh.vertices.mean(axis=0), compute_uv=False)
    if spread[2] <= FLAT_RATIO * spread[0]:
        raise ValueError(f"{path}: flat mesh: all its vertices lie in one plane (an object "
                         "needs a volume)")
    return mesh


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


def load_objects(folder: str | Path, category: str | None = None, *, up: str | None = None,
                 scale: float | None = None, collision: bool = True) -> list[PartObject]:
    """Every object in ``folder``: sub-folders of part meshes, then single mesh files.

    Sub-folders are read by :func:`load_part_folder`, mesh files by :func:`import_mesh`, both
    in sorted order. The category, ``up`` and ``scale`` (as in :func:`load_part_folder`) are
    the arguments given, else those of ``object.json`` files (the folder's, then a sub-folder's
    own: :mod:`partwarp.objects.sources`), else the readers' defaults (``up`` detected, scale 1);
    a category given must agree with the files'. Each object's ``params`` add where it came
    from: ``"source": "<folder's name>/<entry>"``. ``collision`` as in :func:`load_part_folder`.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder of objects")
    shared = read_settings(folder)
    entries = sorted(folder.iterdir())
    entries = [p for p in entries if p.is_dir()] + [
        p for p in entries if p.is_file() and p.suffix.lower() in MESH_SUFFIXES]
    objects = []
    for entry in entries:
        settings = read_settings(entry, shared) if entry.is_dir() else shared
        kind = resolve_category(category, settings, entry)
        chosen = {"up": settings.get("up") if up is None else up,
                  "scale": settings.get("scale") if scale is None else scale}
        options: dict[str, Any] = {k: v for k, v in chosen.items() if v is not None}
        read = load_part_folder if entry.is_dir() else import_mesh
        obj = read(entry, kind, collision=collision, **options)
        objects.append(_recorded(obj, {"source": f"{folder.name}/{entry.name}"}))
    if not objects:
        raise ValueError(f"{folder}: no object folders or mesh files")
    return objects


def load_part_folder(path: str | Path, category: str | None = None, *, up: str = AUTO,
                     scale: float = 1.0, recenter: bool = True, collision: bool = True,
                     cache_dir: str | Path | None = None) -> PartObject:
    """An object from a folder holding one mesh file per part (part name = file stem).

    E.g. ``kettle_3/{body,handle,lid,spout}.obj``. ``category`` defaults to the folder's name.
    When it names a known family (``partwarp.objects.FAMILIES``), every part of the family must
    be present (one ValueError lists the missing and the found parts) and other mesh files
    are ignored with a warning; parts then follow the family's order, otherwise the files'
    sorted order. Files that are not meshes (by suffix, e.g. ``.mtl``, ``.json``) are ignored.
    ``up`` (default ``"auto"``: detected) and ``scale`` are as in :func:`load_mesh`; the object
    is checked as the module doc says (ValueError, or its subclasses
    ``plausible.ImplausibleSizeError`` and ``upright.UpAxisError``). ``recenter`` moves all
    parts by one translation so the origin is at the centre of the base (:func:`base_center`).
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
    meshes = {name: load_mesh(file, up="z", scale=scale) for name, file in files.items()}
    meshes, found = _upright(meshes, category, up, scale, str(folder))
    return _recorded(_assemble(category, meshes, recenter, collision, cache_dir), found)


def import_mesh(path: str | Path, category: str, *, up: str = AUTO, scale: float = 1.0,
                recenter: bool = True, collision: bool = True,
                cache_dir: str | Path | None = None) -> PartObject:
    """An object from one mesh file, split into the category's parts.

    Categories with a geometric segmenter (``partwarp.objects.segment.SEGMENTERS``: mug, rack)
    are split by it; a known family with a single part takes the whole mesh as that part.
    Other categories raise ValueError (use :func:`load_part_folder` with one file per part).
    Arguments and checks are as in :func:`load_part_folder`; the file is read by
    :func:`load_mesh`. A split that looks wrong (``plausible.segmentation_warnings``) warns.
    """
    family = FAMILIES.get(category)
    single_part = family is not None and len(family.part_names) == 1
    if category not in SEGMENTERS and not single_part:
        raise ValueError(
            f"no geometric segmenter for category {category!r} (available: "
            f"{sorted(SEGMENTERS)}); put one mesh file per part in a folder and use "
            "load_part_folder"
        )
    name = family.part_names[0] if family is not None and single_part else "mesh"
    upright, found = _upright({name: load_mesh(path, up="z", scale=scale)}, category, up, scale,
                              str(path))
    if name != "mesh":
        return _recorded(_assemble(category, upright, recenter, collision, cache_dir), found)
    meshes = segment_mesh(upright[name], category)
    stats = segment_stats(meshes, category)
    for line in segmentation_warnings(stats, category):
        warnings.warn(f"{path}: the split into parts looks wrong: {line}", stacklevel=2)
    found["segmentation"] = dataclasses.asdict(stats)
    return _recorded(_assemble(category, meshes, recenter, collision, cache_dir), found)


def _upright(meshes: Mapping[str, trimesh.Trimesh], category: str, up: str, scale: float,
             name: str) -> tuple[dict[str, trimesh.Trimesh], dict[str, Any]]:
    """Check the size, find or check the up axis and turn the file-frame ``meshes`` upright;
    also return the record of what was found, for the object's params."""
    box = trimesh.util.concatenate(list(meshes.values())).extents
    check_size(box, category, name)
    axis: UpAxis = resolve_up(meshes, category, up, name)
    rotation = up_rotation(axis.up)
    turned = {k: trimesh.Trimesh(rotation.apply(m.vertices), m.faces.copy(), process=False)
              for k, m in meshes.items()}
    size = trimesh.util.concatenate(list(turned.values())).extents
    found = {"up": axis.up, "up_detected": axis.detected, "up_evidence": axis.evidence,
             "scale": scale, "size_cm": [round(100 * float(e), 2) for e in size]}
    return turned, found


def _recorded(obj: PartObject, found: Mapping[str, Any]) -> PartObject:
    """``obj`` with what the import found added to its params."""
    return dataclasses.replace(obj, params={**obj.params, **found})


def _assemble(category: str, meshes: Mapping[str, trimesh.Trimesh], recenter: bool,
              collision: bool, cache_dir: str | Path | None) -> PartObject:
    if recenter:
        offset = -base_center(list(meshes.values()))
        meshes = {name: _translated(m, offset) for name, m in meshes.items()}
    pieces = part_pieces(meshes, cache_dir) if collision else {name: () for name in meshes}
    parts = {name: Part(name, m, pieces[name]) for name, m in meshes.items()}
    frames, sizes = measure_frames(category, meshes)
    return PartObject(category, parts, frames=frames, sizes=sizes)


def _translated(mesh: trimesh.Trimesh, offset: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(mesh.vertices + offset, mesh.faces.copy(), process=False)
