"""The shape model of one part category: a canonical shape plus a linear space of warps.

A model holds ``P = N + V`` canonical points: ``N`` surface samples (used for fitting and for the
complete point output, each with a unit surface normal for point-to-plane fitting) followed by
the ``V`` vertices of the canonical mesh (used to output a warped
mesh with the canonical's faces). A latent ``v`` (d,) generates

    points(v) = canonical + mean + sum_k v[k] * components[k]          (P, 3), metres

where ``mean`` and ``components`` come from PCA over the CPD displacement fields that warp the
canonical onto each training example. Examples are never rescaled, so differences in size are
displacements like any other and PCA models them (see docs/shape_models.md).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from partwarp.conventions import RandomLike, as_generator
from partwarp.fileformat import FormatError, read_npz, write_npz
from partwarp.geometry import chamfer, check_points, estimate_normals, farthest_point_sampling
from partwarp.warp.registration import register_nonrigid

FORMAT_NAME = "partwarp.shape_model"
CPD_POINTS = 300  # samples per example that CPD registers (train_shape_model's cpd_points)
FORMAT_VERSION = 1
_ARRAYS = ("points", "normals", "vertices", "faces", "mean", "components", "variances",
           "train_latents")


class ModelFileError(FormatError):
    """A shape-model file that cannot be read: corrupt, foreign, or from a newer version."""


@dataclass(frozen=True, eq=False)
class ShapeModel:
    """A trained shape model (immutable; build with :func:`train_shape_model` or :meth:`load`).

    Arrays (metres): ``points`` (N, 3) canonical surface samples; ``normals`` (N, 3) their unit
    normals (from the mesh faces, or local PCA for point sets; sign arbitrary); ``vertices``
    (V, 3) and ``faces`` (F, 3) int64 canonical mesh (V = F = 0 when trained from point sets);
    ``mean`` (N + V, 3) mean displacement; ``components`` (d, N + V, 3) principal directions,
    orthonormal over the surface rows; ``variances`` (d,) latent variances; ``train_latents``
    (K, d) latents of the training examples. ``metadata``: JSON-friendly facts about training.
    """

    points: np.ndarray
    normals: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    mean: np.ndarray
    components: np.ndarray
    variances: np.ndarray
    train_latents: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def n_components(self) -> int:
        return len(self.variances)

    @property
    def n_points(self) -> int:
        return len(self.points)

    @property
    def has_mesh(self) -> bool:
        return len(self.faces) > 0

    def check_latent(self, latent: np.ndarray | None) -> np.ndarray:
        """``latent`` as a (d,) float64 array (zeros for None), or ValueError."""
        if latent is None:
            return np.zeros(self.n_components)
        v = np.asarray(latent, dtype=np.float64)
        if v.shape != (self.n_components,) or not np.isfinite(v).all():
            raise ValueError(f"latent must be {self.n_components} finite numbers, got {v!r}")
        return v

    def _generate(self, latent: np.ndarray | None, rows: slice) -> np.ndarray:
        v = self.check_latent(latent)
        canonical = np.concatenate([self.points, self.vertices])[rows]
        return canonical + self.mean[rows] + np.tensordot(v, self.components[:, rows], axes=1)

    def generate_points(self, latent: np.ndarray | None = None) -> np.ndarray:
        """Complete surface points (N, 3) of the shape with ``latent`` (default: the mean)."""
        return self._generate(latent, slice(0, self.n_points))

    def generate_mesh(self, latent: np.ndarray | None = None) -> trimesh.Trimesh:
        """The canonical mesh with its vertices warped by ``latent``."""
        if not self.has_mesh:
            raise ValueError("this model was trained from point sets and has no mesh")
        vertices = self._generate(latent, slice(self.n_points, None))
        return trimesh.Trimesh(vertices, self.faces.copy(), process=False)

    def sample_latents(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` latents (n, d) from the Gaussian fitted to the training latents."""
        return rng.normal(size=(n, self.n_components)) * np.sqrt(self.variances)

    def save(self, path: str | Path) -> None:
        """Write the model as one .npz (arrays + a JSON metadata string, no pickle)."""
        meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, **self.metadata}
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        write_npz(path, meta, arrays, header_key="metadata")

    @classmethod
    def load(cls, path: str | Path) -> ShapeModel:
        """Read a model written by :meth:`save`; raise ModelFileError naming file and problem."""
        meta, contents = read_npz(path, FORMAT_NAME, FORMAT_VERSION, header_key="metadata",
                                  error=ModelFileError)
        del meta["version"]
        missing = [k for k in _ARRAYS if k not in contents]
        if missing:
            raise ModelFileError(f"{path}: missing arrays {missing}")
        del meta["format"]
        model = cls(**{k: contents[k] for k in _ARRAYS}, metadata=meta)
        try:
            model.validate()
        except ValueError as exc:
            raise ModelFileError(f"{path}: inconsistent arrays ({exc})") from exc
        return model

    def validate(self) -> None:
        """Raise ValueError if the arrays' shapes or values disagree with each other."""
        n, v, d = len(self.points), len(self.vertices), len(self.variances)
        expected = {"points": (n, 3), "normals": (n, 3), "vertices": (v, 3), "mean": (n + v, 3),
                    "components": (d, n + v, 3), "variances": (d,),
                    "train_latents": (len(self.train_latents), d)}
        for name, shape in expected.items():
            arr = getattr(self, name)
            if arr.shape != shape:
                raise ValueError(f"{name} has shape {arr.shape}, expected {shape}")
            if not np.isfinite(arr).all():
                raise ValueError(f"{name} contains NaN or inf")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or (
                len(self.faces) and not 0 <= self.faces.min() <= self.faces.max() < v):
            raise ValueError(f"faces must be (F, 3) indices into {v} vertices")
        if not np.allclose(np.linalg.norm(self.normals, axis=1), 1.0, atol=1e-6):
            raise ValueError("normals must have unit length")
        if (self.variances <= 0).any():
            raise ValueError("variances must be positive")


