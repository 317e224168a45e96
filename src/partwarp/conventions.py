"""Conventions every module shares, written once: pose modes, random number generators, outputs.

- A fit or a scene is ``upright`` (objects stand on the table: rotations about world +z only)
  or ``any`` (full SE(3)): :data:`Mode`.
- Randomness is always a :class:`numpy.random.Generator` passed in; public functions accept a
  seed or ``None`` too (:data:`RandomLike`) and turn it into one with :func:`as_generator`. A
  run's streams come from ``[seed, i]`` seed sequences, so streams never overlap.
- An output is checked before any work: it can be written (:func:`check_writable`), and it is
  not overwritten unless asked (:class:`OutputExistsError`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal, TypeAlias, get_args

import numpy as np

Mode: TypeAlias = Literal["upright", "any"]
MODES: tuple[str, ...] = get_args(Mode)
SEGMENTATIONS = ("truth", "models", "prompts")
"""Where a benchmark's part labels come from: the simulator's (``truth``), or perceived from
the RGB-D frames by the category's models or by prompts on one image
(:mod:`partwarp.perception`)."""
RandomLike: TypeAlias = np.random.Generator | int | None


def as_generator(rng: RandomLike) -> np.random.Generator:
    """``rng`` itself if a Generator, else a new Generator seeded by ``rng`` (an int, a
    sequence of ints, or ``None`` for fresh entropy)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, bool | float | str):
        raise TypeError(f"rng must be a numpy Generator, an integer seed or None, got {rng!r}")
    return np.random.default_rng(rng)


def check_mode(mode: str) -> Mode:
    """``mode`` if it is a pose mode, else a ValueError naming the choices."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    return mode  # type: ignore[return-value]


class OutputExistsError(FileExistsError):
    """An output that exists and is kept: the caller may ask to overwrite it (``force`` or
    ``overwrite``; on the command line ``--force``)."""


def check_writable(path: str | Path, *, folder: bool = False) -> Path:
    """``path`` if a file (with ``folder``: a folder) can be written there, else a ValueError
    naming it and why: it is the other kind, lies under a file, or the nearest existing folder
    is not writable. Creates nothing: missing folders above it are made when writing."""
    path = Path(path)
    kind = "folder" if folder else "file"
    if path.exists():
        if path.is_dir() != folder:
            raise ValueError(f"cannot write the {kind} {path}: it is a "
                             f"{'file' if folder else 'folder'}")
        target = path
    else:
        target = path.parent
        while not target.exists():  # stops at the root or the working folder, which exist
            target = target.parent
        if not target.is_dir():
            raise ValueError(f"cannot write {path}: {target} is a file, not a folder")
    if not os.access(target, os.W_OK | (os.X_OK if target.is_dir() else 0)):
        raise ValueError(f"cannot write {path}: {target} is not writable")
    return path
