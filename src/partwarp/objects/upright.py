"""Which way is up: a user's mesh's up axis, read from the geometry of its category.

Files come with any of six up axes (ShapeNet and glTF: y; most CAD: z). For a category with a
rule (``RULES``) the up axis lies along the body's axis of revolution, the one of x, y, z
about which the body (the family's first part, or the whole mesh) is roundest
(:func:`partwarp.objects.revolution.non_roundness`: a cup, a bowl, a rack's trunk and a
teapot's body are round about their axis and far from round about the other two). Which end
is up is read from what the category has there:

- mug, bowl: the opening. Near the axis, an open vessel's surface starts at once at the
  bottom (the floor) but only far below the top (the rim stands around an empty middle).
  A closed vessel shows no such gap, and falls back on its wider end being the top.
- rack: the base, wider than the trunk, is at the bottom; a bare trunk falls back on the peg
  rising away from it (a peg tilts up so that a mug stays on it).
- teapot: the lid is above the body; watering can: the spout rises away from the body.

Each rule gives a score in [-1, 1], positive when the axis's + end is up.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from partwarp.objects.registry import FAMILIES
from partwarp.objects.revolution import fit_profile, non_roundness

AXES = ("x", "y", "z", "-x", "-y", "-z")
AUTO = "auto"

# Rotation that takes the named source up axis to +z (the smallest rotation; -z flips about x).
# For "y" this is +90 deg about x: (x, y, z) -> (x, -z, y).
_UP_ROTATIONS = {
    "z": Rotation.identity(),
    "-z": Rotation.from_euler("x", 180, degrees=True),
    "y": Rotation.from_euler("x", 90, degrees=True),
    "-y": Rotation.from_euler("x", -90, degrees=True),
    "x": Rotation.from_euler("y", -90, degrees=True),
    "-x": Rotation.from_euler("y", 90, degrees=True),
}

SAMPLES = 10000  # surface samples of the body that the rules read
NEAR_AXIS = 0.5  # an opening's middle: within this fraction of the body's local radius
MIN_GAP = 0.05  # an opening leaves at least this share of the height empty along the axis
AXIS_MARGIN = 2.0  # auto: the next axis must be this many times less round than the best
SIGN_MIN = 0.15  # auto: weaker end evidence is no evidence
# a given up axis is refused when the geometry says otherwise this clearly
REFUSE_ROUNDNESS, REFUSE_ROUNDNESS_GAP, REFUSE_SIGN = 3.0, 0.2, 0.4


@dataclass(frozen=True)
class UpAxis:
    """A file's up axis: ``up`` (one of ``AXES``), whether it was ``detected`` from the
    geometry or given, and the ``evidence`` in words."""

    up: str
    detected: bool
    evidence: str


class UpAxisError(ValueError):
    """The geometry contradicts a given up axis (``detected``: the one it shows), or, with
    ``detected`` None, does not tell it."""

    def __init__(self, message: str, detected: str | None) -> None:
        super().__init__(message)
        self.detected = detected


def up_rotation(up: str) -> Rotation:
    """The rotation taking the source up axis ``up`` (e.g. ``"y"``, ``"-x"``) onto +z."""
    if up not in _UP_ROTATIONS:
        raise ValueError(f"up must be one of {sorted(_UP_ROTATIONS)}, got {up!r}")
    return _UP_ROTATIONS[up]


def resolve_up(parts: Mapping[str, trimesh.Trimesh], category: str, up: str = AUTO,
               name: str = "mesh") -> UpAxis:
    """The up axis of an object given as meshes in its file's frame.

    ``parts``: the object's part meshes by part name, or one whole mesh under any other name.
    ``up="auto"`` detects it by the category's rule (module doc); a category without a rule
    keeps the file's z. A given axis is checked against the rule and refused (UpAxisError)
    only where the geometry clearly disagrees. Raises ValueError naming ``name`` when auto
    cannot tell (UpAxisError with ``detected`` None: a body round about two axes, or no
    evidence for either end).
    """
    if up != AUTO:
        up_rotation(up)
    if category not in RULES:
        return UpAxis("z" if up == AUTO else up, False,
                      f"no up-axis rule for {category!r}" if up == AUTO else "given")
    body = _body_points(parts, category)
    roundness = np.array([non_roundness(_turned(body, line)) for line in "xyz"])
    order = np.argsort(roundness)
    line = "xyz"[order[0]]
    sign, why = RULES[category](_turned_parts(parts, body, line, category), category)
    detected = line if sign >= 0 else f"-{line}"
    evidence = (f"round about {line} ({roundness[order[0]]:.2f} vs {roundness[order[1]]:.2f} "
                f"about {'xyz'[order[1]]}); {why}")
    if up == AUTO:
        if roundness[order[1]] < AXIS_MARGIN * roundness[order[0]] or abs(sign) < SIGN_MIN:
            raise UpAxisError(f"{name}: cannot tell the up axis of this {category} from its "
                              f"geometry ({evidence}); give the up axis", None)
        return UpAxis(detected, True, evidence)
    given = roundness["xyz".index(up[-1])]
    if up[-1] != line and given > max(REFUSE_ROUNDNESS * roundness[order[0]],
                                      roundness[order[0]] + REFUSE_ROUNDNESS_GAP):
        raise UpAxisError(f"{name}: up {up!r} disagrees with the geometry: the {category} is "
                          f"not round about {up[-1]} ({given:.2f}) but is about {line} "
                          f"({evidence}); its up axis looks like {detected!r}", detected)
    if up[-1] == line and (sign > 0) != (up[0] != "-") and abs(sign) >= REFUSE_SIGN:
        raise UpAxisError(f"{name}: up {up!r} turns this {category} upside down (with "
                          f"{line!r} up: {why}); its up axis looks like {detected!r}", detected)
    return UpAxis(up, False, "given")


# ---------------------------------------------------------------------------------------------
# Rules: oriented part points (the candidate axis as +z; "body" always present) -> score, words


Points = Mapping[str, np.ndarray]


def _opening(points: Points, category: str) -> tuple[float, str]:
    body = points["body"]
    profile = fit_profile(body)
    near = body[profile.radial_distance(body) < NEAR_AXIS * profile.radius_at(body[:, 2])]
    low, high = body[:, 2].min(), body[:, 2].max()
    if len(near):
        # how far along the axis from each end the first surface near the axis lies
        top, bottom = (high - near[:, 2].max()) / (high - low), (near[:, 2].min() - low) / (
            high - low)
        if max(top, bottom) >= MIN_GAP:
            score = (top - bottom) / max(top, bottom)
            return score, (f"open at the {'top' if score > 0 else 'bottom'} end (empty "
                           f"{100 * max(top, bottom):.0f}% of the height down the axis, "
                           f"{100 * min(top, bottom):.0f}% at the other end)")
    wider = _wider_top(profile.radius)
    return wider, f"no opening; {'wider' if wider > 0 else 'narrower'} at the top end"


def _rack(points: Points, category: str) -> tuple[float, str]:
    from partwarp.objects.segment import label_points

    base = -_wider_top(fit_profile(points["body"]).radius)
    if abs(base) >= REFUSE_SIGN:
        return base, f"base at the {'bottom' if base > 0 else 'top'} end"
    peg = points.get("branch")
    if peg is None:
        peg = points["body"][label_points(points["body"], category)]
    return _rise(peg, points["body"], "peg")


def _teapot(points: Points, category: str) -> tuple[float, str]:
    body = points["body"]
    lift = (points["lid"][:, 2].mean() - body[:, 2].mean()) / np.ptp(body[:, 2])
    return float(np.clip(2 * lift, -1, 1)), f"lid {'above' if lift > 0 else 'below'} the body"


def _watering_can(points: Points, category: str) -> tuple[float, str]:
    return _rise(points["spout"], points["body"], "spout")


def _rise(part: np.ndarray, body: np.ndarray, what: str) -> tuple[float, str]:
    """The sine of the angle at which ``part`` leaves the body's axis (up: positive)."""
    if len(part) < 20:
        return 0.0, f"no {what} found"
    radial = fit_profile(body).radial_distance(part)
    slope = np.polyfit(radial, part[:, 2], 1)[0]
    score = float(slope / np.hypot(1.0, slope))
    angle = np.degrees(np.arcsin(score))
    return score, f"{what} {'rises' if score > 0 else 'falls'} at {abs(angle):.0f} deg"


