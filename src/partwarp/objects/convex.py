"""Convex decomposition of imported meshes (CoACD), cached on disk.

Built-in families make their convex pieces from their own primitives; meshes a user brings
get them from CoACD once, and later calls read them back from a cache file keyed by the mesh
and the options. Cache files are npz archives (no pickle) named ``<sha256>.npz``.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from partwarp.cache import cache_root
from partwarp.fileformat import load_arrays, write_arrays

CACHE_VERSION = 1  # bump when the stored content changes meaning

DEFAULT_OPTIONS: dict[str, Any] = {
    "threshold": 0.08,
    "resolution": 400,
    "mcts_iterations": 25,
    "mcts_max_depth": 2,
    "mcts_nodes": 10,
    "preprocess_mode": "auto",
    "seed": 0,
}
"""CoACD options used unless overridden. Measured on a 2-core machine under load: about 3 s
for a train mug's cup (21 pieces, its inside stays empty), about 1 s for its handle, under
0.5 s for a rack's trunk or peg; CoACD's own defaults take 6-7 s per mug part. ``threshold``
is CoACD's concavity bound (fraction of the bounding-box diagonal); ``preprocess_mode="auto"``
remeshes non-manifold input first, which real (e.g. ShapeNet) meshes need."""


def default_cache_dir() -> Path:
    """``convex`` under :func:`partwarp.cache.cache_root` (``$PARTWARP_CACHE``,
    ``$XDG_CACHE_HOME/partwarp`` or ``~/.cache/partwarp``)."""
    return cache_root() / "convex"


def convex_pieces(mesh: trimesh.Trimesh, cache_dir: str | Path | None = None,
                  **coacd_options: Any) -> list[trimesh.Trimesh]:
    """Convex, watertight pieces whose union approximates the solid of ``mesh``.

    Runs ``coacd.run_coacd`` with ``DEFAULT_OPTIONS`` updated by ``coacd_options`` and takes
    the convex hull of every piece (CoACD's pieces are not guaranteed to be closed); pieces too
    flat to have a hull are dropped. The result is stored in ``cache_dir`` (default
    :func:`default_cache_dir`) and returned from there by later calls with the same vertices,
    faces and options; a corrupt cache file is recomputed.
    """
    import coacd

    accepted = set(inspect.signature(coacd.run_coacd).parameters) - {"mesh"}
    unknown = sorted(set(coacd_options) - accepted)
    if unknown:
        raise ValueError(f"unknown CoACD options {unknown}; accepted: {sorted(accepted)}")
    options = {**DEFAULT_OPTIONS, **coacd_options}
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    file = folder / f"{_cache_key(vertices, faces, options)}.npz"
    stored = _read_cache(file)
    if stored is None:
        coacd.set_log_level("error")
        raw = coacd.run_coacd(coacd.Mesh(vertices, faces), **options)
        stored = _hull_arrays([v for v, _ in raw])
        _write_cache(file, stored)
    return [trimesh.Trimesh(v, f, process=False) for v, f in zip(*stored, strict=True)]


def _cache_key(vertices: np.ndarray, faces: np.ndarray, options: dict[str, Any]) -> str:
    digest = hashlib.sha256()
    digest.update(json.dumps({"cache_version": CACHE_VERSION, **options},
                             sort_keys=True).encode())
    digest.update(vertices.tobytes())
    digest.update(faces.tobytes())
    return digest.hexdigest()


def _hull_arrays(point_sets: list[np.ndarray]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    vertices, faces = [], []
    for points in point_sets:
        try:
            hull = trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))
        except Exception:  # qhull rejects flat point sets: such a piece has no volume
            continue
        if hull.is_watertight and hull.volume > 0:
            vertices.append(np.asarray(hull.vertices, dtype=np.float64))
            faces.append(np.asarray(hull.faces, dtype=np.int64))
    return vertices, faces


def _read_cache(file: Path) -> tuple[list[np.ndarray], list[np.ndarray]] | None:
    if not file.is_file():
        return None
    try:
        data = load_arrays(file, what="convex-piece cache")
        vertices, faces = data["vertices"], data["faces"]
        v_split = np.cumsum(data["vertex_counts"])[:-1]
        f_split = np.cumsum(data["face_counts"])[:-1]
        return np.split(vertices, v_split), np.split(faces, f_split)
    except (KeyError, ValueError) as exc:  # ValueError includes FormatError: damaged file
        warnings.warn(f"{file}: unreadable convex-piece cache, recomputing ({exc})",
                      stacklevel=3)
        return None


def _write_cache(file: Path, stored: tuple[list[np.ndarray], list[np.ndarray]]) -> None:
    vertices, faces = stored
    if not vertices:
        raise ValueError("CoACD returned no piece with volume; is the mesh degenerate?")
    file.parent.mkdir(parents=True, exist_ok=True)
    # write then rename, so parallel workers never read a half-written file
    fd, tmp = tempfile.mkstemp(dir=file.parent, suffix=".tmp.npz")
    os.close(fd)
    write_arrays(tmp, {"vertices": np.vstack(vertices), "faces": np.vstack(faces),
                       "vertex_counts": np.array([len(v) for v in vertices], dtype=np.int64),
                       "face_counts": np.array([len(f) for f in faces], dtype=np.int64)},
                 compress=False)
    os.replace(tmp, file)
