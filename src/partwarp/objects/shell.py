"""Closed surfaces for convex decomposition: what an open or broken mesh stands for.

CoACD decomposes closed surfaces. Real meshes often are not: a ShapeNet cup is a single-sided
wall, a kettle's handle is open where it meets the body, and some meshes have non-manifold
edges or a liquid's surface inside the cup. :func:`closed_solid` turns any of them into a
closed surface CoACD can decompose without remeshing: open sheets become thin shells.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

SHELL_THICKNESS_M = 2e-3
"""Thickness of the closed shell made around an open sheet: 1 mm to each side of its surface."""


def closed_solid(mesh: trimesh.Trimesh, thickness: float = SHELL_THICKNESS_M
                 ) -> trimesh.Trimesh:
    """A closed, outward-wound surface whose solid stands for ``mesh``, for CoACD.

    The surface is first cut along every edge that does not join exactly two faces with
    opposite windings (its boundary, non-manifold edges, flipped faces) and at every vertex
    where faces meet only there, so each connected sheet is an oriented manifold. A closed
    sheet stands for its solid. An open one stands for a shell ``thickness`` thick: the sheet
    copied ``thickness / 2`` out along its vertex normals and as far in (wound the other way),
    the two copies joined by a strip along every cut. Several sheets are united (where they
    pass through each other, CoACD without remeshing is slow, or crashes). A single sheet may
    still intersect itself where the mesh does, or where it bends more tightly than
    ``thickness / 2``.
    """
    sheets = _oriented_sheets(mesh).split(only_watertight=False)
    solids = [_outward(s) if s.is_watertight else _shell(s, thickness) for s in sheets]
    if len(solids) == 1:
        return solids[0]
    try:
        return trimesh.boolean.union(solids, engine="manifold", check_volume=False)
    except Exception:  # manifold3d refuses a sheet it finds not manifold: CoACD copes
        return trimesh.util.concatenate(solids)  # type: ignore[return-value]


def _shell(sheet: trimesh.Trimesh, thickness: float) -> trimesh.Trimesh:
    """The closed shell ``thickness`` thick around an open, oriented manifold ``sheet``."""
    vertices, faces = np.asarray(sheet.vertices), np.asarray(sheet.faces)
    count = len(vertices)
    offset = sheet.vertex_normals * (thickness / 2)
    directed, _, uses = _half_edges(faces)
    a, b = directed[uses == 1].T  # the cuts: edges of one face
    strip = np.vstack([np.column_stack([b, a, a + count]),
                       np.column_stack([a + count, b + count, b])])
    return trimesh.Trimesh(np.vstack([vertices + offset, vertices - offset]),
                           np.vstack([faces, faces[:, ::-1] + count, strip]), process=False)


def _outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A closed ``mesh`` wound with its normals out (CoACD's volumes need it)."""
    if mesh.volume >= 0:
        return mesh
    return trimesh.Trimesh(mesh.vertices, np.asarray(mesh.faces)[:, ::-1], process=False)


def _oriented_sheets(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """``mesh`` with a vertex of its own for every fan of faces around each vertex, where faces
    in a fan join across edges that exactly two faces share with opposite windings."""
    faces = np.asarray(mesh.faces)
    directed, edge, uses = _half_edges(faces)
    twice = np.flatnonzero(uses == 2)
    h, g = twice[np.argsort(edge[twice], kind="stable")].reshape(-1, 2).T
    opposite = (directed[h, 0] == directed[g, 1]) & (directed[h, 1] == directed[g, 0])
    h, g = h[opposite], g[opposite]
    # half-edge r runs from corner r (of face r // 3) to the next corner of that face; h runs
    # a -> b and g runs b -> a, so their corners at a are one vertex, and those at b
    after = h - h % 3 + (h % 3 + 1) % 3, g - g % 3 + (g % 3 + 1) % 3
    links = np.concatenate([np.column_stack([h, after[1]]), np.column_stack([after[0], g])])
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])),
                       shape=(faces.size, faces.size))
    _, label = connected_components(graph, directed=False)
    first = np.zeros(label.max() + 1, dtype=np.int64)
    first[label[::-1]] = np.arange(faces.size)[::-1]  # one corner of each new vertex
    return trimesh.Trimesh(np.asarray(mesh.vertices)[faces.ravel()[first]],
                           label.reshape(-1, 3), process=False)


def _half_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every face's edges as wound, (3F, 2) vertex pairs (row 3f + k from corner k to the next
    corner of face f); the undirected edge each is; and how many faces use that edge."""
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, edge, uses = np.unique(np.sort(directed, axis=1), axis=0, return_inverse=True,
                              return_counts=True)
    edge = edge.ravel()
    return directed, edge, uses[edge]
