"""The procedural families by name: ``FAMILIES`` and :func:`get_family`."""

from __future__ import annotations

from partwarp.objects.base import Family
from partwarp.objects.bowl import BOWL
from partwarp.objects.mug import MUG
from partwarp.objects.rack import RACK
from partwarp.objects.teapot import TEAPOT
from partwarp.objects.watering_can import WATERING_CAN

FAMILIES: dict[str, Family] = {f.name: f for f in (MUG, RACK, BOWL, TEAPOT, WATERING_CAN)}


def get_family(name: str) -> Family:
    """The procedural family called ``name``, or a ValueError listing the known ones."""
    if name not in FAMILIES:
        raise ValueError(f"unknown object family {name!r}; choose from {sorted(FAMILIES)}")
    return FAMILIES[name]
