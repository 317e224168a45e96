"""Shape model training, generation and the model file format."""

import json
import zipfile

import numpy as np
import pytest
import trimesh

from partwarp.geometry import chamfer, estimate_normals
from partwarp.objects import get_family
from partwarp.warp import FORMAT_VERSION, ModelFileError, ShapeModel, train_shape_model


@pytest.fixture(scope="module")
def meshes():
    rng = np.random.default_rng(0)
    return [get_family("mug").sample("train", rng).parts["handle"].mesh for _ in range(4)]


@pytest.fixture(scope="module")
def model(meshes):
    return train_shape_model(meshes, np.random.default_rng(1), n_points=300, cpd_points=120)


def test_model_shapes_and_no_degenerate_components(model, meshes):
    assert model.n_components == 3
    assert model.generate_points(None).shape == (300, 3)
    assert (model.variances > 1e-6 * model.variances.max()).all()
    mesh = model.generate_mesh(model.train_latents[0])
    assert mesh.faces.shape == meshes[model.metadata["canonical_index"]].faces.shape


def test_training_latents_reproduce_the_examples(model, meshes):
    for latent, mesh in zip(model.train_latents, meshes, strict=True):
        assert chamfer(model.generate_mesh(latent).sample(2000), mesh.sample(2000)) < 2e-3


def test_size_is_kept_not_normalised():
    rng = np.random.default_rng(2)
    base = get_family("mug").sample("train", rng).parts["cup"].mesh
    examples = [base.copy().apply_scale(s) for s in (0.8, 1.0, 1.25)]
    model = train_shape_model(examples, rng, n_points=300, cpd_points=120)
    widths = [np.ptp(model.generate_points(v)[:, 0]) for v in model.train_latents]
    assert widths[2] / widths[0] == pytest.approx(1.25 / 0.8, rel=0.1)


@pytest.mark.parametrize(("family", "part"), [("mug", "handle"), ("rack", "branch")])
def test_the_mean_shape_of_a_thin_part_is_as_thick_as_its_examples(family, part):
    # the examples lie a few mm apart, more than the part is thick: warps that shuffle
    # points round its cross-section (CPD alpha 0.01) averaged to a mean half as thick
    # (measured 0.49 and 0.42 of the canonical's thickness; 0.90 and 0.90 with alpha 1)
    examples = [o.parts[part].mesh for o in get_family(family).sample_many("train", 5, 1000)]
    model = train_shape_model(examples, np.random.default_rng(1000), n_points=800,
                              cpd_points=150)

    def thickness(points: np.ndarray) -> float:
        return float(np.linalg.svd(points - points.mean(axis=0), compute_uv=False)[-1])

    assert thickness(model.generate_points(None)) > 0.8 * thickness(model.points)


def test_normals_are_unit_surface_normals(model, meshes):
    canonical = meshes[model.metadata["canonical_index"]]
    np.testing.assert_allclose(np.linalg.norm(model.normals, axis=1), 1.0)
    _, _, faces = trimesh.proximity.closest_point(canonical, model.points)
    # mesh-trained: the outward normal of the face each canonical point lies on
    agree = np.einsum("ij,ij->i", model.normals, canonical.face_normals[faces]) > 0.999
    assert agree.mean() > 0.95


def test_point_set_normals_are_estimated_by_local_pca():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    normals = estimate_normals(sphere.sample(3000, seed=0))
    points = sphere.sample(3000, seed=0)
    radial = points / np.linalg.norm(points, axis=1, keepdims=True)
    assert np.median(np.abs(np.einsum("ij,ij->i", normals, radial))) > 0.99


def test_sampled_latents_follow_training_variances(model):
    z = model.sample_latents(4000, np.random.default_rng(0))
    np.testing.assert_allclose(z.var(0), model.variances, rtol=0.1)


def test_save_load_round_trip_is_exact(model, tmp_path):
    path = tmp_path / "handle.npz"
    model.save(path)
    loaded = ShapeModel.load(path)
    for name in ("points", "normals", "vertices", "faces", "mean", "components", "variances",
                 "train_latents"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(model, name))
    assert loaded.metadata == json.loads(json.dumps(model.metadata))


def test_bad_files_fail_with_file_and_reason(model, tmp_path):
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match="corrupt.npz.*not a readable"):
        ShapeModel.load(corrupt)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(ModelFileError,
                       match=r"foreign\.npz: not a partwarp\.shape_model file \(no readable"):
        ShapeModel.load(foreign)
    newer = tmp_path / "newer.npz"
    model.save(newer)
    with zipfile.ZipFile(newer) as z:
        arrays = {n[:-4]: np.load(z.open(n)) for n in z.namelist()}
    meta = json.loads(str(arrays.pop("metadata")))
    meta["version"] = FORMAT_VERSION + 1
    np.savez(newer, metadata=np.array(json.dumps(meta)), **arrays)
    with pytest.raises(ModelFileError, match="newer.npz.*newer than"):
        ShapeModel.load(newer)
    with pytest.raises(ModelFileError, match=r"missing\.npz: no such file"):
        ShapeModel.load(tmp_path / "missing.npz")


def test_bad_training_inputs(meshes):
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="at least 2 training examples"):
        train_shape_model(meshes[:1], rng)
    with pytest.raises(ValueError, match="n_components must be between 1 and K - 1 = 3"):
        train_shape_model(meshes, rng, n_components=4)
    bad = np.ones((50, 3))
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="training example 1 contains 1 points with NaN"):
        train_shape_model([np.random.default_rng(0).normal(size=(50, 3)), bad], rng)
