"""Reading users' meshes and saving / loading part-labelled objects.

Mesh import (``load_mesh``) reads one file, turns it upright (+z up), scales it to metres and
repairs what real meshes (e.g. ShapeNet's) typically get wrong; it never refuses a mesh only
because it is not watertight. ``load_part_folder`` reads one file per part, ``import_mesh``
splits one mesh with a geometric segmenter (:mod:`partwarp.objects.segment`).

Saved object format (``save_object`` / ``load_object``), a directory holding:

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
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from partwarp.fileformat import check_header
from partwarp.geometry import check_pose
from partwarp.objects.base import Part, PartObject

FORMAT_NAME = "partwarp.object"
FORMAT_VERSION = 1

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf", ".off")

STRAY_AREA_FRACTION = 0.005
"""Connected components with less than this share of a mesh's total area are dropped as stray."""

HOLE_PERIMETER_FRACTION = 0.5
"""Boundary loops shorter than this fraction of the bounding-box diagonal are closed.

Longer loops are left open on purpose: on a single-sided cup the rim is a boundary loop, and
capping it would turn the cup into a solid.
"""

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

_PART_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")


# ---------------------------------------------------------------------------------------------
# Single meshes


def load_mesh(path: str | Path, up: str = "z", scale: float = 1.0) -> trimesh.Trimesh:
    """Read a mesh file (obj, ply, stl, glb, gltf, off), make it +z up in metres, repair it.

    ``up`` names the file's up direction (``x``, ``y``, ``z``, ``-x``, ``-y``, ``-z``; ShapeNet
    and glTF are ``y``), which is rotated onto +z (``y``: (x, y, z) -> (x, -z, y)); ``scale``
    then multiplies all coordinates (e.g. 0.001 for a file in millimetres). Scenes are
    concatenated into one mesh. Repairs are those of :func:`repair_mesh`; the result may still
    be open (``is_watertight`` False), which is accepted.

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


def repair_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A repaired copy of ``mesh``; watertight when the repairs can make it so.

    In order: merge coincident vertices; drop degenerate (zero-area) and duplicate faces
    (including the back face of a double-sided surface); drop stray connected components with
    less than ``STRAY_AREA_FRACTION`` of the total area; make the winding consistent; close
    boundary loops shorter than ``HOLE_PERIMETER_FRACTION`` of the bounding-box diagonal
    (:func:`close_holes`); orient normals outward.
    """
    mesh = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=False)
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency,
                                                      node_count=len(mesh.faces))
    component_area = np.bincount(labels, weights=mesh.area_faces)
    mesh.update_faces(component_area[labels] >= STRAY_AREA_FRACTION * component_area.sum())
    mesh.remove_unreferenced_vertices()
    trimesh.repair.fix_winding(mesh)
    mesh = close_holes(mesh, HOLE_PERIMETER_FRACTION * float(np.linalg.norm(mesh.extents)))
    trimesh.repair.fix_normals(mesh)
    return mesh


def close_holes(mesh: trimesh.Trimesh, max_perimeter: float) -> trimesh.Trimesh:
    """``mesh`` with each boundary loop shorter than ``max_perimeter`` closed by a fan.

    The fan joins the loop's vertices to a new vertex at their mean, with faces wound against
    the loop's edges so the filled surface keeps the mesh's orientation. Works for any loop
    length (trimesh's ``fill_holes`` only fills triangles and quads).
    """
    vertices, faces = [mesh.vertices], [mesh.faces]
    count = len(mesh.vertices)
    for loop in boundary_loops(mesh):
        points = mesh.vertices[loop]
        perimeter = np.linalg.norm(points - np.roll(points, -1, axis=0), axis=1).sum()
        if perimeter >= max_perimeter:
            continue
        vertices.append(points.mean(axis=0, keepdims=True))
        # boundary edge a->b lies in a face as a->b, so the new face must run b->a
        faces.append(np.column_stack([np.roll(loop, -1), loop, np.full(len(loop), count)]))
        count += 1
    if len(faces) == 1:
        return mesh
    return trimesh.Trimesh(np.vstack(vertices), np.vstack(faces), process=False)


