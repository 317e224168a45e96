"""Mesh repair: fixing what real meshes (e.g. ShapeNet's) typically get wrong.

Repairs merge vertices, drop degenerate, duplicate and stray faces, make the winding
consistent and close small holes; they never refuse a mesh only because it is not watertight.
The geometric segmenter (:mod:`partwarp.objects.segment`) closes its cuts with the same
:func:`close_holes`.
"""

from __future__ import annotations

import numpy as np
import trimesh

STRAY_AREA_FRACTION = 0.005
"""Connected components with less than this share of a mesh's total area are dropped as stray."""

HOLE_PERIMETER_FRACTION = 0.5
"""Boundary loops shorter than this fraction of the bounding-box diagonal are closed.

Longer loops are left open on purpose: on a single-sided cup the rim is a boundary loop, and
capping it would turn the cup into a solid.
"""


def repair_mesh(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A repaired copy of ``mesh``; watertight when the repairs can make it so.

    In order: merge coincident vertices; drop degenerate (zero-area) and duplicate faces
    (including the back face of a double-sided surface); drop stray connected components with
    less than ``STRAY_AREA_FRACTION`` of the total area; make the winding consistent; close
    boundary loops shorter than ``HOLE_PERIMETER_FRACTION`` of the bounding-box diagonal
    (:func:`close_holes`); orient normals outward.
    """
    mesh = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=False)
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency,
                                                      node_count=len(mesh.faces))
    component_area = np.bincount(labels, weights=mesh.area_faces)
    mesh.update_faces(component_area[labels] >= STRAY_AREA_FRACTION * component_area.sum())
    mesh.remove_unreferenced_vertices()
    trimesh.repair.fix_winding(mesh)
    mesh = close_holes(mesh, HOLE_PERIMETER_FRACTION * float(np.linalg.norm(mesh.extents)))
    trimesh.repair.fix_normals(mesh)
    return mesh


def close_holes(mesh: trimesh.Trimesh, max_perimeter: float) -> trimesh.Trimesh:
    """``mesh`` with each boundary loop shorter than ``max_perimeter`` closed by a fan.

    The fan joins the loop's vertices to a new vertex at their mean, with faces wound against
    the loop's edges so the filled surface keeps the mesh's orientation. Works for any loop
    length (trimesh's ``fill_holes`` only fills triangles and quads).
    """
    vertices: list[np.ndarray] = [np.asarray(mesh.vertices)]
    faces: list[np.ndarray] = [np.asarray(mesh.faces)]
    count = len(mesh.vertices)
    for loop in boundary_loops(mesh):
        points = mesh.vertices[loop]
        perimeter = np.linalg.norm(points - np.roll(points, -1, axis=0), axis=1).sum()
        if perimeter >= max_perimeter:
            continue
        vertices.append(points.mean(axis=0, keepdims=True))
        # boundary edge a->b lies in a face as a->b, so the new face must run b->a
        faces.append(np.column_stack([np.roll(loop, -1), loop, np.full(len(loop), count)]))
        count += 1
    if len(faces) == 1:
        return mesh
    return trimesh.Trimesh(np.vstack(vertices), np.vstack(faces), process=False)


def boundary_loops(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """Simple closed loops of boundary edges, each a (k,) vertex-index array in winding order.

    A boundary edge belongs to exactly one face. Where a boundary passes a vertex twice (two
    holes touching at a corner) it is split there into simple loops, so that filling each one
    with a fan keeps every edge manifold. Chains that do not close (only on non-manifold
    meshes) are skipped.
    """
    once = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
    successors: dict[int, list[int]] = {}
    for a, b in mesh.edges[once].tolist():
        successors.setdefault(a, []).append(b)
    loops = []
    while successors:
        chain = [next(iter(successors))]
        position = {chain[0]: 0}
        while chain:
            vertex = chain[-1]
            if vertex not in successors:  # open chain: give it up
                break
            nxt = successors[vertex].pop()
            if not successors[vertex]:
                del successors[vertex]
            if nxt in position:  # closed a loop: cut it off the chain
                start = position[nxt]
                loop = chain[start:]
                for v in loop[1:]:
                    del position[v]
                del chain[start + 1:]
                if len(loop) >= 3:
                    loops.append(np.array(loop))
                if len(chain) == 1 and chain[0] not in successors:
                    break
            else:
                position[nxt] = len(chain)
                chain.append(nxt)
    return loops
