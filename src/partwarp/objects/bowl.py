"""Bowls: one part ``bowl``, a shell of revolution on a solid foot."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from partwarp.geometry import frame_from_axis
from partwarp.objects.base import Family, Part, PartObject, Uniform, params_record, require_positive
from partwarp.objects.primitives import frustum_piece, revolve, shell_pieces

_BANDS = 4  # radial bands of convex pieces along the wall
_WEDGES = 16


@dataclass(frozen=True)
class BowlParams:
    """Bowl geometry; lengths in metres.

    radius: inner radius at the rim. depth: inner depth from rim to the bottom of the inside.
    flare: exponent k of the inside profile z = depth * (r / radius)^k — 2 is round, larger
    values give a flat bottom with flaring walls, values near 1 a cone.
    foot_radius: radius of the solid foot, as a fraction of radius. foot_height: its height.
    """

    radius: float = 0.075
    depth: float = 0.045
    flare: float = 2.0
    wall: float = 0.0035
    foot_radius: float = 0.4
    foot_height: float = 0.008

    def inner_profile(self, samples: int = 24) -> np.ndarray:
        """(samples, 2) (r, z) points of the inside surface, from the centre to the rim."""
        r = self.radius * np.linspace(0.0, 1.0, samples) ** 0.7  # denser near the centre
        z = self.foot_height + self.wall + self.depth * (r / self.radius) ** self.flare
        return np.column_stack([r, z])

    def validate(self) -> None:
        require_positive(radius=self.radius, depth=self.depth, flare=self.flare, wall=self.wall,
                         foot_radius=self.foot_radius, foot_height=self.foot_height)
        if not 1.1 <= self.flare <= 5.0:
            raise ValueError(f"flare must be in [1.1, 5], got {self.flare}")
        if self.wall >= 0.3 * self.depth:
            raise ValueError(f"wall {self.wall} m is too thick for depth {self.depth} m")
        if not 0.1 <= self.foot_radius <= 0.8:
            raise ValueError(f"foot_radius must be a fraction of radius in [0.1, 0.8], got "
                             f"{self.foot_radius}")


def _offset(curve: np.ndarray, distance: float) -> np.ndarray:
    """Offset an (r, z) curve by ``distance`` along its downward/outward normal."""
    tangent = np.gradient(curve, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.column_stack([tangent[:, 1], -tangent[:, 0]])  # rotate tangent clockwise
    out = curve + distance * normal
    out[0, 0] = 0.0  # keep the centre on the axis
    return out


def build_bowl(params: BowlParams) -> PartObject:
    """Build a bowl; raises ValueError naming the impossible parameter."""
    params.validate()
    p = params
    inner = p.inner_profile()
    outer = _offset(inner, p.wall)
    r_foot = p.foot_radius * p.radius
    # The outside surface below the foot's edge is replaced by the solid foot.
    keep = outer[:, 0] > r_foot
    z_foot_top = float(np.interp(r_foot, outer[:, 0], outer[:, 1]))
    profile = np.vstack([
        [[0.0, 0.0], [r_foot, 0.0], [r_foot, z_foot_top]],
        outer[keep],
        inner[::-1],
    ])
    mesh = revolve(profile)

    bands = np.linspace(0, len(inner) - 1, _BANDS + 1).round().astype(int)
    pieces = [frustum_piece(r_foot, r_foot, 0.0, z_foot_top), *shell_pieces(inner[bands],
                                                                             outer[bands], _WEDGES)]
    rim_z = float(inner[-1, 1])
    frames = {
        "base": frame_from_axis([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        "rim": frame_from_axis([0.0, 0.0, rim_z], [0.0, 0.0, 1.0]),
        "inside_bottom": frame_from_axis([0.0, 0.0, inner[0, 1]], [0.0, 0.0, 1.0]),
    }
    sizes = {"rim_radius": p.radius, "outer_radius": float(outer[-1, 0]), "height": rim_z,
             "foot_radius": r_foot}
    return PartObject("bowl", {"bowl": Part("bowl", mesh, tuple(pieces))}, params_record(p),
                      frames, sizes)


BOWL = Family(
    name="bowl",
    part_names=("bowl",),
    params_type=BowlParams,
    distributions={
        "train": {
            "radius": Uniform(0.07, 0.08),
            "depth": Uniform(0.04, 0.05),
            "flare": Uniform(1.8, 2.2),
            "wall": Uniform(0.003, 0.004),
            "foot_radius": Uniform(0.35, 0.45),
            "foot_height": Uniform(0.006, 0.010),
        },
        "wide": {
            "radius": Uniform(0.05, 0.10),
            "depth": Uniform(0.025, 0.07),
            "flare": Uniform(1.3, 3.5),
            "wall": Uniform(0.002, 0.006),
            "foot_radius": Uniform(0.25, 0.5),
            "foot_height": Uniform(0.002, 0.015),
        },
    },
    build=build_bowl,
)
