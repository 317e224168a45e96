"""Convex decomposition of imported meshes (CoACD), cached on disk.

Built-in families make their convex pieces from their own primitives; meshes a user brings
get them from CoACD once, and later calls read them back from a cache file keyed by the mesh
and the options. Cache files are npz archives (no pickle) named ``<sha256>.npz``.

CoACD decomposes closed surfaces. A watertight mesh goes in as it is, and its pieces fill its
solid. Any other mesh (a single-sided cup wall, a kettle part open where it meets the body, a
mesh with non-manifold edges) is first made a closed shell ``SHELL_THICKNESS_M`` thick around
its surface (:func:`closed_shell`), and its pieces cover that shell. CoACD's own remeshing
would make such a shell too, but from a voxel grid: 20k-240k triangles out of 100-7000, whose
decomposition took nearly all of an import's time (20-50 s a part, 2 cores).
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import sys
import tempfile
import warnings
from collections.abc import Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from tqdm import tqdm

from partwarp.cache import cache_root
from partwarp.fileformat import load_arrays, write_arrays

CACHE_VERSION = 2  # bump when the stored content changes meaning (2: open meshes as shells)

SHELL_THICKNESS_M = 2e-3
"""Thickness of the closed shell made around a mesh that is not watertight: 1 mm to each side
of its surface, as thick as CoACD's own remeshing made a cup's wall."""

DEFAULT_OPTIONS: dict[str, Any] = {
    "threshold": 0.08,
    "resolution": 400,
    "mcts_iterations": 10,
    "mcts_max_depth": 2,
    "mcts_nodes": 10,
    "preprocess_mode": "off",
    "seed": 0,
}
"""CoACD options used unless overridden. ``threshold`` is CoACD's concavity bound (fraction of
the bounding-box diagonal). ``preprocess_mode="off"``: CoACD gets closed surfaces only (a
watertight mesh or :func:`closed_shell`), which need no remeshing, even where they intersect
themselves. With that, 25 MCTS iterations took 10-30% more CPU than 10 on 7 real mugs and 2
kettles, for as much excess and 7% fewer pieces (``benchmarks/import_speed.py`` measures)."""


_show_progress: ContextVar[bool] = ContextVar("show_progress", default=False)


@contextmanager
def progress_shown(shown: bool = True) -> Iterator[None]:
    """Decompositions started in this block show a progress bar on stderr if ``shown`` (the
    command line turns it on around an import; library calls stay quiet)."""
    token = _show_progress.set(shown)
    try:
        yield
    finally:
        _show_progress.reset(token)


def default_cache_dir() -> Path:
    """``convex`` under :func:`partwarp.cache.cache_root` (``$PARTWARP_CACHE``,
    ``$XDG_CACHE_HOME/partwarp`` or ``~/.cache/partwarp``)."""
    return cache_root() / "convex"


def convex_pieces(mesh: trimesh.Trimesh, cache_dir: str | Path | None = None,
                  **coacd_options: Any) -> list[trimesh.Trimesh]:
    """Convex, watertight pieces whose union approximates the solid of ``mesh``.

    A mesh that is not watertight stands for the shell :func:`closed_shell` makes around it.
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
        closed = (_outward(mesh) if mesh.is_watertight and mesh.is_winding_consistent
                  else closed_shell(mesh))
        coacd.set_log_level("error")
        raw = coacd.run_coacd(coacd.Mesh(np.asarray(closed.vertices, dtype=np.float64),
                                         np.asarray(closed.faces, dtype=np.int64)), **options)
        stored = _hull_arrays([v for v, _ in raw])
        _write_cache(file, stored)
    return [trimesh.Trimesh(v, f, process=False) for v, f in zip(*stored, strict=True)]


