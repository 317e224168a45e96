"""An object made of named parts, and the parameter distributions that families draw from."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from partwarp.conventions import RandomLike, as_generator
from partwarp.geometry import transform_points


@dataclass(frozen=True)
class Part:
    """One semantic part: a surface mesh in the object frame plus convex collision pieces.

    ``mesh`` is watertight for built-in objects; imported meshes are repaired as far as
    possible and ``mesh.is_watertight`` tells whether that succeeded. ``pieces`` are convex,
    watertight meshes whose union approximates the part's solid (so a cup's inside stays empty).
    """

    name: str
    mesh: trimesh.Trimesh
    pieces: tuple[trimesh.Trimesh, ...]


@dataclass(frozen=True)
class PartObject:
    """An object in its upright frame: +z up, origin at the centre of its base, metres.

    ``frames`` holds task frames as (4, 4) poses in the object frame whose z-axis carries the
    meaning (e.g. ``handle_opening``: origin at the centre of the handle's hole, z along the axis
    through it, x from the handle towards the body). ``sizes`` holds task-relevant lengths in
    metres (e.g. ``rim_radius``). Imported objects get both measured on their meshes
    (:mod:`partwarp.objects.frames`). ``params`` is the parameter record that built the object
    (for imported meshes: where they came from and what the import found,
    :mod:`partwarp.objects.importing`).
    """

    category: str
    parts: Mapping[str, Part]
    params: Mapping[str, Any] = field(default_factory=dict)
    frames: Mapping[str, np.ndarray] = field(default_factory=dict)
    sizes: Mapping[str, float] = field(default_factory=dict)

    @property
    def part_names(self) -> tuple[str, ...]:
        return tuple(self.parts)

    def mesh(self) -> trimesh.Trimesh:
        """All parts concatenated into one mesh (not a boolean union)."""
        return trimesh.util.concatenate(  # type: ignore[return-value]
            [p.mesh for p in self.parts.values()])

    def sample_points(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``n`` surface points spread over all parts by area, returned per part.

        Each part gets a share of ``n`` proportional to its surface area (largest-remainder
        rounding, at least one point per part), sampled uniformly over its faces.
        """
        if n < len(self.parts):
            raise ValueError(f"need at least one point per part ({len(self.parts)}), got n={n}")
        areas = np.array([p.mesh.area for p in self.parts.values()])
        counts = _split_by_weight(n, areas)
        return {
            name: _sample_surface(part.mesh, int(c), rng)
            for (name, part), c in zip(self.parts.items(), counts, strict=True)
        }

    def sample_part_points(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``n`` surface points on every part (the same count for each part)."""
        return {name: _sample_surface(p.mesh, n, rng) for name, p in self.parts.items()}

    def transformed(self, pose: np.ndarray) -> PartObject:
        """A copy with every mesh, piece and frame moved by ``pose`` (object -> new frame)."""
        parts = {
            name: Part(name, _moved(p.mesh, pose), tuple(_moved(q, pose) for q in p.pieces))
            for name, p in self.parts.items()
        }
        frames = {k: pose @ f for k, f in self.frames.items()}
        return dataclasses.replace(self, parts=parts, frames=frames)


def _moved(mesh: trimesh.Trimesh, pose: np.ndarray) -> trimesh.Trimesh:
    return trimesh.Trimesh(transform_points(pose, mesh.vertices), mesh.faces.copy(), process=False)


def _split_by_weight(n: int, weights: np.ndarray) -> np.ndarray:
    k = len(weights)
    share = (n - k) * weights / weights.sum()
    counts = np.floor(share).astype(int)
    remainder = (n - k) - counts.sum()
    counts[np.argsort(share - counts)[::-1][:remainder]] += 1
    return counts + 1


def _sample_surface(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> np.ndarray:
    points, _ = trimesh.sample.sample_surface(mesh, n, seed=rng)
    return np.asarray(points, dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# Parameter distributions


@dataclass(frozen=True)
class Uniform:
    """A parameter drawn uniformly from [lo, hi]."""

    lo: float
    hi: float

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.lo, self.hi))

    def contains(self, value: float) -> bool:
        return self.lo - 1e-12 <= value <= self.hi + 1e-12


Distribution = Mapping[str, Uniform]
"""Parameter name -> range; fields absent from a distribution keep their dataclass default."""

MAX_DRAWS = 200
"""Parameter records a family draws before giving up on a distribution."""


@dataclass(frozen=True)
class Family:
    """A procedural object family: parameter type, named distributions and a builder.

    ``build`` validates the parameters (raising ValueError that names the impossible one) and
    returns the object. Sampling draws every field from its range and redraws the whole record
    when ``build`` rejects the combination (e.g. a handle too thick for its loop), so the
    realised values stay inside the documented ranges.
    """

    name: str
    part_names: tuple[str, ...]
    params_type: type
    distributions: Mapping[str, Distribution]
    build: Callable[[Any], PartObject]

    def sample(self, dist: str, rng: RandomLike = None) -> PartObject:
        """Draw a valid object from the distribution called ``dist``."""
        self.check_dist(dist)
        rng = as_generator(rng)
        ranges = self.distributions[dist]
        for _ in range(MAX_DRAWS):
            params = self.params_type(**{k: r.sample(rng) for k, r in ranges.items()})
            try:
                return self.build(params)
            except ValueError:
                continue  # an impossible combination: redraw the whole record
        raise RuntimeError(f"{self.name}/{dist}: no valid parameters in {MAX_DRAWS} draws")

    def sample_many(self, dist: str, n: int, seed: int | Sequence[int]) -> list[PartObject]:
        """Objects 0..n-1 of a seeded series; object i depends only on (seed, i), not on n
        (``seed``: an int or a sequence of ints, as NumPy's seeds)."""
        if n <= 0:
            raise ValueError(f"number of objects must be positive, got {n}")
        entropy = [seed] if isinstance(seed, int | np.integer) else list(seed)
        return [self.sample(dist, np.random.default_rng([*entropy, i])) for i in range(n)]

    def check_dist(self, dist: str) -> None:
        """Raise ValueError unless ``dist`` names one of this family's distributions."""
        if dist not in self.distributions:
            raise ValueError(
                f"unknown distribution {dist!r} for family {self.name!r}; "
                f"choose from {sorted(self.distributions)}"
            )


def params_record(params: Any) -> dict[str, Any]:
    """A JSON-friendly dict of a parameter dataclass."""
    return {k: (float(v) if isinstance(v, (int, float)) else v) for k, v in
            dataclasses.asdict(params).items()}


def require_positive(**values: float) -> None:
    """Raise ValueError naming the first value that is not strictly positive (or is NaN)."""
    for name, value in values.items():
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a positive number of metres/degrees, got {value}")
