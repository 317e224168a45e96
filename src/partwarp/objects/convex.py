"""Convex decomposition of imported meshes (CoACD), cached on disk.

Built-in families make their convex pieces from their own primitives; meshes a user brings
get them from CoACD once, and later calls read them back from a cache file keyed by the mesh
and the options. Cache files are npz archives (no pickle) named ``<sha256>.npz``.

CoACD decomposes closed surfaces. A watertight mesh goes in as it is, and its pieces fill its
solid. Any other mesh (a single-sided cup wall, a kettle part open where it meets the body, a
mesh with non-manifold edges) is first made a closed shell 2 mm thick around its surface
(:func:`partwarp.objects.shell.closed_solid`), and its pieces cover that shell. CoACD's own
remeshing would make such a shell too, but from a voxel grid: 20k-240k triangles out of
100-7000, whose decomposition took nearly all of an import's time (15-50 s CPU a part).
CoACD runs in a child process, which a crash of CoACD does not take the caller down with.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
import subprocess
import sys
import tempfile
import warnings
from collections.abc import Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor, wait
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from tqdm import tqdm

from partwarp.cache import cache_root
from partwarp.fileformat import load_arrays, write_arrays
from partwarp.objects.shell import closed_solid

CACHE_VERSION = 2  # bump when the stored content changes meaning (2: open meshes as shells)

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
the bounding-box diagonal). ``preprocess_mode="off"``: CoACD gets closed surfaces only
(:func:`~partwarp.objects.shell.closed_solid`), which need no remeshing, even where one
intersects itself. With that, 25 MCTS iterations took 10-30% more CPU than 10 on 7 real mugs and 2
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

    An open mesh stands for a shell around its surface
    (:func:`~partwarp.objects.shell.closed_solid`).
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
        stored = _hull_arrays(_run_coacd(closed_solid(mesh), options))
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
        futures = {name: pool.submit(decompose, name) for name in order}
        pending = set(futures.values())
        while pending:  # the bar's clock ticks while a part takes long
            pending = wait(pending, timeout=1.0).not_done
            bar.refresh()
        return {name: futures[name].result() for name in meshes}


_COACD = """\
import json, sys
import coacd, numpy as np
mesh = np.load(sys.argv[1])
coacd.set_log_level("error")
pieces = coacd.run_coacd(coacd.Mesh(mesh["vertices"], mesh["faces"]), **json.loads(sys.argv[2]))
np.savez(sys.argv[3], *[np.asarray(v, dtype=np.float64) for v, _ in pieces])
"""


def _run_coacd(closed: trimesh.Trimesh, options: dict[str, Any]) -> list[np.ndarray]:
    """The vertices of CoACD's pieces of the closed mesh ``closed``, computed in a process of
    its own: on some input it does not remesh CoACD crashes the process. After a crash it runs
    again, remeshing first (``preprocess_mode="auto"``)."""
    with tempfile.TemporaryDirectory() as tmp:
        given, out = Path(tmp) / "mesh.npz", Path(tmp) / "pieces.npz"
        np.savez(given, vertices=np.asarray(closed.vertices, dtype=np.float64),
                 faces=np.asarray(closed.faces, dtype=np.int64))
        for mode in dict.fromkeys([options["preprocess_mode"], "auto"]):
            run = subprocess.run([sys.executable, "-c", _COACD, str(given),
                                  json.dumps({**options, "preprocess_mode": mode}), str(out)],
                                 capture_output=True, text=True)
            if run.returncode == 0:
                with np.load(out) as pieces:
                    return [pieces[f"arr_{i}"] for i in range(len(pieces.files))]
            if run.returncode > 0:  # an error, not a crash: it would fail again
                break
    raise RuntimeError(f"CoACD failed on a closed mesh of {len(closed.faces)} faces "
                       f"(exit code {run.returncode}): {run.stderr.strip()[-500:]}")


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
