"""Reading and writing point clouds: .npy (N, 3), .ply (ascii or binary), .pcd (ascii or binary).

Every reader returns an (N, 3) float64 array and raises ValueError naming the file and the
problem (unknown extension, unreadable content, wrong shape, NaN/inf, no points).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from partwarp.geometry import check_points

CLOUD_EXTENSIONS = (".npy", ".ply", ".pcd")


def load_cloud(path: str | Path) -> np.ndarray:
    """Read a point cloud file as (N, 3) float64 (metres, as stored)."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in CLOUD_EXTENSIONS:
        raise ValueError(f"{path}: unknown point-cloud extension {ext!r}; "
                         f"use one of {', '.join(CLOUD_EXTENSIONS)}")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        if ext == ".npy":
            points = np.load(path, allow_pickle=False)
        elif ext == ".ply":
            points = _read_ply(path)
        else:
            points = _read_pcd(path)
    except ValueError as exc:
        raise ValueError(f"{path}: cannot read point cloud ({exc})") from exc
    except OSError as exc:
        raise ValueError(f"{path}: cannot read point cloud ({exc})") from exc
    return check_points(points, name=str(path))


def save_cloud(path: str | Path, points: np.ndarray, binary: bool = False) -> None:
    """Write (N, 3) points as .npy, .ply or .pcd (ascii unless ``binary``; .npy is binary)."""
    path = Path(path)
    points = check_points(points, "points to save")
    ext = path.suffix.lower()
    if ext == ".npy":
        np.save(path, points)
    elif ext == ".ply":
        import trimesh

        data = trimesh.PointCloud(points).export(file_type="ply",
                                                 encoding="binary" if binary else "ascii")
        path.write_bytes(data if isinstance(data, bytes) else data.encode())
    elif ext == ".pcd":
        _write_pcd(path, points, binary)
    else:
        raise ValueError(f"{path}: unknown point-cloud extension {ext!r}; "
                         f"use one of {', '.join(CLOUD_EXTENSIONS)}")


def _read_ply(path: Path) -> np.ndarray:
    import trimesh

    loaded = trimesh.load(path, file_type="ply", process=False)
    vertices = getattr(loaded, "vertices", None)
    if vertices is None:
        raise ValueError("the PLY file holds no vertices")
    return np.asarray(vertices, dtype=np.float64)


_PCD_TYPES = {("F", 4): "<f4", ("F", 8): "<f8", ("I", 1): "<i1", ("I", 2): "<i2",
              ("I", 4): "<i4", ("U", 1): "<u1", ("U", 2): "<u2", ("U", 4): "<u4"}


def _read_pcd(path: Path) -> np.ndarray:
    """PCD v0.7 with DATA ascii or binary (not binary_compressed); x, y, z columns."""
    raw = path.read_bytes()
    header: dict[str, list[str]] = {}
    offset = 0
    while "DATA" not in header:
        end = raw.find(b"\n", offset)
        if end < 0:
            raise ValueError("PCD header has no DATA line")
        line = raw[offset:end].decode("ascii", errors="replace").strip()
        offset = end + 1
        if line and not line.startswith("#"):
            key, *values = line.split()
            header[key.upper()] = values
    fields = header.get("FIELDS", [])
    if not {"x", "y", "z"} <= set(fields):
        raise ValueError(f"PCD fields {fields} lack x, y, z")
    n = int(header.get("POINTS", header.get("WIDTH", ["0"]))[0])
    sizes, types = header.get("SIZE", []), header.get("TYPE", [])
    counts = header.get("COUNT", ["1"] * len(fields))
    if not len(sizes) == len(types) == len(counts) == len(fields):
        raise ValueError("PCD header FIELDS/SIZE/TYPE/COUNT disagree")
    mode = header["DATA"][0].lower()
    if mode == "ascii":
        table = np.loadtxt(raw[offset:].decode("ascii").splitlines(), ndmin=2)
        columns = np.cumsum([0] + [int(c) for c in counts])
        table = table[:n]
        return np.stack([table[:, columns[fields.index(a)]] for a in "xyz"], axis=1)
    if mode == "binary":
        try:
            dtype = np.dtype([(name, _PCD_TYPES[(t.upper(), int(s))], (int(c),))
                              for name, s, t, c in zip(fields, sizes, types, counts, strict=True)])
        except KeyError as exc:
            raise ValueError(f"unsupported PCD field type {exc}") from exc
        if len(raw) - offset < n * dtype.itemsize:
            raise ValueError(f"PCD binary data is truncated (expected {n} points)")
        records = np.frombuffer(raw, dtype=dtype, count=n, offset=offset)
        return np.stack([records[a][:, 0] for a in "xyz"], axis=1).astype(np.float64)
    raise ValueError(f"PCD DATA {mode!r} is not supported (use ascii or binary)")


def _write_pcd(path: Path, points: np.ndarray, binary: bool) -> None:
    header = ("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\n"
              "SIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\n"
              f"WIDTH {len(points)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(points)}\n"
              f"DATA {'binary' if binary else 'ascii'}\n")
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        if binary:
            f.write(points.astype("<f8").tobytes())
        else:
            np.savetxt(f, points, fmt="%.9g")
