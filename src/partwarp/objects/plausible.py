"""What an imported object of each category can plausibly measure, and checks against it.

Sizes catch meshes in the wrong units (millimetres, inches, ShapeNet's unit bounding-box
diagonal): an object whose largest bounding-box side is outside its category's range is
refused, with the factor that would bring it to a typical size. Segmentation statistics
(:class:`partwarp.objects.segment.SegmentStats`) outside what real handles and pegs have get
a warning: the split is probably wrong (e.g. a wall facet taken for a handle).
"""

from __future__ import annotations

import numpy as np

from partwarp.objects.segment import SegmentStats

SIZE_RANGES_M: dict[str, tuple[float, float]] = {
    "mug": (0.04, 0.35),
    "bowl": (0.05, 0.50),
    "rack": (0.10, 0.80),
    "teapot": (0.08, 0.50),
    "watering_can": (0.10, 0.70),
}
"""Category -> plausible (smallest, largest) largest side of the bounding box, metres.

The upper ends stay below 0.577 m (a unit-diagonal cube's side) where the category's objects
are not long and thin, so that a ShapeNet-normalised file is refused rather than taken as a
half-metre object.
"""

SEGMENT_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "mug": {"area_share": (0.01, 0.20), "protruding_share": (0.6, 1.0),
            "azimuth_span_deg": (2.0, 60.0)},
    "rack": {"area_share": (0.01, 0.50), "protruding_share": (0.5, 1.0),
             "azimuth_span_deg": (5.0, 150.0)},
}
"""Category -> statistic -> (lowest, highest) of a right split.

Measured on built-in mugs and racks (train, wide, narrow; meshes concatenated and unioned) and
on the real ones in ``../shared/data/real``: handles 1.7-14 % of the area, 87-100 % standing
out, 5-24 deg around the axis; pegs 2-29 %, 75-96 %, 38-103 deg (a peg's root wraps around a
thin trunk). A wall facet taken for a handle stands out of nothing; a rim taken for a handle
(a mug on its side) spans far more than 60 deg.
"""

_UNIT_FACTORS = (0.001, 0.01, 0.0254)  # millimetres, centimetres, inches


class ImplausibleSizeError(ValueError):
    """An object's size is implausible for its category; ``factor`` would make it typical."""

    def __init__(self, message: str, factor: float) -> None:
        super().__init__(message)
        self.factor = factor


def check_size(extents: np.ndarray, category: str, name: str) -> None:
    """Refuse an object whose (3,) bounding-box ``extents`` (m) are implausible for
    ``category`` (``SIZE_RANGES_M``; categories not listed pass): ImplausibleSizeError naming
    ``name``, the size and a scale factor that would make it plausible."""
    if category not in SIZE_RANGES_M:
        return
    lo, hi = SIZE_RANGES_M[category]
    size = float(np.max(extents))
    if lo <= size <= hi:
        return
    factor = suggested_scale(size, category)
    box = " x ".join(f"{100 * e:.3g}" for e in extents)
    raise ImplausibleSizeError(
        f"{name}: a {category} {100 * size:.3g} cm across (bounding box {box} cm) is "
        f"implausible ({category} objects are {100 * lo:g}-{100 * hi:g} cm); in other units? "
        f"scaled by {factor:g} it would be {100 * size * factor:.3g} cm", factor)


def suggested_scale(size: float, category: str) -> float:
    """A scale factor that makes an object ``size`` m across plausible for ``category``: a
    unit conversion where one fits, else the factor to the typical size (2 digits)."""
    lo, hi = SIZE_RANGES_M[category]
    typical = np.sqrt(lo * hi)
    fitting = [f for f in _UNIT_FACTORS if lo <= size * f <= hi]
    if fitting:
        return min(fitting, key=lambda f: abs(np.log(size * f / typical)))
    return float(f"{typical / size:.2g}")


def segmentation_warnings(stats: SegmentStats, category: str) -> list[str]:
    """One line per statistic of a split that lies outside ``SEGMENT_RANGES``."""
    lines = []
    for key, (lo, hi) in SEGMENT_RANGES.get(category, {}).items():
        value = getattr(stats, key)
        if not lo <= value <= hi:
            lines.append(f"{stats.part} {key.replace('_', ' ')} {value:.3g} is outside "
                         f"[{lo:g}, {hi:g}] seen on real {category} objects")
    return lines
