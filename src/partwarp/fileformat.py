"""The header check every partwarp file format shares: the right format name, a known version."""

from __future__ import annotations

from typing import Any


def check_header(meta: Any, format_name: str, version: int, where: object,
                 error: type[ValueError] = ValueError) -> dict:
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
