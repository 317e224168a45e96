"""The geometric segmenters split one mesh (or cloud) of a mug or rack into its parts."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from partwarp.geometry import make_pose
from partwarp.objects import FAMILIES, PartObject
from partwarp.objects.evaluate import nearest_part_accuracy
from partwarp.objects.importing import import_mesh
from partwarp.objects.segment import label_points, segment_mesh, segment_points


def randomly_placed(family: str, dist: str, seed: int) -> PartObject:
    """A family sample turned to a random azimuth and moved off the origin in xy."""
    rng = np.random.default_rng(seed)
    obj = FAMILIES[family].sample(dist, rng)
    pose = make_pose(Rotation.from_euler("z", rng.uniform(0, 2 * np.pi)),
                     [*rng.uniform(-0.05, 0.05, 2), 0.0])
    return obj.transformed(pose)


def one_mesh(obj: PartObject, join: str) -> trimesh.Trimesh:
    meshes = [p.mesh for p in obj.parts.values()]
    if join == "concatenate":
        return trimesh.util.concatenate(meshes)
    return trimesh.boolean.union(meshes, engine="manifold")


# racks also from "narrow": steep pegs running close to the trunk
CASES = [("mug", "train"), ("mug", "wide"), ("rack", "train"), ("rack", "wide"),
         ("rack", "narrow")]


@pytest.mark.parametrize("join", ["concatenate", "union"])
@pytest.mark.parametrize(("family", "dist"), CASES)
def test_one_mesh_is_split_into_its_parts(tmp_path, family, dist, join):
    for seed in range(3):
        obj = randomly_placed(family, dist, seed)
        path = tmp_path / f"{seed}.obj"
        one_mesh(obj, join).export(path)
        imported = import_mesh(path, family, recenter=False, collision=False)
        assert imported.part_names == FAMILIES[family].part_names
        accuracy = nearest_part_accuracy(obj, imported, np.random.default_rng(seed))
        assert accuracy >= 0.95, f"{family}/{dist} seed {seed} ({join}): {accuracy:.3f}"
        assert all(p.mesh.is_watertight for p in imported.parts.values())


def test_tapered_cup_with_handle_on_the_minus_y_side():
    obj = FAMILIES["mug"].build(FAMILIES["mug"].params_type(taper=0.3, cup_radius=0.05))
    obj = obj.transformed(make_pose(Rotation.from_euler("z", -90, degrees=True)))
    parts = segment_mesh(one_mesh(obj, "union"), "mug")
    assert parts["handle"].bounds[0, 1] < -0.05  # found where it is, not at +x
    assert parts["cup"].bounds[0, 1] > -0.052


def test_cloud_labels_match_parts_and_a_hidden_handle_gives_none():
    obj = randomly_placed("mug", "train", 7)
    clouds = obj.sample_points(6000, np.random.default_rng(0))
    points = np.vstack([clouds["cup"], clouds["handle"]])
    truth = np.r_[np.zeros(len(clouds["cup"]), bool), np.ones(len(clouds["handle"]), bool)]
    assert (label_points(points, "mug") == truth).mean() >= 0.95
    parts = segment_points(points, "mug")
    assert set(parts) == {"cup", "handle"} and len(parts["handle"]) > 0
    assert not label_points(clouds["cup"], "mug").any()


def test_a_cloud_seen_from_one_side_is_segmented():
    obj = randomly_placed("rack", "train", 3)
    clouds = obj.sample_points(8000, np.random.default_rng(0))
    center = np.mean(clouds["trunk"][:, :2], axis=0)
    view = np.mean(clouds["branch"][:, :2], axis=0) - center
    # keep the half of every part that faces a camera placed on the peg's side
    kept = {k: p[(p[:, :2] - center) @ view > 0] for k, p in clouds.items()}
    points = np.vstack([kept["trunk"], kept["branch"]])
    truth = np.r_[np.zeros(len(kept["trunk"]), bool), np.ones(len(kept["branch"]), bool)]
    assert (label_points(points, "rack") == truth).mean() >= 0.95


def test_unknown_category_and_missing_protrusion_are_named():
    cup = FAMILIES["mug"].sample("train", np.random.default_rng(0)).parts["cup"].mesh
    with pytest.raises(ValueError, match="no geometric segmenter for category 'teapot'"):
        segment_mesh(cup, "teapot")
    with pytest.raises(ValueError, match="found no handle"):
        segment_mesh(cup, "mug")
