"""Part-labelled objects: procedural families and importers for users' meshes."""

from partwarp.objects.base import Family, Part, PartObject, Uniform
from partwarp.objects.mug import MUG, MugParams, build_mug

FAMILIES: dict[str, Family] = {f.name: f for f in (MUG,)}


def get_family(name: str) -> Family:
    """The procedural family called ``name``, or a ValueError listing the known ones."""
    if name not in FAMILIES:
        raise ValueError(f"unknown object family {name!r}; choose from {sorted(FAMILIES)}")
    return FAMILIES[name]


__all__ = ["FAMILIES", "Family", "MUG", "MugParams", "Part", "PartObject", "Uniform",
           "build_mug", "get_family"]
