"""What perception found, as an offline HTML page: one 3D view per object, its points coloured
by the part they were labelled, and, when the frames carry true labels, the same points by
their true parts beside it."""

from __future__ import annotations

from pathlib import Path

from partwarp.perception.frames import Frame
from partwarp.perception.perceive import Perception, true_clouds
from partwarp.viz.figure import Panel, panel_figure
from partwarp.viz.objects import PALETTE
from partwarp.viz.page import grid_html, key_html, page_html, view_html


def save_perception_html(perception: Perception, frames: list[Frame], path: str | Path) -> Path:
    """Write the page to ``path``; the truth column appears when every frame has truth."""
    names = dict.fromkeys(p for o in perception.objects.values() for p in o.part_names)
    colors = {n: PALETTE[i % len(PALETTE)] for i, n in enumerate(names)}
    truth = true_clouds(perception, frames) if all(f.truth is not None for f in frames) else {}
    cells = []
    for name, obj in perception.objects.items():
        found = Panel(f"{name}: labelled parts")
        found.add_clouds(obj.clouds(), colors, name)
        cells.append(view_html(panel_figure(found), found.title,
                               f"{len(obj.points)} points from {len(frames)} frames"))
        if name in truth:
            true = Panel(f"{name}: the same points by their true parts")
            true.add_clouds(truth[name].clouds, colors, f"true {name}")
            cells.append(view_html(panel_figure(true), true.title, "grey: not this object"))
    body = [f"<h1>partwarp perception ({len(perception.objects)} objects, "
            f"{perception.seconds:.2f} s)</h1>",
            '<p class="note">Drag to rotate, scroll to zoom. Parts:</p>', key_html(colors),
            grid_html(cells, 2 if truth else None)]
    path = Path(path)
    path.write_text(page_html("partwarp perception", body), encoding="utf-8")
    return path
