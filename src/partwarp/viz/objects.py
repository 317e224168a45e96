"""Pictures of part-labelled objects: a PNG grid (matplotlib) or an offline HTML view (plotly)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from partwarp.objects.base import PartObject

PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2"]
_LIGHT = np.array([0.4, -0.6, 0.7]) / np.linalg.norm([0.4, -0.6, 0.7])


def part_colors(objects: Sequence[PartObject]) -> dict[str, str]:
    """One colour per part name, stable across the objects shown together."""
    names = list(dict.fromkeys(n for o in objects for n in o.part_names))
    return {n: PALETTE[i % len(PALETTE)] for i, n in enumerate(names)}


def draw_mesh(ax: Any, mesh: trimesh.Trimesh, color: str) -> None:
    """Add ``mesh`` to a matplotlib 3D axes, flat-shaded in ``color``."""
    from matplotlib.colors import to_rgb
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    shade = 0.45 + 0.55 * np.abs(mesh.face_normals @ _LIGHT)
    face_rgb = np.clip(np.outer(shade, to_rgb(color)), 0, 1)
    ax.add_collection3d(Poly3DCollection(mesh.vertices[mesh.faces], facecolors=face_rgb,
                                         linewidths=0))


def frame_axes(ax: Any, lo: np.ndarray, hi: np.ndarray, elev: float = 20,
               azim: float = -60, zoom: float = 1.0) -> None:
    """Equal-aspect limits around the box ``lo``..``hi``, the view angles, axes hidden."""
    centre, half = (lo + hi) / 2, (hi - lo).max() / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1), zoom=zoom)
    ax.view_init(elev=elev, azim=azim)
    ax.set_axis_off()


def save_objects_png(objects: Sequence[PartObject], path: str | Path,
                     titles: Sequence[str] | None = None, columns: int = 3) -> Path:
    """Render objects side by side, parts coloured, shaded; writes a PNG and returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = part_colors(objects)
    rows = -(-len(objects) // columns)
    fig = plt.figure(figsize=(4 * min(columns, len(objects)), 4 * rows))
    for i, obj in enumerate(objects):
        ax = fig.add_subplot(rows, min(columns, len(objects)), i + 1, projection="3d")
        for name, part in obj.parts.items():
            draw_mesh(ax, part.mesh, colors[name])
        frame_axes(ax, *obj.mesh().bounds)
        ax.set_title(titles[i] if titles else obj.category, fontsize=10)
    handles = [plt.Line2D([], [], marker="s", ls="", color=c, label=n) for n, c in colors.items()]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles))
    path = Path(path)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path


def save_objects_html(objects: Sequence[PartObject], path: str | Path,
                      titles: Sequence[str] | None = None, spacing: float = 1.4) -> Path:
    """Write one self-contained (offline) interactive HTML view with the objects in a row."""
    import plotly.graph_objects as go

    colors = part_colors(objects)
    fig = go.Figure()
    offset = 0.0
    shown = set()
    for i, obj in enumerate(objects):
        lo, hi = obj.mesh().bounds
        shift = np.array([offset - lo[0], 0.0, 0.0])
        for name, part in obj.parts.items():
            v, f = part.mesh.vertices + shift, part.mesh.faces
            fig.add_trace(go.Mesh3d(
                x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2],
                color=colors[name], name=name, legendgroup=name, showlegend=name not in shown,
                hovertext=f"{titles[i] if titles else obj.category}: {name}", hoverinfo="text",
                flatshading=True))
            shown.add(name)
        offset += spacing * (hi[0] - lo[0])
    # look at the row from the front and a little above, axes hidden: the shapes are the point
    hidden = {"visible": False}
    fig.update_layout(scene={"aspectmode": "data", "xaxis": hidden, "yaxis": hidden,
                             "zaxis": hidden, "camera": {"eye": {"x": 0.0, "y": -1.9, "z": 0.8}}},
                      margin={"l": 0, "r": 0, "t": 30, "b": 0}, title="partwarp objects")
    path = Path(path)
    fig.write_html(path, include_plotlyjs=True, full_html=True)
    return path
