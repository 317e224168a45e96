"""Real meshes (../shared/data/real, or $PARTWARP_REAL_DATA): each imports with its up axis
found, a plausible size once scaled, and a split that passes the checks; unscaled ShapeNet
files are refused with a scale near the right one."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest

from partwarp.objects.importing import import_mesh, load_part_folder
from partwarp.objects.plausible import ImplausibleSizeError

REAL = Path(os.environ.get("PARTWARP_REAL_DATA",
                           Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real"))
# folder -> category, the folder's up axis and scale to metres (its README)
KINDS = {"mugs": ("mug", "y", 0.18), "bowls": ("bowl", "y", 0.22), "racks": ("rack", "z", 0.3),
         "kettles": ("teapot", "y", 0.3)}


def sources(folder: str) -> list[Path]:
    path = REAL / folder
    return sorted(path.iterdir()) if path.is_dir() else []


def imported(source: Path, category: str, scale: float):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read = load_part_folder if source.is_dir() else import_mesh
        obj = read(source, category, scale=scale, collision=False)
    return obj, [str(w.message) for w in caught]


pytestmark = pytest.mark.skipif(not REAL.is_dir(), reason=f"no real meshes at {REAL} (set "
                                "PARTWARP_REAL_DATA to the folder of mugs/, bowls/, racks/)")


@pytest.mark.parametrize("folder", ["bowls", "racks", "kettles"])
def test_up_axis_and_size_of_every_real_object(folder):
    category, up, scale = KINDS[folder]
    for source in sources(folder):
        obj, caught = imported(source, category, scale)
        assert obj.params["up"] == up and obj.params["up_detected"], source.name
        assert not caught, caught


@pytest.mark.slow
def test_real_mugs_stand_on_their_floor_and_their_handles_pass_the_checks():
    category, up, scale = KINDS["mugs"]
    found = []
    for source in sources("mugs"):
        obj, caught = imported(source, category, scale)
        assert obj.params["up"].lstrip("-") == up and not caught, (source.name, caught)
        found.append(obj.params["up"])
    # ShapeNet has the odd mug modelled upside down (its floor at +y, nothing at -y): the
    # import stands it on its floor and says so in up_evidence
    assert found.count(up) >= 0.8 * len(found)


@pytest.mark.parametrize("folder", ["mugs", "racks"])
def test_unscaled_shapenet_files_are_refused_with_a_scale_near_the_right_one(folder):
    category, _, scale = KINDS[folder]
    for source in sources(folder)[:2]:
        with pytest.raises(ImplausibleSizeError) as info:
            import_mesh(source, category, collision=False)
        assert 0.6 * scale <= info.value.factor <= 1.5 * scale
