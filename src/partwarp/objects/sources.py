"""What a folder of users' meshes says about itself: an ``object.json`` beside the meshes
giving their category, up axis and units, e.g. ``{"category": "mug", "up": "y", "scale":
0.18}`` (every key optional).

A folder's file applies to every object in it; an object folder's own file overrides it key by
key. A saved object's ``object.json`` (:mod:`partwarp.objects.saved`) also counts: it names
the category, and its meshes are upright (``z``) in metres. The values are passed to
:func:`partwarp.objects.importing.load_mesh` as they are, which checks them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

SETTINGS_FILE = "object.json"
KEYS = ("category", "up", "scale")
SAVED_FORMAT = "partwarp.object"  # partwarp.objects.saved.FORMAT_NAME (which imports trimesh)


def read_settings(folder: str | Path, inherited: Mapping[str, Any] | None = None
                  ) -> dict[str, Any]:
    """``inherited`` updated by ``folder``'s ``object.json`` (a copy; unchanged without one).

    Raises ValueError naming the file when it is not a JSON object, has unknown keys or a
    value of the wrong type.
    """
    settings = dict(inherited or {})
    path = Path(folder) / SETTINGS_FILE
    if not path.is_file():
        return settings
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable JSON file ({exc})") from exc
    if not isinstance(record, dict):
        raise ValueError(f"{path}: must hold a JSON object like "
                         '{"category": "mug", "up": "y", "scale": 0.18}')
    if record.get("format") == SAVED_FORMAT:
        return {**settings, "category": record.get("category"), "up": "z", "scale": 1.0}
    unknown = sorted(set(record) - set(KEYS))
    if unknown:
        raise ValueError(f"{path}: unknown keys {unknown}; it may give {list(KEYS)}")
    for key in ("category", "up"):
        if key in record and not isinstance(record[key], str):
            raise ValueError(f"{path}: {key!r} must be a string, got {record[key]!r}")
    scale = record.get("scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not (
            math.isfinite(scale) and scale > 0):
        raise ValueError(f"{path}: 'scale' must be a positive number, got {scale!r}")
    settings.update(record)
    return settings


def resolve_category(given: str | None, settings: Mapping[str, Any], where: Path) -> str:
    """The category of the objects in ``where``: ``given``, which must agree with the one in
    its ``object.json``, else that one; ValueError when neither names one or they differ."""
    said = settings.get("category")
    if given is not None and said is not None and said != given:
        raise ValueError(f"{where}: {SETTINGS_FILE} says category {said!r}, but {given!r} "
                         "objects were asked for")
    if given is None and said is None:
        raise ValueError(f"{where}: no category given; name one, or put "
                         f'{{"category": ...}} in {where / SETTINGS_FILE}')
    return given if given is not None else str(said)