def _wider_top(radius: np.ndarray) -> float:
    """(top - bottom) / larger of the radii of the end quarters of a profile's bins."""
    quarter = max(1, len(radius) // 4)
    top, bottom = np.median(radius[-quarter:]), np.median(radius[:quarter])
    return float((top - bottom) / max(top, bottom, 1e-300))


RULES: dict[str, Callable[[Points, str], tuple[float, str]]] = {
    "mug": _opening, "bowl": _opening, "rack": _rack, "teapot": _teapot,
    "watering_can": _watering_can,
}
"""Category -> its rule for which end is up (module doc)."""


def _body_points(parts: Mapping[str, trimesh.Trimesh], category: str) -> np.ndarray:
    body = FAMILIES[category].part_names[0]
    if body in parts:
        return _samples(parts[body])
    return _samples(trimesh.util.concatenate(list(parts.values())))  # type: ignore[arg-type]


def _turned_parts(parts: Mapping[str, trimesh.Trimesh], body: np.ndarray, line: str,
                  category: str) -> dict[str, np.ndarray]:
    """The samples of the body (as "body") and of each named part of the category, with the
    axis ``line`` turned to +z."""
    turned = {name: _turned(_samples(mesh), line) for name, mesh in parts.items()
              if name in FAMILIES[category].part_names}
    turned["body"] = _turned(body, line)
    return turned


def _samples(mesh: trimesh.Trimesh) -> np.ndarray:
    # a fixed generator: the same mesh always gets the same answer
    points, _ = trimesh.sample.sample_surface(mesh, SAMPLES, seed=np.random.default_rng(0))
    return np.asarray(points, dtype=np.float64)


def _turned(points: np.ndarray, line: str) -> np.ndarray:
    return up_rotation(line).apply(points)
