"""Pictures of part-labelled objects: a PNG grid (matplotlib) or an offline HTML page of 3D
views (plotly)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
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
                      titles: Sequence[str] | None = None) -> Path:
    """Write one self-contained (offline) HTML page: one interactive 3D view per object, in a
    grid that fits the window, each labelled with its title and its parameters."""
    from partwarp.viz.page import grid_html, key_html, page_html, view_html

    colors = part_colors(objects)
    cells = [view_html(_object_figure(obj, colors), titles[i] if titles else obj.category,
                       object_details(obj)) for i, obj in enumerate(objects)]
    body = [f"<h1>partwarp objects ({len(objects)})</h1>",
            '<p class="note">Each view turns on its own: drag to rotate, scroll to zoom, '
            "double-click to reset, hover for part names. Parts:</p>",
            key_html(colors), grid_html(cells)]
    path = Path(path)
    path.write_text(page_html("partwarp objects", body), encoding="utf-8")
    return path


def object_details(obj: PartObject) -> str:
    """The object's category, parts and parameters, on one line."""
    params = ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}"
                       for k, v in obj.params.items())
    return f"{obj.category}: {', '.join(obj.part_names)}" + (f"; {params}" if params else "")


def _object_figure(obj: PartObject, colors: Mapping[str, str]) -> Any:
    """One object, parts coloured, seen from the front and a little above, axes hidden."""
    import plotly.graph_objects as go

    traces = []
    for name, part in obj.parts.items():
        v, f = part.mesh.vertices.astype(np.float32), part.mesh.faces
        traces.append(go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1],
                                k=f[:, 2], color=colors[name], name=name, hoverinfo="name",
                                flatshading=True))
    hidden = {"visible": False}
    fig = go.Figure(traces)
    fig.update_layout(scene={"aspectmode": "data", "xaxis": hidden, "yaxis": hidden,
                             "zaxis": hidden, "camera": {"eye": {"x": 0.0, "y": -1.9, "z": 0.8}}},
                      showlegend=False, margin={"l": 0, "r": 0, "t": 0, "b": 0}, autosize=True)
    return fig
