"""Mugs: a hollow ``cup`` with a floor and a loop ``handle`` on its +x side."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from partwarp.geometry import frame_from_axis
from partwarp.objects.base import Family, Part, PartObject, Uniform, params_record, require_positive
from partwarp.objects.primitives import (
    frustum_piece,
    revolve,
    shell_pieces,
    side_handle,
)


@dataclass(frozen=True)
class MugParams:
    """Mug geometry; lengths in metres.

    cup_radius: outer radius at the rim. taper: bottom radius = cup_radius * (1 - taper).
    wall, floor: wall and floor thickness. handle_center, handle_span: height of the handle's
    middle and distance between its two attachments, as fractions of cup_height.
    handle_reach: how far the handle's outer surface stands out from the wall.
    handle_thickness: diameter of the handle's round cross-section.
    handle_squareness: loop shape, 2 = round, about 3.5 = D-shaped, 6 = squarish.
    """

    cup_radius: float = 0.045
    cup_height: float = 0.095
    taper: float = 0.05
    wall: float = 0.0035
    floor: float = 0.006
    handle_center: float = 0.55
    handle_span: float = 0.6
    handle_reach: float = 0.03
    handle_thickness: float = 0.008
    handle_squareness: float = 2.5

    def wall_radius(self, z):
        """Outer radius of the cup at height z (vectorised)."""
        bottom = self.cup_radius * (1.0 - self.taper)
        return bottom + (self.cup_radius - bottom) * np.asarray(z) / self.cup_height

    def handle_heights(self) -> tuple[float, float]:
        """Heights of the handle's top and bottom attachments (centre line)."""
        zc, half = self.handle_center * self.cup_height, 0.5 * self.handle_span * self.cup_height
        return zc + half, zc - half

    def validate(self) -> None:
        require_positive(cup_radius=self.cup_radius, cup_height=self.cup_height, wall=self.wall,
                         floor=self.floor, handle_span=self.handle_span,
                         handle_reach=self.handle_reach, handle_thickness=self.handle_thickness)
        if not 0.0 <= self.taper < 0.6:
            raise ValueError(f"taper must be in [0, 0.6), got {self.taper}")
        if self.wall >= 0.4 * self.cup_radius * (1 - self.taper):
            raise ValueError(f"wall {self.wall} m is too thick for cup radius {self.cup_radius} m")
        if self.floor >= 0.5 * self.cup_height:
            raise ValueError(f"floor {self.floor} m is too thick for height {self.cup_height} m")
        if not 1.5 <= self.handle_squareness <= 10:
            raise ValueError(
                f"handle_squareness must be in [1.5, 10], got {self.handle_squareness}")
        top, bottom = self.handle_heights()
        t = self.handle_thickness
        if top + t / 2 > self.cup_height - 0.002 or bottom - t / 2 < 0.002:
            raise ValueError(
                f"handle spans z = {bottom:.3f}..{top:.3f} m, outside the cup (height "
                f"{self.cup_height} m): lower handle_span or move handle_center"
            )
        if self.handle_reach - 1.5 * t < 0.005:
            raise ValueError(
                f"handle cannot reach around: reach {self.handle_reach} m leaves no opening for "
                f"thickness {t} m (need reach >= 1.5 x thickness + 5 mm)"
            )
        if top - bottom - t < 0.008:
            raise ValueError(f"handle opening is shorter than 8 mm (span {top - bottom:.3f} m)")


def build_mug(params: MugParams) -> PartObject:
    """Build a mug; raises ValueError naming the impossible parameter."""
    params.validate()
    p = params
    R, H, w, f = p.cup_radius, p.cup_height, p.wall, p.floor
    r_bottom = float(p.wall_radius(0.0))
    r_floor = float(p.wall_radius(f))
    outer = np.array([[r_floor, f], [R, H]])
    inner = outer - [w, 0.0]
    profile = [[0.0, 0.0], [r_bottom, 0.0], *outer, *inner[::-1], [0.0, f]]
    cup_mesh = revolve(np.array(profile))
    cup_pieces = [frustum_piece(r_bottom, r_floor, 0.0, f), *shell_pieces(inner, outer)]

    top, bottom = p.handle_heights()
    handle_mesh, handle_pieces, handle_frames, handle_sizes = side_handle(
        p.wall_radius, top, bottom, p.handle_reach, p.handle_thickness, p.handle_squareness,
        embed=w / 2)
    frames = {
        "rim": frame_from_axis([0.0, 0.0, H], [0.0, 0.0, 1.0]),
        **{f"handle_{k}": f for k, f in handle_frames.items()},
    }
    sizes = {
        "rim_radius": R,
        "rim_inner_radius": R - w,
        "cup_height": H,
        "handle_opening_width": handle_sizes["opening_width"],
        "handle_opening_height": handle_sizes["opening_height"],
        "handle_thickness": p.handle_thickness,
    }
    parts = {
        "cup": Part("cup", cup_mesh, tuple(cup_pieces)),
        "handle": Part("handle", handle_mesh, tuple(handle_pieces)),
    }
    return PartObject("mug", parts, params_record(p), frames, sizes)


MUG = Family(
    name="mug",
    part_names=("cup", "handle"),
    params_type=MugParams,
    distributions={
        "train": {
            "cup_radius": Uniform(0.040, 0.048),
            "cup_height": Uniform(0.085, 0.105),
            "taper": Uniform(0.0, 0.1),
            "wall": Uniform(0.003, 0.004),
            "floor": Uniform(0.005, 0.007),
            "handle_center": Uniform(0.5, 0.58),
            "handle_span": Uniform(0.55, 0.65),
            "handle_reach": Uniform(0.026, 0.032),
            "handle_thickness": Uniform(0.007, 0.009),
            "handle_squareness": Uniform(2.0, 3.0),
        },
        "wide": {
            "cup_radius": Uniform(0.030, 0.060),
            "cup_height": Uniform(0.070, 0.140),
            "taper": Uniform(0.0, 0.3),
            "wall": Uniform(0.002, 0.006),
            "floor": Uniform(0.004, 0.010),
            "handle_center": Uniform(0.35, 0.75),
            "handle_span": Uniform(0.3, 0.8),
            "handle_reach": Uniform(0.018, 0.045),
            "handle_thickness": Uniform(0.005, 0.014),
            "handle_squareness": Uniform(2.0, 6.0),
        },
    },
    build=build_mug,
)
