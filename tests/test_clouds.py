"""Point-cloud files: round trips and clear errors."""

import numpy as np
import pytest

from partwarp.clouds import load_cloud, save_cloud

POINTS = np.random.default_rng(0).normal(size=(40, 3))


@pytest.mark.parametrize("ext", ["npy", "ply", "pcd"])
@pytest.mark.parametrize("binary", [False, True])
def test_round_trip(tmp_path, ext, binary):
    path = tmp_path / f"cloud.{ext}"
    save_cloud(path, POINTS, binary=binary)
    np.testing.assert_allclose(load_cloud(path), POINTS, atol=1e-6)  # ply stores float32


def test_pcd_with_extra_fields(tmp_path):
    path = tmp_path / "rgb.pcd"
    header = ("VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
              "WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n")
    path.write_text(header + "1 2 3 0\n4 5 6 0\n")
    np.testing.assert_array_equal(load_cloud(path), [[1, 2, 3], [4, 5, 6]])


def test_errors(tmp_path):
    np.save(tmp_path / "flat.npy", np.zeros((5, 2)))
    with pytest.raises(ValueError, match=r"flat.npy must be an \(n, 3\) array, got shape \(5, 2\)"):
        load_cloud(tmp_path / "flat.npy")
    nan = POINTS.copy()
    nan[0, 0] = np.nan
    np.save(tmp_path / "nan.npy", nan)
    with pytest.raises(ValueError, match="NaN"):
        load_cloud(tmp_path / "nan.npy")
    np.save(tmp_path / "empty.npy", np.zeros((0, 3)))
    with pytest.raises(ValueError, match="has 0 points"):
        load_cloud(tmp_path / "empty.npy")
    with pytest.raises(ValueError, match="unknown point-cloud extension '.xyz'"):
        load_cloud(tmp_path / "a.xyz")
    with pytest.raises(ValueError, match="no such file"):
        load_cloud(tmp_path / "missing.ply")
    (tmp_path / "junk.pcd").write_text("garbage\n")
    with pytest.raises(ValueError, match="junk.pcd: cannot read"):
        load_cloud(tmp_path / "junk.pcd")


def test_a_ply_without_y_and_z_is_refused_naming_the_missing_fields(tmp_path):
    path = tmp_path / "x_only.ply"  # once a KeyError 'y'
    path.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n"
                    "1\n2\n3\n")
    with pytest.raises(ValueError, match=r"x_only.ply: .*vertices lack y, z \(they declare x\)"):
        load_cloud(path)


@pytest.mark.parametrize("ext", ["ply", "pcd"])
@pytest.mark.parametrize("binary", [False, True])
def test_a_cloud_with_fewer_points_than_its_header_declares_is_refused(tmp_path, ext, binary):
    path = tmp_path / f"cut.{ext}"  # an ascii file was read as its 50 points, silently
    save_cloud(path, np.random.default_rng(1).normal(size=(217, 3)), binary=binary)
    raw = path.read_bytes()
    start = raw.index(b"\n", raw.index(b"DATA" if ext == "pcd" else b"end_header")) + 1
    body = raw[start:]
    kept = (b"".join(body.splitlines(keepends=True)[:50]) if not binary
            else body[:len(body) * 50 // 217])
    path.write_bytes(raw[:start] + kept)  # 217 points declared, 50 held
    with pytest.raises(ValueError, match="cut.*declares 217 points, the file holds only 50"):
        load_cloud(path)
