"""Teapots: ``body``, ``spout`` (+x side), ``handle`` (-x side) and ``lid``."""

from __future__ import annotations

from dataclasses import dataclass

from partwarp.objects.base import Family, PartObject, Uniform
from partwarp.objects.vessel import build_vessel


@dataclass(frozen=True)
class TeapotParams:
    """Teapot geometry; lengths in metres, angles in degrees, heights as fractions of the body.

    body_*: see :class:`partwarp.objects.vessel.Body` (body_bottom, body_top: radii of the
    flat bottom and top as fractions of body_radius; body_bulge: height of the widest point).
    spout_height: where the spout leaves the body; spout_angle: its elevation there;
    spout_curve: how far it bends upward; spout_length: exposed length; spout_base_radius,
    spout_tip_radius: the taper. handle_top / handle_bottom: attachment heights; handle_reach,
    _thickness, _squareness: as for mugs. lid_radius: fraction of the body's top; lid_height:
    disc height.
    """

    body_radius: float = 0.075
    body_height: float = 0.10
    body_roundness: float = 2.2
    body_bottom: float = 0.7
    body_top: float = 0.55
    body_bulge: float = 0.45
    spout_height: float = 0.35
    spout_angle: float = 40.0
    spout_curve: float = 15.0
    spout_length: float = 0.09
    spout_base_radius: float = 0.013
    spout_tip_radius: float = 0.006
    handle_top: float = 0.8
    handle_bottom: float = 0.3
    handle_reach: float = 0.045
    handle_thickness: float = 0.011
    handle_squareness: float = 2.5
    lid_radius: float = 0.85
    lid_height: float = 0.008


def build_teapot(params: TeapotParams) -> PartObject:
    """Build a teapot; raises ValueError naming the impossible parameter."""
    return build_vessel("teapot", params, params.spout_curve,
                        lid=(params.lid_radius, params.lid_height))


TEAPOT = Family(
    name="teapot",
    part_names=("body", "spout", "handle", "lid"),
    params_type=TeapotParams,
    distributions={
        "train": {
            "body_radius": Uniform(0.07, 0.08),
            "body_height": Uniform(0.09, 0.11),
            "body_roundness": Uniform(2.0, 2.5),
            "body_bulge": Uniform(0.4, 0.5),
            "spout_height": Uniform(0.3, 0.4),
            "spout_angle": Uniform(35.0, 45.0),
            "spout_curve": Uniform(10.0, 20.0),
            "spout_length": Uniform(0.08, 0.10),
            "handle_top": Uniform(0.75, 0.85),
            "handle_bottom": Uniform(0.25, 0.35),
            "handle_reach": Uniform(0.04, 0.05),
            "lid_radius": Uniform(0.8, 0.9),
        },
        "wide": {
            "body_radius": Uniform(0.05, 0.10),
            "body_height": Uniform(0.07, 0.15),
            "body_roundness": Uniform(1.6, 4.0),
            "body_bottom": Uniform(0.5, 0.85),
            "body_top": Uniform(0.4, 0.7),
            "body_bulge": Uniform(0.3, 0.6),
            "spout_height": Uniform(0.15, 0.55),
            "spout_angle": Uniform(20.0, 60.0),
            "spout_curve": Uniform(0.0, 25.0),
            "spout_length": Uniform(0.05, 0.14),
            "spout_base_radius": Uniform(0.010, 0.016),
            "spout_tip_radius": Uniform(0.004, 0.008),
            "handle_top": Uniform(0.65, 0.9),
            "handle_bottom": Uniform(0.15, 0.45),
            "handle_reach": Uniform(0.03, 0.06),
            "handle_thickness": Uniform(0.008, 0.014),
            "handle_squareness": Uniform(2.0, 5.0),
            "lid_radius": Uniform(0.5, 0.95),
            "lid_height": Uniform(0.005, 0.012),
        },
    },
    build=build_teapot,
)
