"""racer.detect: same detections and messages as `racer detect` on the sample dataset."""
import pathlib

import numpy as np
import pytest

import racer
from conftest import read_png16

SAMPLE = "datasets/sample"
CAMERA = f"{SAMPLE}/camera.yaml"
# The CLI scales 16-bit units to float32 metres inside OpenCV, the test in numpy: the two may
# differ by one float ulp (~1e-7 m at 10 m); the refit moves a centre by far less than 1 mm
# for such input differences.
CENTRE_TOL = 1e-3  # m


def _pose_at(repo, stamp):
    for line in (repo / SAMPLE / "groundtruth.txt").read_text().splitlines():
        if line.startswith("#"):
            continue
        t, tx, ty, tz, qx, qy, qz, qw = map(float, line.split())
        if abs(t - stamp) < 1e-6:
            return [tx, ty, tz, qw, qx, qy, qz]  # racer's order: p, then qw qx qy qz
    raise AssertionError(f"no pose at {stamp}")


def _frames(repo):
    for line in (repo / SAMPLE / "depth.txt").read_text().splitlines():
        if not line.startswith("#"):
            stamp, name = line.split()
            yield float(stamp), name


@pytest.fixture(scope="module")
def frame_with_gate(repo):
    """Sample frame 7 (t = 0.934 s: two gates and two obstacles in view) as (png, metres, pose)."""
    stamp, name = list(_frames(repo))[7]
    png = repo / SAMPLE / name
    depth = read_png16(png).astype(np.float32) / np.float32(1000.0)
    return png, depth, _pose_at(repo, stamp)


def _camera_dict():
    return {"width": 640, "height": 480, "fx": 337.2, "fy": 337.2, "cx": 319.5, "cy": 239.5,
            "depth_scale": 1000, "min_range": 0.3, "max_range": 10,
            "T_body_camera": [[0, 0, 1, 0.08], [-1, 0, 0, 0], [0, -1, 0, 0.02], [0, 0, 0, 1]]}


def _assert_same_detections(py, cli):
    assert py["status"] == cli["status"] and py["frame"] == cli["frame"]
    assert len(py["gates"]) == len(cli["gates"])
    assert len(py["obstacles"]) == len(cli["obstacles"])
    for a, b in zip(py["gates"], cli["gates"]):
        assert a["shape"] == b["shape"]
        np.testing.assert_allclose(a["center"], b["center"], atol=CENTRE_TOL)
        assert a["radius"] == pytest.approx(b["radius"], abs=CENTRE_TOL)


def test_world_frame_detections_match_the_cli(frame_with_gate, run_cli):
    png, depth, pose = frame_with_gate
    code, cli, err = run_cli("detect", png, "--camera", CAMERA, "--pose", *pose)
    assert code == 0, err
    assert len(cli["gates"]) >= 1 and len(cli["obstacles"]) >= 1, "frame 7 shows both"
    py = racer.detect(depth, CAMERA, pose=np.array(pose))
    _assert_same_detections(py, cli)
    assert py["frame"] == "world"


def test_camera_dict_equals_camera_file(frame_with_gate, repo, monkeypatch):
    monkeypatch.chdir(repo)
    _, depth, _ = frame_with_gate
    from_file = racer.detect(depth, CAMERA)
    from_dict = racer.detect(depth, _camera_dict())
    assert from_file["frame"] == "camera"
    _assert_same_detections(from_dict, from_file)


def test_float64_depth_is_accepted(frame_with_gate, repo, monkeypatch):
    monkeypatch.chdir(repo)
    _, depth, _ = frame_with_gate
    _assert_same_detections(racer.detect(depth.astype(np.float64), CAMERA),
                            racer.detect(depth, CAMERA))


def test_bad_input_raises_value_error(frame_with_gate, repo, monkeypatch, run_cli):
    monkeypatch.chdir(repo)
    _, depth, pose = frame_with_gate
    with pytest.raises(ValueError, match=r"^depth: array is 480 x 320 \(H x W\) but "):
        racer.detect(depth[:, :320], CAMERA)
    with pytest.raises(ValueError, match="expected an H x W array of metres, got 3 dimensions"):
        racer.detect(depth[:, :, None], CAMERA)
    with pytest.raises(ValueError, match=r"^pose: expected 7 numbers px py pz qw qx qy qz, got 6$"):
        racer.detect(depth, CAMERA, pose=pose[:6])
    camera = _camera_dict()
    del camera["fx"]
    with pytest.raises(ValueError, match=r"^camera: fx: missing$"):
        racer.detect(depth, camera)
    # A missing camera file: the same one-line message as the CLI.
    code, _, err = run_cli("detect", f"{SAMPLE}/depth/0.000000.png", "--camera", "nope.yaml")
    assert code == 2
    with pytest.raises(ValueError) as info:
        racer.detect(depth, "nope.yaml")
    assert "error: " + str(info.value) == err  # the CLI prefixes "error: "
