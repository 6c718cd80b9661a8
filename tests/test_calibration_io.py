"""Tests for ambicap.cameras.calibration_io (Pose2Sim/anipose TOML, Qualisys QCA, EasyMocap yml)."""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from ambicap.cameras import (
    CalibrationError,
    Camera,
    CameraRig,
    load_calibration,
    read_easymocap,
    save_calibration,
    write_easymocap,
)

DATA = Path(__file__).parent / "data" / "calibration"
TOML = DATA / "Calib.toml"
QCA = DATA / "Calib.qca.txt"


def capture_volume_grid(step: float = 0.25) -> np.ndarray:
    """Grid within 1.5 m of the world origin horizontally, z in 0..2 m."""
    xs = np.arange(-1.5, 1.5 + 1e-9, step)
    zs = np.arange(0.0, 2.0 + 1e-9, step)
    g = np.stack(np.meshgrid(xs, xs, zs, indexing="ij"), -1).reshape(-1, 3)
    return g[np.hypot(g[:, 0], g[:, 1]) <= 1.5]


def assert_rigs_equal(a: CameraRig, b: CameraRig, rtol=0.0, atol=1e-14):
    assert a.names == b.names
    for ca, cb in zip(a, b):
        assert ca.size == cb.size
        np.testing.assert_allclose(ca.K, cb.K, rtol=rtol, atol=atol)
        np.testing.assert_allclose(ca.dist, cb.dist, rtol=rtol, atol=atol)
        np.testing.assert_allclose(ca.R, cb.R, rtol=rtol, atol=atol)
        np.testing.assert_allclose(ca.t, cb.t, rtol=rtol, atol=atol)


def test_repo_copies_present():
    assert TOML.is_file() and QCA.is_file()
    assert (DATA / "LICENSE.pose2sim").is_file() and (DATA / "SOURCE.md").is_file()


def test_read_pose2sim_toml():
    rig = load_calibration(TOML)
    assert rig.names == ["cam_01", "cam_02", "cam_03", "cam_04"]
    cam = rig["cam_01"]
    assert cam.size == (1088, 1920)
    assert cam.K[0, 0] == 1681.244873046875 and cam.K[1, 2] == 948.137390140625
    np.testing.assert_array_equal(cam.dist, [-0.000721609375, 0.002187234375, 9.5e-06, 1.078125e-05, 0.0])
    np.testing.assert_array_equal(cam.t, [0.3211048899999996, 0.9563320600000009, 2.8907130499999996])
    np.testing.assert_allclose(cam.rvec, [1.6882754799999993, 1.0483220499999997, -0.41955852000000016], atol=1e-14)
    # every camera sits 2-5 m from the origin, above the floor, looking towards it
    for c in rig:
        assert 2.0 < np.linalg.norm(c.center) < 5.0 and c.center[2] > 1.0
        assert c.world_to_camera(np.array([0.0, 0.0, 1.0]))[2] > 0


def test_qca_names_and_geometry():
    rig = load_calibration(QCA)
    assert rig.names == ["cam_01", "cam_02", "cam_03", "cam_04"]
    assert all(c.size == (1088, 1920) for c in rig)
    # cam01's position is (1460.23, -1909.16, 1896.51) mm in the file
    np.testing.assert_allclose(
        rig["cam_01"].center, [1.4602323709212087, -1.9091590482454608, 1.8965058524092062], atol=1e-12
    )


def test_qca_matches_toml_projections():
    a, b = load_calibration(TOML), load_calibration(QCA)
    X = capture_volume_grid()
    seen = a.visible(X).all(axis=0) & b.visible(X).all(axis=0)
    assert seen.sum() > 100  # enough of the volume is seen by all four cameras
    pa, da = a.project(X[seen])
    pb, db = b.project(X[seen])
    assert np.all(da > 0) and np.all(db > 0)
    assert np.max(np.linalg.norm(pa - pb, axis=-1)) < 0.1


def test_toml_roundtrip(tmp_path):
    rig = load_calibration(TOML)
    out = tmp_path / "out.toml"
    save_calibration(rig, out)
    back = load_calibration(out)
    assert back.names == rig.names
    for ca, cb in zip(rig, back):
        assert ca.size == cb.size
        np.testing.assert_array_equal(ca.K, cb.K)
        np.testing.assert_array_equal(ca.dist, cb.dist)
        np.testing.assert_array_equal(ca.t, cb.t)
        np.testing.assert_allclose(ca.R, cb.R, atol=1e-15)
    # layout is Pose2Sim's: 4 distortions, sizes as [w, h], a metadata table
    doc = tomllib.loads(out.read_text())
    assert "metadata" in doc and len(doc["cam_01"]["distortions"]) == 4
    assert doc["cam_01"]["size"] == [1088.0, 1920.0] and doc["cam_01"]["fisheye"] is False
    # a second round trip is bit-exact
    out2 = tmp_path / "out2.toml"
    save_calibration(back, out2)
    assert_rigs_equal(load_calibration(out2), back, atol=1e-15)


