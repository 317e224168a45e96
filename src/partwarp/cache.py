"""Where partwarp keeps what it can compute again: convex pieces and category models.

Category models are cached by :class:`ModelCache` under ``models/`` of :func:`cache_root`, one
folder per category model, keyed by the training meshes, the state of the run's rng before
training, the training options and the partwarp version. The rng state after training is stored
with the model and restored on a hit, so what follows (a demonstration, the skills) is the same
as after training.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from partwarp import __version__
from partwarp.category import CategoryModel, train_category
from partwarp.objects.base import PartObject

CACHE_VERSION = 2  # bump when what a cache entry holds changes meaning (2: CPD alpha 1)


def cache_root() -> Path:
    """``$PARTWARP_CACHE`` if set, else ``$XDG_CACHE_HOME/partwarp``, else ``~/.cache/partwarp``."""
    root = os.environ.get("PARTWARP_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "partwarp"


@dataclass
class ModelCache:
    """Category models trained once and read back from ``folder`` later (default
    ``cache_root() / "models"``); pass :meth:`train` as :func:`prepare`'s ``trainer``.

    ``hits``: category -> whether its model came from the cache, in training order;
    ``progress``: a line per category and training's progress bars on stderr.
    """

    folder: Path | None = None
    progress: bool = False
    hits: dict[str, bool] = field(default_factory=dict)

    def train(self, objects: Sequence[PartObject], rng: np.random.Generator,
              **options: Any) -> CategoryModel:
        """The model :func:`train_category` would make, from the cache when it holds it."""
        category = objects[0].category
        key = _model_key(objects, rng, options)
        entry = (self.folder or cache_root() / "models") / f"{category}-{key[:24]}"
        model = _read_entry(entry, key, rng)
        self.hits[category] = model is not None
        if self.progress:  # tqdm.write: a line that leaves running progress bars intact
            tqdm.write(f"training {category} models ({len(objects)} objects)" if model is None
                       else f"{category} models from the cache ({entry})", file=sys.stderr)
        if model is None:
            model = train_category(objects, rng, progress=self.progress, **options)
            _write_entry(entry, key, model, rng)
        return model


def _model_key(objects: Sequence[PartObject], rng: np.random.Generator,
               options: Mapping[str, Any]) -> str:
    digest = hashlib.sha256(json.dumps(
        {"cache_version": CACHE_VERSION, "partwarp": __version__,
         "category": objects[0].category, "rng": rng.bit_generator.state,
         "options": dict(options)}, sort_keys=True, default=repr).encode())
    for obj in objects:
        for name, part in obj.parts.items():
            digest.update(name.encode())
            digest.update(np.ascontiguousarray(part.mesh.vertices, np.float64).tobytes())
            digest.update(np.ascontiguousarray(part.mesh.faces, np.int64).tobytes())
    return digest.hexdigest()


def _read_entry(entry: Path, key: str, rng: np.random.Generator) -> CategoryModel | None:
    """The cached model (and ``rng`` moved to its state after training), or None."""
    try:
        stored = json.loads((entry / "cache.json").read_text())
        if stored["key"] != key:
            return None
        model = CategoryModel.load(entry)
    except (OSError, ValueError, KeyError):  # absent or damaged: train again
        return None
    rng.bit_generator.state = stored["rng_after"]
    return model


def _write_entry(entry: Path, key: str, model: CategoryModel, rng: np.random.Generator) -> None:
    """Write the entry into a temporary folder, then move it in place (a parallel run never
    reads half an entry)."""
    tmp = None
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=entry.parent, prefix=f".{entry.name}."))
        model.save(tmp, overwrite=True)
        (tmp / "cache.json").write_text(json.dumps(
            {"key": key, "partwarp": __version__, "rng_after": rng.bit_generator.state}) + "\n")
        if entry.exists():
            shutil.rmtree(entry)
        tmp.rename(entry)
        tmp = None
    except OSError as exc:  # a cache that cannot be written costs time, not the run
        warnings.warn(f"could not cache the {model.category} models in {entry} ({exc})",
                      stacklevel=3)
    finally:  # also on Ctrl-C: no half-written entry is left
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)

