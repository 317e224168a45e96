"""Mug racks: a ``trunk`` (post on a round base) and one ``branch`` (a straight peg)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from partwarp.geometry import frame_from_axis
from partwarp.objects.base import Family, Part, PartObject, Uniform, params_record, require_positive
from partwarp.objects.primitives import convex_hull, frustum_piece, revolve


@dataclass(frozen=True)
class RackParams:
    """Rack geometry; lengths in metres, angles in degrees.

    peg_height: height of the peg's axis where it leaves the trunk, as a fraction of
    trunk_height. peg_angle: elevation of the peg above horizontal (steep = the peg runs close
    to the trunk, the hard "narrow rack" case). peg_azimuth: direction of the peg about +z,
    0 = +x. peg_length: exposed length from the trunk's surface to the tip.
    """

    base_radius: float = 0.075
    base_height: float = 0.013
    trunk_radius: float = 0.011
    trunk_height: float = 0.30
    peg_height: float = 0.6
    peg_angle: float = 30.0
    peg_azimuth: float = 0.0
    peg_length: float = 0.10
    peg_radius: float = 0.0065

    def peg_axis(self) -> np.ndarray:
        """Unit vector along the peg, from the trunk to the tip."""
        el, az = np.radians(self.peg_angle), np.radians(self.peg_azimuth)
        return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])

    def validate(self) -> None:
        require_positive(base_radius=self.base_radius, base_height=self.base_height,
                         trunk_radius=self.trunk_radius, trunk_height=self.trunk_height,
                         peg_length=self.peg_length, peg_radius=self.peg_radius)
        if self.trunk_radius >= self.base_radius:
            raise ValueError(f"trunk_radius {self.trunk_radius} m must be below base_radius "
                             f"{self.base_radius} m")
        if self.peg_radius >= 0.9 * self.trunk_radius:
            raise ValueError(f"peg_radius {self.peg_radius} m must be below 0.9 x trunk_radius "
                             f"({0.9 * self.trunk_radius:.4f} m) so the peg is anchored in it")
        if not 0.0 <= self.peg_angle <= 75.0:
            raise ValueError(f"peg_angle must be in [0, 75] degrees, got {self.peg_angle}")
        z = self.peg_height * self.trunk_height
        if not self.base_height + 0.02 < z < self.trunk_height - 0.01:
            raise ValueError(f"peg_height {self.peg_height} puts the peg at z = {z:.3f} m, off "
                             f"the trunk (base top {self.base_height} m, top "
                             f"{self.trunk_height} m)")
        tip = z + self.peg_length * np.sin(np.radians(self.peg_angle))
        if tip > 2 * self.trunk_height:
            raise ValueError(f"peg tip at z = {tip:.3f} m is absurdly high for the trunk")


def build_rack(params: RackParams) -> PartObject:
    """Build a rack; raises ValueError naming the impossible parameter."""
    params.validate()
    p = params
    Rb, hb, rt, H = p.base_radius, p.base_height, p.trunk_radius, p.trunk_height
    trunk_mesh = revolve(np.array([[0, 0], [Rb, 0], [Rb, hb], [rt, hb], [rt, H], [0, H]]))
    trunk_pieces = (frustum_piece(Rb, Rb, 0.0, hb), frustum_piece(rt, rt, hb, H))

    axis = p.peg_axis()
    root = np.array([0.0, 0.0, p.peg_height * H])  # where the peg's axis meets the trunk's axis
    # Start the peg just inside the trunk: far enough in that its whole end cap (tilted by the
    # elevation) is buried, so the peg meets the trunk without a gap and barely overlaps it.
    r, cos_el, sin_el = p.peg_radius, np.cos(np.radians(p.peg_angle)), np.sin(np.radians(
        p.peg_angle))
    s_start = max(0.0, (np.sqrt(rt**2 - r**2) - r * sin_el - 0.0005) / cos_el)
    s_surface = rt / cos_el  # where the axis leaves the trunk; exposed length starts here
    base = root + s_start * axis
    exposed_from = root + s_surface * axis
    tip = exposed_from + p.peg_length * axis
    branch_mesh = trimesh.creation.cylinder(radius=r, segment=[base, tip], sections=24)
    frames = {
        "peg_base": frame_from_axis(exposed_from, axis),
        "peg_tip": frame_from_axis(tip, axis),
        "trunk_top": frame_from_axis([0.0, 0.0, H], [0.0, 0.0, 1.0]),
    }
    sizes = {"peg_radius": r, "peg_length": p.peg_length, "trunk_radius": rt,
             "trunk_height": H}
    parts = {
        "trunk": Part("trunk", trunk_mesh, trunk_pieces),
        "branch": Part("branch", branch_mesh, (convex_hull(branch_mesh.vertices),)),
    }
    return PartObject("rack", parts, params_record(p), frames, sizes)


_TRAIN = {
    "base_radius": Uniform(0.07, 0.08),
    "base_height": Uniform(0.012, 0.015),
    "trunk_radius": Uniform(0.010, 0.012),
    "trunk_height": Uniform(0.28, 0.32),
    "peg_height": Uniform(0.55, 0.65),
    "peg_angle": Uniform(25.0, 35.0),
    "peg_azimuth": Uniform(-5.0, 5.0),
    "peg_length": Uniform(0.09, 0.11),
    "peg_radius": Uniform(0.006, 0.007),
}

RACK = Family(
    name="rack",
    part_names=("trunk", "branch"),
    params_type=RackParams,
    distributions={
        "train": _TRAIN,
        "wide": {
            "base_radius": Uniform(0.06, 0.10),
            "base_height": Uniform(0.008, 0.02),
            "trunk_radius": Uniform(0.008, 0.016),
            "trunk_height": Uniform(0.22, 0.38),
            "peg_height": Uniform(0.4, 0.8),
            "peg_angle": Uniform(10.0, 60.0),
            "peg_azimuth": Uniform(-30.0, 30.0),
            "peg_length": Uniform(0.06, 0.15),
            "peg_radius": Uniform(0.004, 0.009),
        },
        # The paper's hard case: a steep peg that runs close to the trunk.
        "narrow": {**_TRAIN, "peg_angle": Uniform(50.0, 65.0)},
    },
    build=build_rack,
)