Example = trimesh.Trimesh | np.ndarray


def train_shape_model(
    examples: Sequence[Example],
    rng: RandomLike = 0,
    *,
    n_components: int | None = None,
    n_points: int = 5000,
    cpd_points: int = CPD_POINTS,
    alpha: float = 1.0,
    beta: float = 0.3,
    degenerate_tol: float = 1e-6,
    metadata: dict[str, Any] | None = None,
) -> ShapeModel:
    """Fit a shape model to K >= 2 examples of one part category in a shared pose.

    ``examples``: meshes (sampled on their surface) or (n_i, 3) point sets, metres, never
    rescaled. The canonical is the example with the lowest mean two-sided Chamfer distance to the
    others; it keeps ``n_points`` farthest-point samples (plus its mesh vertices, if a mesh).
    Non-rigid CPD (``alpha``, ``beta`` in units of the canonical's RMS radius) on ``cpd_points``
    samples warps it onto every other example; the field is evaluated at all canonical points.
    PCA keeps ``n_components`` (default: K - 1, at most 8) directions and drops those whose
    variance is below ``degenerate_tol`` times the largest.
    """
    rng = as_generator(rng)
    k = len(examples)
    if k < 2:
        raise ValueError(f"a shape model needs at least 2 training examples, got {k}")
    if n_components is None:
        n_components = min(k - 1, 8)
    if not 1 <= n_components <= k - 1:
        raise ValueError(f"n_components must be between 1 and K - 1 = {k - 1} for {k} examples, "
                         f"got {n_components}")
    # ranking and CPD need few points; only the canonical is sampled densely (FPS is O(n k))
    clouds = [_example_points(ex, i, 10 * cpd_points, rng)[0] for i, ex in enumerate(examples)]
    coarse = [c[farthest_point_sampling(c, cpd_points, rng)] for c in clouds]
    mean_chamfer = [np.mean([chamfer(a, b) for j, b in enumerate(coarse) if j != i])
                    for i, a in enumerate(coarse)]
    ci = int(np.argmin(mean_chamfer))
    dense, dense_normals = _example_points(examples[ci], ci, 2 * n_points, rng)
    chosen = farthest_point_sampling(dense, n_points, rng)
    canonical = dense[chosen]
    normals = dense_normals[chosen] if dense_normals is not None else estimate_normals(canonical)
    source = coarse[ci]
    example = examples[ci]
    mesh = example if isinstance(example, trimesh.Trimesh) else None
    vertices = np.asarray(mesh.vertices, dtype=np.float64) if mesh is not None else np.zeros((0, 3))
    faces = np.asarray(mesh.faces, dtype=np.int64) if mesh is not None else np.zeros((0, 3), int)
    all_points = np.concatenate([canonical, vertices])

    # displacements (K, N + V, 3); the canonical's own row stays zero
    unit = float(np.sqrt(((source - source.mean(0)) ** 2).sum(1).mean()))
    disp = np.zeros((k, len(all_points), 3))
    iterations = []
    for i in range(k):
        if i != ci:
            warp = register_nonrigid(source, coarse[i], alpha=alpha, beta=beta, unit=unit)
            disp[i] = warp.displacement(all_points)
            iterations.append(warp.iterations)

    # PCA over the surface rows only: mesh vertices are unevenly spread and would bias it.
    n = len(canonical)
    mean = disp.mean(axis=0)
    centred = (disp - mean).reshape(k, -1)
    surface = (disp[:, :n] - mean[:n]).reshape(k, -1)
    _, sing, vt = np.linalg.svd(surface, full_matrices=False)
    variances = sing[:n_components] ** 2 / (k - 1)
    keep = variances > degenerate_tol * max(variances.max(), np.finfo(float).tiny)
    if not keep.all():
        warnings.warn(f"dropping {int((~keep).sum())} degenerate PCA components (near-zero "
                      "variance: some training examples are (almost) identical)", stacklevel=2)
    if not keep.any():
        raise ValueError("all training examples are identical: no shape variation to model")
    variances, basis = variances[keep], vt[:n_components][keep]
    latents = surface @ basis.T
    # Vertex rows of the components: least-squares map from latents to the full displacements,
    # exact on the training set when all K - 1 components are kept.
    components = (np.linalg.pinv(latents) @ centred).reshape(len(variances), -1, 3)
    components[:, :n] = basis.reshape(len(variances), n, 3)
    meta = {"n_examples": k, "canonical_index": ci, "cpd": {
        "library": "pycpd", "alpha": alpha, "beta": beta, "unit_m": unit, "points": cpd_points,
        "iterations": iterations}, "n_dropped_components": int((~keep).sum()),
        "training_chamfer_m": [float(c) for c in mean_chamfer], **(metadata or {})}
    return ShapeModel(canonical, normals, vertices, faces, mean, components, variances, latents,
                      meta)


def _example_points(example: Example, index: int, n: int,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
    """Surface samples (n, 3) of a mesh with their face normals (n, 3), or a validated point
    set as given with None (its normals are estimated only if it becomes the canonical)."""
    if isinstance(example, trimesh.Trimesh):
        if len(example.faces) == 0:
            raise ValueError(f"training example {index} is a mesh without faces")
        check_points(example.vertices, f"training example {index} vertices")
        pts, faces = trimesh.sample.sample_surface(example, n, seed=rng)
        return np.asarray(pts, dtype=np.float64), np.asarray(example.face_normals[faces])
    return check_points(example, f"training example {index}", min_points=4), None
