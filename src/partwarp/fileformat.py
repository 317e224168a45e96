"""What every partwarp file format shares: its error, the header check, the ``.npz`` read/write.

A partwarp ``.npz`` holds arrays plus one 0-d unicode entry, the header: a JSON object with at
least ``format`` (the format's name) and ``version`` (int). Files are written and read without
pickled objects, so loading one never runs code. Each format raises its own subclass of
:class:`FormatError`, naming the file and what is wrong with it.
"""

from __future__ import annotations

import json
import tokenize
import zipfile
import zlib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

# what numpy raises on a truncated or damaged archive, or a file that is not one (flipped bytes
# can leave an unknown compression method or an .npy header that does not tokenize)
_DAMAGED = (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, NotImplementedError,
            tokenize.TokenError)
_T = TypeVar("_T")


class FormatError(ValueError):
    """A partwarp file that cannot be read: missing, damaged, foreign, or from a newer version."""


def check_header(meta: Any, format_name: str, version: int, where: object,
                 error: type[ValueError] = FormatError) -> dict:
    """Return ``meta`` if it is a dict naming ``format_name`` at a version we read, else raise
    ``error`` saying what ``where`` (a file or folder) is instead."""
    if not isinstance(meta, dict) or meta.get("format") != format_name:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise error(f"{where}: not a {format_name} file (format {found!r})")
    found = meta.get("version")
    if isinstance(found, int) and found > version:
        raise error(f"{where}: format version {found} is newer than this partwarp reads "
                    f"(versions 1..{version}) and not supported; upgrade partwarp")
    if not isinstance(found, int) or found < 1:
        raise error(f"{where}: format version {found!r} is not supported (this partwarp reads "
                    f"versions 1..{version})")
    return meta


def parse_header(text: str, format_name: str, version: int, *, where: object,
                 error: type[FormatError] = FormatError) -> dict:
    """The JSON header ``text`` of ``where``, checked by :func:`check_header`."""
    try:
        meta = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{where}: the {format_name} header is not valid JSON ({exc})") from exc
    return check_header(meta, format_name, version, where, error)


def _read(path: str | Path, take: Callable[[Any], _T], *, what: str,
          error: type[FormatError]) -> _T:
    path = Path(path)
    if not path.is_file():
        raise error(f"{path}: no such file")
    try:
        with np.load(path, allow_pickle=False) as data:
            return take(data)
    except _DAMAGED as exc:
        raise error(f"{path}: not a readable {what} file; damaged or truncated ({exc})") from exc


def load_arrays(path: str | Path, *, what: str = "npz",
                error: type[FormatError] = FormatError) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` at ``path`` (a ``what`` file, as error messages call it)."""
    return _read(path, lambda data: {k: data[k] for k in data.files}, what=what, error=error)


def npz_names(path: str | Path, *, error: type[FormatError] = FormatError) -> list[str]:
    """The entry names of the ``.npz`` at ``path``, loading none (pickled entries stay unread)."""
    return _read(path, lambda data: list(data.files), what="npz", error=error)


def read_npz(path: str | Path, format_name: str, version: int, *, header_key: str = "meta",
             error: type[FormatError] = FormatError) -> tuple[dict, dict[str, np.ndarray]]:
    """The checked header (under ``header_key``) and the other arrays of a partwarp ``.npz``."""
    arrays = load_arrays(path, what=format_name, error=error)
    if header_key not in arrays:
        raise error(f"{path}: not a {format_name} file (no readable {header_key!r} header)")
    meta = parse_header(str(arrays.pop(header_key)), format_name, version, where=path,
                        error=error)
    return meta, arrays


def write_arrays(path: str | Path, arrays: Mapping[str, np.ndarray], *,
                 compress: bool = True) -> None:
    """Write ``arrays`` as one ``.npz`` at exactly ``path``."""
    with open(path, "wb") as f:  # a file object: np.savez would append ".npz" to other names
        # numpy's stubs type **kwds as if allow_pickle could be among the names
        (np.savez_compressed if compress else np.savez)(f, **arrays)  # type: ignore[arg-type]


def write_npz(path: str | Path, meta: dict[str, Any], arrays: Mapping[str, np.ndarray], *,
              header_key: str = "meta") -> None:
    """Write a partwarp ``.npz``: ``meta`` (with ``format`` and ``version``) as the JSON header
    under ``header_key``, stored first, then ``arrays``; compressed."""
    write_arrays(path, {header_key: np.array(json.dumps(meta)), **arrays})