def part_pieces(meshes: Mapping[str, trimesh.Trimesh], cache_dir: str | Path | None = None
                ) -> dict[str, tuple[trimesh.Trimesh, ...]]:
    """:func:`convex_pieces` of every part (name -> mesh), the parts decomposed side by side.

    One thread per CPU core (CoACD runs outside the GIL), largest parts first. Within
    :func:`progress_shown`, a bar on stderr names the parts being decomposed.
    """
    bar = tqdm(total=len(meshes), desc="convex pieces", unit="part", file=sys.stderr,
               disable=not _show_progress.get(), leave=False)
    running: list[str] = []

    def decompose(name: str) -> tuple[trimesh.Trimesh, ...]:
        running.append(name)
        bar.set_postfix_str(", ".join(running))
        pieces = tuple(convex_pieces(meshes[name], cache_dir=cache_dir))
        running.remove(name)
        bar.set_postfix_str(", ".join(running))
        bar.update()
        return pieces

    # the largest parts first, so that no core waits alone for a big part started last
    order = sorted(meshes, key=lambda name: -len(meshes[name].faces))
    with bar, ThreadPoolExecutor(min(len(meshes), os.cpu_count() or 1) or 1) as pool:
        done = dict(zip(order, pool.map(decompose, order), strict=True))
    return {name: done[name] for name in meshes}


def closed_shell(mesh: trimesh.Trimesh, thickness: float = SHELL_THICKNESS_M) -> trimesh.Trimesh:
    """A closed surface ``thickness`` thick around the surface of ``mesh``: its solid is the
    surface grown by ``thickness / 2`` to each side.

    The surface is first cut along every edge that does not join exactly two faces with
    opposite windings (its boundary, non-manifold edges, flipped faces) and at every vertex
    where faces meet only there, so each sheet is an oriented manifold. Each sheet is then
    copied ``thickness / 2`` out along its vertex normals and as far in (wound the other way),
    and the two copies are joined by a strip along every cut. The result is watertight and
    oriented; it intersects itself where the surface does or where it bends more tightly than
    ``thickness / 2``, which CoACD without remeshing takes.
    """
    sheets = _oriented_sheets(mesh)
    vertices, faces = np.asarray(sheets.vertices), np.asarray(sheets.faces)
    count = len(vertices)
    offset = sheets.vertex_normals * (thickness / 2)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)  # every face's edges, as wound
    _, edge, uses = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True,
                              return_counts=True)
    a, b = directed[uses[edge.ravel()] == 1].T  # cut edges, each used by one face
    strip = np.vstack([np.column_stack([b, a, a + count]),
                       np.column_stack([a + count, b + count, b])])
    return trimesh.Trimesh(np.vstack([vertices + offset, vertices - offset]),
                           np.vstack([faces, faces[:, ::-1] + count, strip]), process=False)


def _outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A closed ``mesh`` wound with its normals out (CoACD's volumes need it)."""
    if mesh.volume >= 0:
        return mesh
    return trimesh.Trimesh(mesh.vertices, np.asarray(mesh.faces)[:, ::-1], process=False)


def _oriented_sheets(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """``mesh`` with a vertex of its own for every fan of faces around each vertex, where faces
    in a fan join across edges that exactly two faces share with opposite windings."""
    faces = np.asarray(mesh.faces)
    corner = np.arange(faces.size).reshape(-1, 3)  # corner (face f, k) holds faces[f, k]
    start = corner.ravel()  # half-edge of corner c runs from it to the next corner of its face
    end = corner[:, [1, 2, 0]].ravel()
    _, edge, uses = np.unique(np.sort(faces.ravel()[np.column_stack([start, end])], axis=1),
                              axis=0, return_inverse=True, return_counts=True)
    edge = edge.ravel()
    twice = np.flatnonzero(uses[edge] == 2)
    pairs = twice[np.argsort(edge[twice], kind="stable")].reshape(-1, 2)
    h, g = pairs[:, 0], pairs[:, 1]
    v = faces.ravel()
    opposite = (v[start[h]] == v[end[g]]) & (v[end[h]] == v[start[g]])
    h, g = h[opposite], g[opposite]
    # h runs a -> b and g runs b -> a: their corners at a are one vertex, and at b
    links = np.concatenate([np.column_stack([start[h], end[g]]),
                            np.column_stack([end[h], start[g]])])
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])),
                       shape=(faces.size, faces.size))
    _, label = connected_components(graph, directed=False)
    first = np.zeros(label.max() + 1, dtype=np.int64)
    first[label[::-1]] = np.arange(faces.size)[::-1]  # one corner of each new vertex
    return trimesh.Trimesh(np.asarray(mesh.vertices)[v[first]], label.reshape(-1, 3),
                           process=False)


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