def boundary_loops(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """Simple closed loops of boundary edges, each a (k,) vertex-index array in winding order.

    A boundary edge belongs to exactly one face. Where a boundary passes a vertex twice (two
    holes touching at a corner) it is split there into simple loops, so that filling each one
    with a fan keeps every edge manifold. Chains that do not close (only on non-manifold
    meshes) are skipped.
    """
    once = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    successors: dict[int, list[int]] = {}
    for a, b in mesh.edges[once].tolist():
        successors.setdefault(a, []).append(b)
    loops = []
    while successors:
        chain = [next(iter(successors))]
        position = {chain[0]: 0}
        while chain:
            vertex = chain[-1]
            if vertex not in successors:  # open chain: give it up
                break
            nxt = successors[vertex].pop()
            if not successors[vertex]:
                del successors[vertex]
            if nxt in position:  # closed a loop: cut it off the chain
                start = position[nxt]
                loop = chain[start:]
                for v in loop[1:]:
                    del position[v]
                del chain[start + 1:]
                if len(loop) >= 3:
                    loops.append(np.array(loop))
                if len(chain) == 1 and chain[0] not in successors:
                    break
            else:
                position[nxt] = len(chain)
                chain.append(nxt)
    return loops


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


def load_part_folder(path: str | Path, category: str | None = None, up: str = "z",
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
    from partwarp.objects import FAMILIES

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


def import_mesh(path: str | Path, category: str, up: str = "z", scale: float = 1.0,
                recenter: bool = True, collision: bool = True,
                cache_dir: str | Path | None = None) -> PartObject:
    """An object from one mesh file, split into the category's parts.

    Categories with a geometric segmenter (``partwarp.objects.segment.SEGMENTERS``: mug, rack)
    are split by it; a known family with a single part takes the whole mesh as that part.
    Other categories raise ValueError (use :func:`load_part_folder` with one file per part).
    Arguments are as in :func:`load_part_folder`; the file is read by :func:`load_mesh`.
    """
    from partwarp.objects import FAMILIES
    from partwarp.objects.segment import SEGMENTERS, segment_mesh

    family = FAMILIES.get(category)
    single_part = family is not None and len(family.part_names) == 1
    if category not in SEGMENTERS and not single_part:
        raise ValueError(
            f"no geometric segmenter for category {category!r} (available: "
            f"{sorted(SEGMENTERS)}); put one mesh file per part in a folder and use "
            "load_part_folder"
        )
    mesh = load_mesh(path, up=up, scale=scale)
    meshes = {family.part_names[0]: mesh} if single_part else segment_mesh(mesh, category)
    return _assemble(category, meshes, recenter, collision, cache_dir)


def _assemble(category: str, meshes: Mapping[str, trimesh.Trimesh], recenter: bool,
              collision: bool, cache_dir: str | Path | None) -> PartObject:
    if recenter:
        offset = -base_center(list(meshes.values()))
        meshes = {name: _translated(m, offset) for name, m in meshes.items()}
    if collision:
        from partwarp.objects.convex import convex_pieces

        pieces = {name: tuple(convex_pieces(m, cache_dir=cache_dir)) for name, m in meshes.items()}
    else:
        pieces = {name: () for name in meshes}
    parts = {name: Part(name, m, pieces[name]) for name, m in meshes.items()}
    return PartObject(category, parts)


def _translated(mesh: trimesh.Trimesh, offset: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(mesh.vertices + offset, mesh.faces.copy(), process=False)


# ---------------------------------------------------------------------------------------------
# Saving and loading part-labelled objects


def save_object(obj: PartObject, out_dir: str | Path, overwrite: bool = False) -> Path:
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
    np.savez(out / "collision.npz", **arrays)
    (out / "object.json").write_text(text)  # last: a directory with it is complete
    return out


def load_object(path: str | Path) -> PartObject:
    """Read an object written by :func:`save_object`; ValueError naming the file on problems."""
    folder = Path(path)
    header_file = folder / "object.json"
    header = _read_header(header_file)
    parts = {}
    with _open_npz(folder / "collision.npz") as arrays:
        for name in header["parts"]:
            mesh = _read_obj(folder / f"{name}.obj")
            parts[name] = Part(name, mesh, _read_pieces(arrays, name, folder / "collision.npz"))
    try:
        frames = {k: check_pose(np.array(v, dtype=np.float64), name=f"frame {k!r}")
                  for k, v in header["frames"].items()}
        sizes = {k: float(v) for k, v in header["sizes"].items()}
    except (TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"{header_file}: bad frames or sizes ({exc})") from exc
    return PartObject(header["category"], parts, header["params"], frames, sizes)


def _read_header(file: Path) -> dict[str, Any]:
    if not file.is_file():
        raise ValueError(f"{file}: missing; not a saved partwarp object directory")
    try:
        header = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{file}: not valid JSON ({exc})") from exc
    check_header(header, FORMAT_NAME, FORMAT_VERSION, file)
    expected = {"category": str, "parts": list, "params": dict, "frames": dict, "sizes": dict}
    for key, kind in expected.items():
        if not isinstance(header.get(key), kind):
            raise ValueError(f"{file}: field {key!r} missing or not a {kind.__name__}")
    bad = [p for p in header["parts"] if not isinstance(p, str) or not _PART_NAME.fullmatch(p)]
    if bad or not header["parts"]:
        raise ValueError(f"{file}: part list {header['parts']!r} is empty or has bad names")
    return header


def _open_npz(file: Path):
    if not file.is_file():
        raise ValueError(f"{file}: missing")
    try:
        return np.load(file, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{file}: not a readable npz archive ({exc})") from exc


def _read_pieces(arrays, name: str, file: Path) -> tuple[trimesh.Trimesh, ...]:
    try:
        vertices = arrays[f"{name}/vertices"]
        faces = arrays[f"{name}/faces"]
        vertex_counts = arrays[f"{name}/vertex_counts"]
        face_counts = arrays[f"{name}/face_counts"]
    except KeyError as exc:
        raise ValueError(f"{file}: no collision pieces for part {name!r} ({exc})") from exc
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{file}: corrupt data for part {name!r} ({exc})") from exc
    if (vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3
            or vertex_counts.sum() != len(vertices) or face_counts.sum() != len(faces)
            or len(vertex_counts) != len(face_counts)):
        raise ValueError(f"{file}: inconsistent collision arrays for part {name!r}")
    pieces = []
    for v, f in zip(np.split(vertices, np.cumsum(vertex_counts)[:-1]),
                    np.split(faces, np.cumsum(face_counts)[:-1]), strict=True):
        if len(v) == 0:  # np.split of a part without pieces
            continue
        if f.min() < 0 or f.max() >= len(v):
            raise ValueError(f"{file}: piece of part {name!r} has face indices out of range")
        pieces.append(trimesh.Trimesh(v, f, process=False))
    return tuple(pieces)


def _read_obj(file: Path) -> trimesh.Trimesh:
    if not file.is_file():
        raise ValueError(f"{file}: missing part mesh")
    try:
        mesh = trimesh.load(file, file_type="obj", force="mesh", process=False,
                            maintain_order=True)
    except Exception as exc:  # trimesh raises many types for malformed files
        raise ValueError(f"{file}: not a readable OBJ mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{file}: not a mesh with faces")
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
