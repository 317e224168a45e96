"""Part-labelled objects: procedural families and importers for users' meshes."""

from partwarp.objects.base import Family, Part, PartObject, Uniform
from partwarp.objects.bowl import BOWL, BowlParams, build_bowl
from partwarp.objects.mug import MUG, MugParams, build_mug
from partwarp.objects.rack import RACK, RackParams, build_rack
from partwarp.objects.registry import FAMILIES, get_family
from partwarp.objects.teapot import TEAPOT, TeapotParams, build_teapot
from partwarp.objects.watering_can import WATERING_CAN, WateringCanParams, build_watering_can

__all__ = [
    "BOWL", "FAMILIES", "MUG", "RACK", "TEAPOT", "WATERING_CAN", "BowlParams", "Family",
    "MugParams", "Part", "PartObject", "RackParams", "TeapotParams", "Uniform",
    "WateringCanParams", "build_bowl", "build_mug", "build_rack", "build_teapot",
    "build_watering_can", "get_family",
]
