"""3D views as data and as plotly figures: a :class:`Panel` of :class:`Layer` objects (meshes or
point clouds, world coordinates), one plotly figure (one scene) per panel.

Points are subsampled (at most ``MAX_POINTS`` per part cloud), coordinates stored as float32.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from partwarp.objects.base import PartObject

MAX_POINTS = 1000  # per part cloud (a third as the fits' grey backdrop, half per reconstruction)
OBSERVED_GREY = "#9a9a9a"


@dataclass
class Layer:
    """A mesh (``faces`` given) or a point cloud, in world coordinates."""

    name: str
    color: str
    points: np.ndarray
    faces: np.ndarray | None = None
    opacity: float = 1.0
    size: float = 2.0
    symbol: str = "circle"
    hover: list[str] | None = None  # one line per point (default: the name)


@dataclass
class Panel:
    """One titled picture: its layers, in world coordinates; ``frame``: the (lo, hi) box to
    show (default: the layers' bounds), shared by panels to be compared."""

    title: str
    layers: list[Layer] = field(default_factory=list)
    frame: tuple[np.ndarray, np.ndarray] | None = None

    def add_object(self, obj: PartObject, colors: Mapping[str, str], label: str,
                   opacity: float = 1.0) -> None:
        for name, part in obj.parts.items():
            self.layers.append(Layer(f"{label}: {name}", colors[name], part.mesh.vertices,
                                      part.mesh.faces, opacity))

    def add_clouds(self, clouds: Mapping[str, np.ndarray], colors: Mapping[str, str] | None,
                   label: str, size: float = 2.0, opacity: float = 1.0,
                   k: int = MAX_POINTS) -> None:
        """One layer per part, at most ``k`` points each; grey without ``colors`` or for a part
        they lack (perception's ``other``)."""
        for name, cloud in clouds.items():
            color = OBSERVED_GREY if colors is None else colors.get(name, OBSERVED_GREY)
            self.layers.append(Layer(f"{label}: {name}", color, subsample(cloud, k), None,
                                      opacity, size))

    def add_points(self, points: np.ndarray, color: str, label: str, symbol: str) -> None:
        if len(points):
            self.layers.append(Layer(label, color, points, None, 1.0, 2.5, symbol))


def subsample(points: np.ndarray, k: int = MAX_POINTS) -> np.ndarray:
    points = np.asarray(points)
    if len(points) <= k:
        return points
    return points[np.random.default_rng(0).choice(len(points), k, replace=False)]


def panel_figure(panel: Panel) -> Any:
    """One plotly figure, one scene: the panel framed on ``panel.frame`` (else its content),
    axes hidden, seen along -x (world y runs left to right, as the child's and the parent's
    start places lie) with an orthographic camera; the figure takes its element's size."""
    import plotly.graph_objects as go

    lo, hi = panel.frame if panel.frame is not None else bounds(panel)
    pad = 0.05 * float((hi - lo).max())
    lo, hi = lo - pad, hi + pad
    span = hi - lo
    axes = {f"{a}axis": {"visible": False, "range": [lo[i], hi[i]]} for i, a in enumerate("xyz")}
    fig = go.Figure([_trace(layer) for layer in panel.layers])
    # plotly's orthographic camera draws one unit of the box's aspect ratio as half the view's
    # height (the eye's distance does not zoom): the largest side 1.6 fits a 4:3 view
    fig.update_layout(
        scene={**axes, "aspectmode": "manual",
               "aspectratio": dict(zip("xyz", (1.6 * span / span.max()).tolist(), strict=True)),
               "camera": {"eye": {"x": 2.0, "y": 0.0, "z": 0.5},
                          "up": {"x": 0.0, "y": 0.0, "z": 1.0},
                          "projection": {"type": "orthographic"}}},
        showlegend=False, margin={"l": 0, "r": 0, "t": 0, "b": 0}, paper_bgcolor="white",
        autosize=True)
    return fig


def bounds(panel: Panel) -> tuple[np.ndarray, np.ndarray]:
    points = np.concatenate([layer.points for layer in panel.layers])
    return points.min(axis=0), points.max(axis=0)


def _trace(layer: Layer) -> Any:
    import plotly.graph_objects as go

    xyz = np.asarray(layer.points).astype(np.float32)
    common = {"x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2], "name": layer.name,
              "opacity": layer.opacity}
    common.update({"hoverinfo": "name"} if layer.hover is None else
                  {"hovertext": layer.hover, "hoverinfo": "text"})
    if layer.faces is not None:
        f = np.asarray(layer.faces, dtype=np.int32)
        return go.Mesh3d(**common, i=f[:, 0], j=f[:, 1], k=f[:, 2], color=layer.color,
                         flatshading=True, lighting={"ambient": 0.55, "diffuse": 0.7})
    return go.Scatter3d(**common, mode="markers",
                        marker={"size": layer.size, "color": layer.color,
                                "symbol": layer.symbol, "line": {"width": 0}})
