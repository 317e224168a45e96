"""Parts shared by pouring vessels (teapots, watering cans): body, spout, handle, lid.

Both families are the same kinds of part in different proportions, which is what lets a skill
learned on teapots transfer to watering cans with part equivalences given by hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from partwarp.geometry import frame_from_axis
from partwarp.objects.base import Part, PartObject, params_record, require_positive
from partwarp.objects.primitives import (
    convex_hull,
    frustum_piece,
    resample_by_length,
    revolve,
    side_handle,
    tube,
)


@dataclass(frozen=True)
class Body:
    """A solid, convex body of revolution with a superellipse profile.

    radius: widest radius, reached at height bulge * height. roundness: superellipse exponent
    of the profile (2 = elliptical, larger = boxier). bottom, top: radius of the flat bottom and
    of the flat top, as fractions of radius.
    """

    radius: float
    height: float
    roundness: float
    bottom: float
    top: float
    bulge: float

    @classmethod
    def of(cls, params) -> Body:
        """The body described by a vessel's ``body_*`` parameters."""
        return cls(params.body_radius, params.body_height, params.body_roundness,
                   params.body_bottom, params.body_top, params.body_bulge)

    def validate(self) -> None:
        require_positive(body_radius=self.radius, body_height=self.height)
        if not 1.2 <= self.roundness <= 10:
            raise ValueError(f"body roundness must be in [1.2, 10], got {self.roundness}")
        for name, v in (("body bottom", self.bottom), ("body top", self.top)):
            if not 0.1 <= v < 1.0:
                raise ValueError(f"{name} must be a fraction of the radius in [0.1, 1), got {v}")
        if not 0.2 <= self.bulge <= 0.8:
            raise ValueError(f"body bulge must be in [0.2, 0.8], got {self.bulge}")

    def radius_at(self, z):
        """Radius of the body's surface at height z (vectorised; z within [0, height])."""
        p, zc = self.roundness, self.bulge * self.height
        z = np.asarray(z, dtype=np.float64)
        a_bottom = zc / (1 - self.bottom**p) ** (1 / p)
        a_top = (self.height - zc) / (1 - self.top**p) ** (1 / p)
        a = np.where(z < zc, a_bottom, a_top)
        u = np.clip(np.abs(z - zc) / a, 0.0, 1.0)
        return self.radius * (1 - u**p) ** (1 / p)

    def build(self) -> Part:
        z = np.linspace(0.0, self.height, 48)
        profile = np.vstack([[0.0, 0.0], np.column_stack([self.radius_at(z), z]),
                             [0.0, self.height]])
        mesh = revolve(profile)
        return Part("body", mesh, (convex_hull(mesh.vertices),))


def build_spout(body: Body, height: float, angle: float, curve: float, length: float,
                base_radius: float, tip_radius: float, samples: int = 32):
    """A tapered tube leaving the body on its +x side.

    height: where its axis leaves the body, as a fraction of body height. angle: elevation at
    the base (degrees above horizontal); curve: how much it bends upward along its length
    (degrees). Returns (part, frames) with frames ``spout_tip`` (z along the pouring direction)
    and ``spout_base``.
    """
    require_positive(spout_length=length, spout_base_radius=base_radius,
                     spout_tip_radius=tip_radius)
    if tip_radius > base_radius:
        raise ValueError(f"spout tip radius {tip_radius} m exceeds its base radius {base_radius} m")
    if not 0.0 <= angle + curve <= 85.0:
        raise ValueError(f"spout elevation {angle} + curve {curve} degrees must stay in [0, 85]")
    zs = height * body.height
    el = np.radians(angle)
    # Bury the base cap: its lowest/highest points span zs +- r cos(el) and stick out by r sin(el).
    span = np.linspace(zs - base_radius * np.cos(el), zs + base_radius * np.cos(el), 9)
    if span[0] < 0.0 or span[-1] > body.height:
        raise ValueError(f"spout at height {height} leaves the body (radius {base_radius} m)")
    x0 = float(body.radius_at(span).min()) - base_radius * np.sin(el) - 0.001
    # March along the centre line: straight while buried, then bending by ``curve`` over the
    # exposed ``length``.
    step = 2e-4
    buried = [np.array([x0, 0.0, zs])]
    direction = np.array([np.cos(el), 0.0, np.sin(el)])
    while buried[-1][0] < body.radius_at(min(buried[-1][2], body.height)) and (
            buried[-1][2] < body.height):
        buried.append(buried[-1] + step * direction)
    phi = el + np.radians(curve) * np.linspace(0.0, 1.0, int(length / step))
    exposed = buried[-1] + np.cumsum(
        step * np.column_stack([np.cos(phi), np.zeros_like(phi), np.sin(phi)]), axis=0)
    buried_length = step * (len(buried) - 1)
    if buried_length > 0.3 * length:
        raise ValueError(f"spout at height {height} and angle {angle} runs "
                         f"{buried_length * 1e3:.0f} mm inside the body: lower it or flatten it")
    path = resample_by_length(np.vstack([buried, exposed]), samples)
    radii = np.linspace(base_radius, tip_radius, samples)
    mesh, pieces = tube(path, radii)
    tangent = path[-1] - path[-2]
    frames = {
        "spout_tip": frame_from_axis(path[-1], tangent),
        "spout_base": frame_from_axis(path[0], path[1] - path[0]),
    }
    return Part("spout", mesh, tuple(pieces)), frames


