"""racer.write_run_plot / racer.write_run_viewer from Python data."""
import json
import re
import struct

import numpy as np
import pytest

import racer

FIGURE_WIDTH = 1200  # px, racer::viz::figure run figure


def _run():
    t = np.linspace(0.0, 4.0, 41)
    p = np.stack([3.0 * t, np.zeros_like(t), np.full_like(t, 1.5)], axis=1)
    return t, p


def test_run_plot_png(tmp_path):
    t, p = _run()
    path = tmp_path / "plot.png"
    racer.write_run_plot({"title": "py", "flown_position": p, "flown_speed": np.full(t.size, 3.0),
                          "true_gates": [{"id": "g0", "center": [6, 0, 1.5], "extent": 1.0}],
                          "time": t, "speed": np.full(t.size, 3.0), "speed_limit": 5.0},
                         str(path))
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert width == FIGURE_WIDTH and height > 700  # top view plus one time panel


def test_run_plot_rejects_bad_shapes(tmp_path):
    with pytest.raises(ValueError, match="flown_position: expected an N x 3 array"):
        racer.write_run_plot({"flown_position": np.zeros((4, 2))}, str(tmp_path / "x.png"))


def test_run_viewer_page(tmp_path):
    t, p = _run()
    path = tmp_path / "view.html"
    data = {"title": "py run", "time": t, "position": p,
            "gates": [{"id": "g0", "center": {"t": [0.0], "p": [[6, 0, 1.5]]}}],
            "obstacles": [{"id": "o0", "semi_axes": [1, 1, 1],
                           "center": {"t": [0.0, 4.0], "p": [[8, 4, 1.5], [8, 0, 1.5]]}}],
            "plans": [{"t": 0.0, "points": p[::4]}],
            "detections": [{"t": 1.0, "center": [6, 0, 1.5], "radius": 1.0}]}
    if not racer.viewer_has_three:
        with pytest.raises(ValueError, match="three.js was not bundled"):
            racer.write_run_viewer(data, str(path))
        pytest.skip("three.js not bundled into this build")
    racer.write_run_viewer(data, str(path))
    html = path.read_text()
    run = json.loads(re.search(r'<script id="run-data" type="application/json">(.*?)</script>',
                               html, re.S).group(1))
    assert run["title"] == "py run"
    np.testing.assert_allclose(run["position"], p)
    assert run["obstacles"][0]["center"]["t"] == [0.0, 4.0]
    assert "REVISION" in html and "http://" not in html.split("run-data")[1]


def test_run_viewer_refuses_inconsistent_data(tmp_path):
    t, p = _run()
    with pytest.raises(ValueError, match="run viewer: flown path: times and positions differ"):
        racer.write_run_viewer({"time": t, "position": p[:-1]}, str(tmp_path / "v.html"))
