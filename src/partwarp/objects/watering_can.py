"""Watering cans: a tall ``body``, a long straight ``spout`` low on the +x side and a ``handle``.

The parts are the teapot's kinds (see :mod:`partwarp.objects.vessel`) in other proportions, for
cross-category transfer with part equivalences given by hand.
"""

from __future__ import annotations

from dataclasses import dataclass

from partwarp.objects.base import Family, PartObject, Uniform
from partwarp.objects.vessel import build_vessel


@dataclass(frozen=True)
class WateringCanParams:
    """Watering-can geometry; units and meanings as in :class:`TeapotParams`."""

    body_radius: float = 0.07
    body_height: float = 0.20
    body_roundness: float = 5.0
    body_bottom: float = 0.9
    body_top: float = 0.6
    body_bulge: float = 0.4
    spout_height: float = 0.2
    spout_angle: float = 40.0
    spout_length: float = 0.20
    spout_base_radius: float = 0.012
    spout_tip_radius: float = 0.007
    handle_top: float = 0.9
    handle_bottom: float = 0.45
    handle_reach: float = 0.05
    handle_thickness: float = 0.014
    handle_squareness: float = 3.0


def build_watering_can(params: WateringCanParams) -> PartObject:
    """Build a watering can (a straight spout, no lid); raises ValueError naming the problem."""
    return build_vessel("watering_can", params, spout_curve=0.0)


WATERING_CAN = Family(
    name="watering_can",
    part_names=("body", "spout", "handle"),
    params_type=WateringCanParams,
    distributions={
        "train": {
            "body_radius": Uniform(0.065, 0.075),
            "body_height": Uniform(0.18, 0.22),
            "spout_height": Uniform(0.15, 0.25),
            "spout_angle": Uniform(35.0, 45.0),
            "spout_length": Uniform(0.18, 0.22),
            "handle_reach": Uniform(0.045, 0.055),
        },
        "wide": {
            "body_radius": Uniform(0.05, 0.10),
            "body_height": Uniform(0.14, 0.28),
            "body_roundness": Uniform(3.0, 8.0),
            "body_top": Uniform(0.4, 0.8),
            "spout_height": Uniform(0.08, 0.35),
            "spout_angle": Uniform(25.0, 60.0),
            "spout_length": Uniform(0.12, 0.30),
            "spout_base_radius": Uniform(0.009, 0.016),
            "spout_tip_radius": Uniform(0.005, 0.009),
            "handle_top": Uniform(0.8, 0.95),
            "handle_bottom": Uniform(0.3, 0.6),
            "handle_reach": Uniform(0.035, 0.07),
            "handle_thickness": Uniform(0.010, 0.018),
            "handle_squareness": Uniform(2.0, 5.0),
        },
    },
    build=build_watering_can,
)
