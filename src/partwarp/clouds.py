"""Reading and writing point clouds: .npy (N, 3), .ply (ascii or binary), .pcd (ascii or binary).

Every reader returns an (N, 3) float64 array and raises ValueError naming the file and the
problem (unknown extension, unreadable content, no x, y or z field, fewer points than the header
declares, wrong shape, NaN/inf, no points). Whether the points could be an object in metres is
checked where they are fitted (:func:`partwarp.geometry.check_cloud`).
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
    except (ValueError, OSError) as exc:
        raise ValueError(f"{path}: cannot read point cloud: {exc}") from exc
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


_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2,
              "int16": 2, "uint16": 2, "int": 4, "uint": 4, "int32": 4, "uint32": 4,
              "float": 4, "float32": 4, "double": 8, "float64": 8}


def _read_ply(path: Path) -> np.ndarray:
    """The vertices of a PLY file whose header declares x, y and z, all of them present."""
    import trimesh

    raw = path.read_bytes()
    declared, properties, held = _ply_vertex_header(raw)
    missing = [axis for axis in "xyz" if axis not in properties]
    if missing:
        raise ValueError(f"its vertices lack {', '.join(missing)} (they declare "
                         f"{', '.join(properties) or 'no properties'})")
    if held is not None:  # trimesh would only say "unexpected length"
        _check_count(declared, held)
    loaded = trimesh.load(path, file_type="ply", process=False)
    vertices = getattr(loaded, "vertices", None)
    if vertices is None:
        raise ValueError("the PLY file holds no vertices")
    _check_count(declared, len(vertices))
    return np.asarray(vertices, dtype=np.float64)


def _check_count(declared: int, held: int) -> None:
    if held < declared:
        raise ValueError(f"the header declares {declared} points, the file holds only {held} "
                         "(truncated)")


def _ply_vertex_header(raw: bytes) -> tuple[int, list[str], int | None]:
    """The vertex count and property names a PLY header declares, and how many vertices the
    data holds when it is binary with vertices only (else None: trimesh counts them)."""
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise ValueError("not a PLY file (no 'ply' ... 'end_header' header)")
    lines = [line.split() for line in raw[:end].decode("ascii", errors="replace").splitlines()]
    elements: list[tuple[str, int, list[list[str]]]] = []
    encoding = "ascii"
    for words in lines:
        if words[:1] == ["format"] and len(words) > 1:
            encoding = words[1]
        elif words[:1] == ["element"] and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[:1] == ["property"] and elements:
            elements[-1][2].append(words[1:])
    vertex = next((e for e in elements if e[0] == "vertex"), None)
    if vertex is None:
        raise ValueError("its header declares no vertex element")
    _, declared, properties = vertex
    names = [p[-1] for p in properties]
    if (encoding == "ascii" or len(elements) > 1
            or any(p[0] not in _PLY_SIZES for p in properties)):  # a list, or an unknown type
        return declared, names, None
    body = len(raw) - (raw.find(b"\n", end) + 1)
    return declared, names, body // max(1, sum(_PLY_SIZES[p[0]] for p in properties))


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
        _check_count(n, len(table))
        table = table[:n]
        return np.stack([table[:, columns[fields.index(a)]] for a in "xyz"], axis=1)
    if mode == "binary":
        try:
            dtype = np.dtype([(name, _PCD_TYPES[(t.upper(), int(s))], (int(c),))
                              for name, s, t, c in zip(fields, sizes, types, counts, strict=True)])
        except KeyError as exc:
            raise ValueError(f"unsupported PCD field type {exc}") from exc
        _check_count(n, (len(raw) - offset) // dtype.itemsize)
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
