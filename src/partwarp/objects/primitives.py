"""Building blocks of the procedural families: solids of revolution and swept tubes.

Every builder returns a watertight mesh together with the convex pieces that approximate the
same solid, made from the same samples, so collision geometry follows the primitive exactly
(no convex decomposition is needed for built-in objects).
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from partwarp.geometry import frame_from_axis

SECTIONS = 48  # angular resolution of solids of revolution
TUBE_SIDES = 16  # vertices around a tube's cross-section


def convex_hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of points as a watertight mesh with outward normals.

    Straight from qhull (scipy), orienting each facet by qhull's outward plane normal: about
    five times faster than ``trimesh.convex.convex_hull``, which matters with ~100 pieces an
    object.
    """
    hull = ConvexHull(np.asarray(points, dtype=np.float64))
    faces = hull.simplices.copy()
    v = hull.points
    normals = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    flip = np.einsum("ij,ij->i", normals, hull.equations[:, :3]) < 0
    faces[flip] = faces[flip][:, ::-1]
    used = np.unique(faces)
    remap = np.full(len(v), -1)
    remap[used] = np.arange(len(used))
    return trimesh.Trimesh(v[used], remap[faces], process=False)


def revolve(profile: np.ndarray, sections: int = SECTIONS) -> trimesh.Trimesh:
    """Solid of revolution about +z of a closed (r, z) profile.

    ``profile`` is an (k, 2) polyline that starts and ends on the axis (r = 0); the result is
    watertight with outward normals.
    """
    profile = np.asarray(profile, dtype=np.float64)
    if profile[0, 0] != 0.0 or profile[-1, 0] != 0.0:
        raise ValueError("a revolved profile must start and end on the axis (r = 0)")
    mesh = trimesh.creation.revolve(profile, sections=sections)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _ring(radius: float, z: float, angles: np.ndarray) -> np.ndarray:
    return np.column_stack([radius * np.cos(angles), radius * np.sin(angles),
                            np.full_like(angles, z)])


def shell_pieces(inner: np.ndarray, outer: np.ndarray, wedges: int = 24) -> list[trimesh.Trimesh]:
    """Convex pieces of a thin shell of revolution, one per (band, wedge).

    ``inner`` and ``outer`` are (k, 2) arrays of (r, z) samples of the shell's two surfaces,
    matched row by row; band i spans rows i..i+1. Each piece is the hull of the eight corner
    points, pushed out by the sagitta of its wedge so the chords do not shave the outer surface.
    """
    inner, outer = np.asarray(inner, float), np.asarray(outer, float)
    half = np.pi / wedges
    grow = 1.0 / np.cos(half)  # chord -> arc: outer corners at radius r / cos(half)
    pieces = []
    for w in range(wedges):
        angles = np.array([2 * w * half, 2 * (w + 1) * half])
        for i in range(len(inner) - 1):
            corners = [_ring(r * g, z, angles)
                       for (r, z), g in ((inner[i], 1.0), (inner[i + 1], 1.0),
                                         (outer[i], grow), (outer[i + 1], grow))]
            pieces.append(convex_hull(np.vstack(corners)))
    return pieces


def frustum_piece(r0: float, r1: float, z0: float, z1: float,
                  sections: int = SECTIONS) -> trimesh.Trimesh:
    """A convex (truncated) cone about +z: radius ``r0`` at ``z0``, ``r1`` at ``z1``."""
    angles = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    grow = 1.0 / np.cos(np.pi / sections)
    return convex_hull(np.vstack([_ring(r0 * grow, z0, angles), _ring(r1 * grow, z1, angles)]))