def test_toml_roundtrip_k3_and_random_cameras(tmp_path):
    rng = np.random.default_rng(0)
    cams = [
        Camera.look_at(
            f"c{i}", rng.uniform(-4, 4, 3) + [0, 0, 6], [0, 0, 1], fov=1.0, size=(640, 480), dist=rng.normal(0, 0.05, 5)
        )
        for i in range(3)
    ]
    rig = CameraRig(cams)
    save_calibration(rig, tmp_path / "c.toml")
    back = load_calibration(tmp_path / "c.toml")
    assert_rigs_equal(rig, back, atol=1e-13)
    assert np.all(back[0].dist == rig[0].dist)


def anipose_doc() -> dict:
    rig = load_calibration(TOML)
    doc = {}
    for i, c in enumerate(rig):
        doc[f"cam_{i}"] = {
            "name": f"{chr(ord('A') + i)}",
            "size": [int(c.size[0]), int(c.size[1])],
            "matrix": c.K.tolist(),
            "distortions": [*c.dist[:4].tolist(), 0.0],
            "rotation": c.rvec.tolist(),
            "translation": (c.t * 1000.0).tolist(),  # board units: mm
        }
    doc["metadata"] = {"adjusted": True, "error": 0.42}
    return doc


def test_read_anipose_toml(tmp_path):
    p = tmp_path / "calibration.toml"
    p.write_text(tomli_w.dumps(anipose_doc()))
    rig = load_calibration(p, units="mm")
    ref = load_calibration(TOML)
    assert rig.names == ["A", "B", "C", "D"]
    for c, r in zip(rig, ref):
        np.testing.assert_allclose(c.t, r.t, atol=1e-12)
        np.testing.assert_allclose(c.R, r.R, atol=1e-12)
        assert c.size == r.size
    # default units are metres: the same file then spans kilometres, which names the units
    with pytest.raises(CalibrationError, match="units"):
        load_calibration(p)
    # a numeric factor works too
    np.testing.assert_allclose(load_calibration(p, units=0.001)[2].t, ref[2].t, atol=1e-12)
    with pytest.raises(ValueError, match="units"):
        load_calibration(p, units="furlong")


def test_easymocap_roundtrip(tmp_path):
    rig = load_calibration(TOML)
    intri, extri = write_easymocap(rig, tmp_path / "em")
    assert intri.name == "intri.yml" and extri.name == "extri.yml"
    for src in (tmp_path / "em", intri, extri):
        back = load_calibration(src)
        assert_rigs_equal(rig, back, atol=1e-12)
    X = capture_volume_grid(0.5)
    np.testing.assert_allclose(back.project(X)[0], rig.project(X)[0], atol=1e-6)
    # save_calibration dispatches a folder to the yml writer
    save_calibration(rig, tmp_path / "em2")
    assert_rigs_equal(rig, read_easymocap(tmp_path / "em2"), atol=1e-12)


def test_easymocap_rodrigues_only_and_no_size(tmp_path):
    """Files written by EasyMocap itself: only R_<name> (Rodrigues) and no image size."""
    rig = load_calibration(TOML).select(["cam_02", "cam_03"])
    intri = tmp_path / "intri.yml"
    extri = tmp_path / "extri.yml"
    lines_i = ["%YAML:1.0", "---", "names:", *[f'  - "{c.name}"' for c in rig]]
    lines_e = ["%YAML:1.0", "---", "names:", *[f'  - "{c.name}"' for c in rig]]

    def mat(key, m):
        m = np.atleast_2d(m)
        data = ", ".join(repr(float(v)) for v in m.ravel())
        return [
            f"{key}: !!opencv-matrix",
            f"  rows: {m.shape[0]}",
            f"  cols: {m.shape[1]}",
            "  dt: d",
            f"  data: [{data}]",
        ]

    for c in rig:
        lines_i += mat(f"K_{c.name}", c.K) + mat(f"dist_{c.name}", c.dist[None])
        lines_e += mat(f"R_{c.name}", c.rvec[:, None]) + mat(f"T_{c.name}", c.t[:, None])
    intri.write_text("\n".join(lines_i) + "\n")
    extri.write_text("\n".join(lines_e) + "\n")
    with pytest.warns(UserWarning, match="image size estimated"):
        back = load_calibration(tmp_path)
    assert back.names == ["cam_02", "cam_03"]
    for c, b in zip(rig, back):
        np.testing.assert_allclose(b.R, c.R, atol=1e-12)
        np.testing.assert_allclose(b.t, c.t, atol=1e-15)
        # estimated from the principal point: twice (cx, cy) plus one pixel
        assert b.size == (round(2 * c.K[0, 2] + 1), round(2 * c.K[1, 2] + 1))