def build_back_handle(body: Body, top: float, bottom: float, reach: float, thickness: float,
                      squareness: float):
    """A loop handle on the body's -x side (opposite the spout); heights as fractions."""
    handle_mesh, pieces, frames, sizes = side_handle(
        body.radius_at, top * body.height, bottom * body.height, reach, thickness, squareness,
        embed=thickness, azimuth=180.0)
    return (Part("handle", handle_mesh, tuple(pieces)),
            {f"handle_{k}": f for k, f in frames.items()},
            {f"handle_{k}": v for k, v in sizes.items()})


def build_lid(body: Body, radius: float, height: float) -> tuple[Part, dict]:
    """A disc with a knob resting on the body's flat top; radius as a fraction of the top."""
    require_positive(lid_radius=radius, lid_height=height)
    top_radius = body.top * body.radius
    if radius > 1.0:
        raise ValueError(f"lid radius {radius} is wider than the body's top (fraction <= 1)")
    rl, H = radius * top_radius, body.height
    rk, hk = 0.3 * rl, 0.8 * height
    mesh = revolve(np.array([[0, H], [rl, H], [rl, H + height], [rk, H + height],
                             [rk, H + height + hk], [0, H + height + hk]]))
    pieces = (frustum_piece(rl, rl, H, H + height),
              frustum_piece(rk, rk, H + height, H + height + hk))
    frames = {"lid_knob": frame_from_axis([0.0, 0.0, H + height + hk], [0.0, 0.0, 1.0])}
    return Part("lid", mesh, pieces), frames



def build_vessel(category: str, params, spout_curve: float,
                 lid: tuple[float, float] | None = None) -> PartObject:
    """A vessel from its ``body_*``, ``spout_*`` and ``handle_*`` parameters (see TeapotParams).

    ``lid``: (radius fraction, height) of a lid on the top, or None for no lid.
    """
    p = params
    body = Body.of(p)
    body.validate()
    if not 0.05 <= p.handle_bottom < p.handle_top <= 0.95:
        raise ValueError(f"handle attachments must satisfy 0.05 <= bottom < top <= 0.95, got "
                         f"{p.handle_bottom}, {p.handle_top}")
    spout, frames = build_spout(body, p.spout_height, p.spout_angle, spout_curve,
                                p.spout_length, p.spout_base_radius, p.spout_tip_radius)
    handle, handle_frames, handle_sizes = build_back_handle(
        body, p.handle_top, p.handle_bottom, p.handle_reach, p.handle_thickness,
        p.handle_squareness)
    parts = {"body": body.build(), "spout": spout, "handle": handle}
    frames.update(handle_frames)
    if lid is not None:
        parts["lid"], lid_frames = build_lid(body, *lid)
        frames.update(lid_frames)
    frames["top"] = frame_from_axis([0.0, 0.0, p.body_height], [0.0, 0.0, 1.0])
    sizes = {"body_radius": p.body_radius, "body_height": p.body_height, **handle_sizes}
    return PartObject(category, parts, params_record(p), frames, sizes)