def _transport_frames(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation-minimising normals and binormals along a polyline (parallel transport)."""
    tangents = np.gradient(path, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    t0 = tangents[0]
    seed = np.array([0.0, 0.0, 1.0]) if abs(t0[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    normal = np.cross(t0, seed)
    normal /= np.linalg.norm(normal)
    normals = np.empty_like(path)
    for i, t in enumerate(tangents):
        normal = normal - np.dot(normal, t) * t
        normal /= np.linalg.norm(normal)
        normals[i] = normal
    return normals, np.cross(tangents, normals)


def min_radius_of_curvature(path: np.ndarray) -> float:
    """Smallest radius of curvature along a densely sampled polyline (circumscribed circles)."""
    a, b, c = path[:-2], path[1:-1], path[2:]
    ab, bc, ca = (np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                  np.linalg.norm(a - c, axis=1))
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    with np.errstate(divide="ignore"):
        radius = np.where(area2 > 1e-15, ab * bc * ca / (2 * area2), np.inf)
    return float(radius.min())


def tube(path: np.ndarray, radii: np.ndarray | float,
         sides: int = TUBE_SIDES) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """A capped tube swept along ``path`` (k, 3) with per-sample radius.

    Returns the watertight surface and one convex piece per path segment (the hull of the two
    neighbouring rings, slightly grown so the polygonal rings cover the round tube).
    Raises ValueError if the path bends tighter than the tube is thick (the surface would
    fold through itself).
    """
    path = np.asarray(path, dtype=np.float64)
    radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(path),))
    if min_radius_of_curvature(path) <= radii.max():
        raise ValueError(
            f"tube bends with radius {min_radius_of_curvature(path) * 1e3:.1f} mm, tighter than "
            f"its own radius {radii.max() * 1e3:.1f} mm: it would fold through itself"
        )
    normals, binormals = _transport_frames(path)
    angles = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    offsets = (np.cos(angles)[None, :, None] * normals[:, None, :]
               + np.sin(angles)[None, :, None] * binormals[:, None, :])
    rings = path[:, None, :] + radii[:, None, None] * offsets  # (k, sides, 3)
    k = len(path)
    vertices = np.vstack([rings.reshape(-1, 3), path[[0, -1]]])
    faces = []
    for i in range(k - 1):
        for j in range(sides):
            a, b = i * sides + j, i * sides + (j + 1) % sides
            c, d = a + sides, b + sides
            faces += [[a, b, d], [a, d, c]]
    start, end = k * sides, k * sides + 1
    for j in range(sides):
        faces.append([start, (j + 1) % sides, j])
        faces.append([end, (k - 1) * sides + j, (k - 1) * sides + (j + 1) % sides])
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=True)
    if mesh.volume < 0:
        mesh.invert()
    grow = 1.0 / np.cos(np.pi / sides)
    grown = path[:, None, :] + (grow * radii)[:, None, None] * offsets
    pieces = [convex_hull(grown[i:i + 2].reshape(-1, 3)) for i in range(k - 1)]
    return mesh, pieces


def superellipse_loop(wall_x, z_top: float, z_bottom: float, reach: float, squareness: float,
                      embed: float, samples: int = 40) -> np.ndarray:
    """Centre line of a handle loop in the x-z plane, from the top attachment to the bottom one.

    The loop leaves the wall horizontally at ``z_top``, bulges out by ``reach`` (centre line,
    measured from the wall) along a half superellipse of exponent ``squareness`` (2 = round,
    about 3.5 = D-shaped, 6 = squarish) and returns to the wall at ``z_bottom``. Both ends run
    ``embed`` metres into the wall so the handle is anchored in it. ``wall_x(z)`` is the wall's
    radius at height z (vectorised over an array of heights).
    """
    theta = np.linspace(np.pi / 2, -np.pi / 2, 20 * samples)
    zc, a = 0.5 * (z_top + z_bottom), 0.5 * (z_top - z_bottom)
    z = zc + a * np.sin(theta)
    bulge = reach * np.abs(np.cos(theta)) ** (2.0 / squareness)
    x = np.asarray(wall_x(z)) + bulge
    loop = resample_by_length(np.column_stack([x, np.zeros_like(x), z]), samples)
    stub_top = [[float(wall_x(z_top)) - embed, 0.0, z_top]]
    stub_bottom = [[float(wall_x(z_bottom)) - embed, 0.0, z_bottom]]
    return np.vstack([stub_top, loop, stub_bottom])


def resample_by_length(path: np.ndarray, samples: int) -> np.ndarray:
    """``samples`` points evenly spaced by arc length along a dense polyline."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    target = np.linspace(0.0, s[-1], samples)
    return np.column_stack([np.interp(target, s, path[:, i]) for i in range(path.shape[1])])


def rotate_about_z(mesh: trimesh.Trimesh, degrees: float) -> trimesh.Trimesh:
    """A copy of ``mesh`` rotated about +z."""
    out = mesh.copy()
    out.apply_transform(trimesh.transformations.rotation_matrix(np.radians(degrees), [0, 0, 1]))
    return out


def side_handle(wall_x, z_top: float, z_bottom: float, reach: float, thickness: float,
                squareness: float, embed: float, azimuth: float = 0.0):
    """A loop handle on the side of a body of revolution whose radius at height z is wall_x(z).

    ``reach`` is how far the handle's outer surface stands out from the wall, ``thickness`` the
    diameter of its round cross-section; ``azimuth`` (degrees about +z, 0 = +x) says where it
    sits. Returns (mesh, convex pieces, frames, sizes) where the frames are ``opening`` (origin at
    the centre of the hole, z-axis through it), ``top`` and ``bottom`` (the attachments, z-axis
    pointing out of the wall), and the sizes give the hole's width and height.
    """
    path = superellipse_loop(wall_x, z_top, z_bottom, reach - thickness / 2, squareness, embed)
    mesh, pieces = tube(path, thickness / 2)
    zc = 0.5 * (z_top + z_bottom)
    width = reach - 1.5 * thickness  # from the wall to the handle's inner surface, mid-height
    frames = {
        "opening": frame_from_axis([float(wall_x(zc)) + width / 2, 0.0, zc], [0.0, 1.0, 0.0]),
        "top": frame_from_axis(path[1], [1.0, 0.0, 0.0]),
        "bottom": frame_from_axis(path[-2], [1.0, 0.0, 0.0]),
    }
    if azimuth:
        spin = trimesh.transformations.rotation_matrix(np.radians(azimuth), [0, 0, 1])
        mesh = rotate_about_z(mesh, azimuth)
        pieces = [rotate_about_z(p, azimuth) for p in pieces]
        frames = {k: spin @ f for k, f in frames.items()}
    sizes = {"opening_width": width, "opening_height": z_top - z_bottom - thickness}
    return mesh, pieces, frames, sizes