# --------------------------------------------------------------------- errors
def test_missing_file(tmp_path):
    p = tmp_path / "nope.toml"
    with pytest.raises(CalibrationError, match=r"calibration file not found: .*nope\.toml"):
        load_calibration(p)
    assert issubclass(CalibrationError, ValueError)
    with pytest.raises(CalibrationError, match="calibration file not found: .*extri.yml"):
        shutil.copy(TOML, tmp_path / "intri.yml")
        load_calibration(tmp_path / "intri.yml")


def _write_toml_variant(tmp_path, mutate) -> Path:
    doc = tomllib.loads(TOML.read_text())
    mutate(doc)
    p = tmp_path / "bad.toml"
    p.write_text(tomli_w.dumps(doc))
    return p


def test_missing_field(tmp_path):
    p = _write_toml_variant(tmp_path, lambda d: d["cam_03"].pop("matrix"))
    with pytest.raises(CalibrationError) as exc:
        load_calibration(p)
    msg = str(exc.value)
    assert "bad.toml" in msg and "cam_03" in msg and "'matrix'" in msg and "missing" in msg
    assert "\n" not in msg


def test_malformed_matrix(tmp_path):
    p = _write_toml_variant(tmp_path, lambda d: d["cam_02"].__setitem__("matrix", [[1.0, 0.0], [0.0, 1.0]]))
    with pytest.raises(CalibrationError, match=r"bad\.toml: camera 'cam_02': field 'matrix' must be 3x3"):
        load_calibration(p)
    p = _write_toml_variant(tmp_path, lambda d: d["cam_01"].__setitem__("distortions", [0.1, 0.2, 0.3]))
    with pytest.raises(CalibrationError, match=r"cam_01.*'distortions'"):
        load_calibration(p)
    p = _write_toml_variant(tmp_path, lambda d: d["cam_04"].__setitem__("translation", ["a", "b", "c"]))
    with pytest.raises(CalibrationError, match=r"cam_04.*'translation'.*not numeric"):
        load_calibration(p)
    p = _write_toml_variant(tmp_path, lambda d: d["cam_04"].__setitem__("fisheye", True))
    with pytest.raises(CalibrationError, match=r"cam_04.*fisheye"):
        load_calibration(p)


def test_zero_cameras_and_unknown_format(tmp_path):
    p = tmp_path / "empty.toml"
    p.write_text("[metadata]\nadjusted = false\n")
    with pytest.raises(CalibrationError, match=r"empty\.toml: no camera"):
        load_calibration(p)
    q = tmp_path / "calib.bin"
    q.write_bytes(b"\x00\x01garbage")
    with pytest.raises(CalibrationError, match=r"calib\.bin: unknown calibration format"):
        load_calibration(q)
    r = tmp_path / "broken.toml"
    r.write_text("[cam_01\nname = ")
    with pytest.raises(CalibrationError, match=r"broken\.toml: invalid TOML"):
        load_calibration(r)
    x = tmp_path / "none.qca.txt"
    x.write_text("<calibration><cameras></cameras></calibration>")
    with pytest.raises(CalibrationError, match=r"none\.qca\.txt: no camera"):
        load_calibration(x)


def test_qca_missing_and_malformed_field(tmp_path):
    text = QCA.read_text()
    p = tmp_path / "bad.qca.txt"
    p.write_text(text.replace('focalLengthU="107118.695313" ', "", 1))
    with pytest.raises(
        CalibrationError, match=r"bad\.qca\.txt: camera 'cam_02': missing field 'intrinsic\.focalLengthU'"
    ):
        load_calibration(p)
    p.write_text(text.replace('x="2582.0136248568124"', 'x="abc"', 1))
    with pytest.raises(CalibrationError, match=r"camera 'cam_02': field 'transform\.x' is not numeric"):
        load_calibration(p)
    p.write_text(text.replace("<camera ", "<camer ", 1).replace("</camera>", "</camer>", 1) + "<")
    with pytest.raises(CalibrationError, match=r"bad\.qca\.txt: invalid XML"):
        load_calibration(p)


def test_easymocap_missing_field(tmp_path):
    rig = load_calibration(TOML)
    intri, extri = write_easymocap(rig, tmp_path)
    text = extri.read_text()
    # drop both rotation forms of cam_02 (a block runs until the next top-level key)
    out, skipping = [], False
    for line in text.splitlines():
        if not line.startswith((" ", "\t")):
            skipping = line.startswith(("R_cam_02:", "Rot_cam_02:"))
        if not skipping:
            out.append(line)
    assert len(out) < len(text.splitlines())
    extri.write_text("\n".join(out) + "\n")
    with pytest.raises(CalibrationError, match=r"extri\.yml: camera 'cam_02': missing field 'R_cam_02'"):
        load_calibration(tmp_path)


def test_easymocap_unparsable(tmp_path):
    for n in ("intri.yml", "extri.yml"):
        (tmp_path / n).write_text("names: [a\n K_: {")
    with pytest.raises(CalibrationError) as exc:
        load_calibration(tmp_path / "intri.yml")
    assert "intri.yml" in str(exc.value) and "\n" not in str(exc.value)
