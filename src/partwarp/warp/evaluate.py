"""Reconstruction error: two-sided Chamfer distance between two surfaces (not two point samples).

Chamfer between two finite samples of the *same* surface is not zero: each nearest neighbour is
about half a point spacing away (1.5-2 mm for 2000 points on a mug). Here every sample of one
surface is measured against the other *surface*: its exact distance to the triangles under its
``k`` nearest of ``n_reference`` dense samples of that surface (an upper bound on the true
point-to-mesh distance that is tight once the reference is dense).
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree


def surface_distances(points: np.ndarray, mesh: trimesh.Trimesh, rng: np.random.Generator, *,
                      n_reference: int = 50_000, k: int = 8) -> np.ndarray:
    """Distance (n,) in metres from each of ``points`` (n, 3) to the surface of ``mesh``."""
    reference, faces = trimesh.sample.sample_surface(mesh, n_reference, seed=rng)
    _, nearest = cKDTree(reference).query(points, k=k)  # (n, k) reference indices
    triangles = mesh.triangles[faces[nearest].ravel()]  # (n k, 3, 3)
    queries = np.repeat(points, k, axis=0)
    closest = trimesh.triangles.closest_point(triangles, queries)
    return np.linalg.norm(closest - queries, axis=1).reshape(-1, k).min(axis=1)


def surface_chamfer(a: trimesh.Trimesh, b: trimesh.Trimesh, rng: np.random.Generator,
                    n_samples: int = 10_000) -> float:
    """Two-sided Chamfer (metres): the mean of both directions' mean surface distance.

    ``n_samples`` area-uniform samples of each mesh are measured against the other mesh.
    """
    a_points, _ = trimesh.sample.sample_surface(a, n_samples, seed=rng)
    b_points, _ = trimesh.sample.sample_surface(b, n_samples, seed=rng)
    return float(0.5 * (surface_distances(a_points, b, rng).mean()
                        + surface_distances(b_points, a, rng).mean()))
