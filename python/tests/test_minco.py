"""racer.minco: the `racer traj` contract with numpy in and out, checked against the CLI, the
boundary conditions and finite differences of the energy."""
import numpy as np
import pytest

import racer

HEAD = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # rows p, v, a
TAIL = np.array([[3.0, 1.0, 0.5], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
WAYPOINTS = np.array([[1.0, 0.0, 0.2], [2.0, 1.0, 0.4]])
DURATIONS = np.array([1.0, 1.5, 2.0])
EXACT = 1e-12       # JSON round trip of doubles
BOUNDARY_TOL = 1e-9  # polynomial values of size ~1 from a banded LU solve
FD_STEP = 1e-6       # central differences: truncation ~h^2 E''' and rounding ~eps E / h
FD_REL_TOL = 1e-5


def _position(coeffs, durations, piece, tau, order=0):
    c = coeffs[piece]  # 3 x 6, ascending powers
    k = np.arange(6)
    if order == 0:
        return c @ tau ** k
    return c[:, 1:] @ (k[1:] * tau ** (k[1:] - 1))


def _yaml_rows(a):
    return "[" + ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in a) + "]"


def test_general_matches_the_cli(run_cli, tmp_path):
    result = racer.minco(HEAD, TAIL, WAYPOINTS, durations=DURATIONS)
    f = tmp_path / "traj.yaml"
    f.write_text(f"head: {_yaml_rows(HEAD)}\ntail: {_yaml_rows(TAIL)}\n"
                 f"waypoints: {_yaml_rows(WAYPOINTS)}\ndurations: {list(DURATIONS)}\n")
    code, cli, err = run_cli("traj", f)
    assert code == 0, err
    assert result["coeffs"].shape == (3, 3, 6)
    np.testing.assert_allclose(result["coeffs"], cli["coeffs"], rtol=EXACT, atol=EXACT)
    np.testing.assert_allclose(result["grad_waypoints"], cli["grad_waypoints"], rtol=EXACT)
    assert result["energy"] == pytest.approx(cli["energy"], rel=EXACT)


def test_boundary_conditions_and_continuity():
    r = racer.minco(HEAD, TAIL, WAYPOINTS, durations=DURATIONS)
    c = r["coeffs"]
    np.testing.assert_allclose(_position(c, DURATIONS, 0, 0.0), HEAD[0], atol=BOUNDARY_TOL)
    np.testing.assert_allclose(_position(c, DURATIONS, 0, 0.0, 1), HEAD[1], atol=BOUNDARY_TOL)
    np.testing.assert_allclose(_position(c, DURATIONS, 2, DURATIONS[2]), TAIL[0],
                               atol=BOUNDARY_TOL)
    for i in range(2):
        end = _position(c, DURATIONS, i, DURATIONS[i])
        np.testing.assert_allclose(end, WAYPOINTS[i], atol=BOUNDARY_TOL)
        np.testing.assert_allclose(_position(c, DURATIONS, i + 1, 0.0), end, atol=BOUNDARY_TOL)


def test_gradients_match_finite_differences():
    r = racer.minco(HEAD, TAIL, WAYPOINTS, durations=DURATIONS)
    for i in range(WAYPOINTS.shape[0]):
        for a in range(3):
            plus, minus = WAYPOINTS.copy(), WAYPOINTS.copy()
            plus[i, a] += FD_STEP
            minus[i, a] -= FD_STEP
            fd = (racer.minco(HEAD, TAIL, plus, durations=DURATIONS)["energy"]
                  - racer.minco(HEAD, TAIL, minus, durations=DURATIONS)["energy"]) / (2 * FD_STEP)
            assert r["grad_waypoints"][i, a] == pytest.approx(fd, rel=FD_REL_TOL, abs=1e-6)
    for i in range(DURATIONS.size):
        plus, minus = DURATIONS.copy(), DURATIONS.copy()
        plus[i] += FD_STEP
        minus[i] -= FD_STEP
        fd = (racer.minco(HEAD, TAIL, WAYPOINTS, durations=plus)["energy"]
              - racer.minco(HEAD, TAIL, WAYPOINTS, durations=minus)["energy"]) / (2 * FD_STEP)
        assert r["grad_durations"][i] == pytest.approx(fd, rel=FD_REL_TOL, abs=1e-6)


def test_uniform_total_time_gradient():
    r = racer.minco(HEAD, TAIL, WAYPOINTS, total_time=4.5, pieces=3)
    np.testing.assert_allclose(r["durations"], 1.5)
    fd = (racer.minco(HEAD, TAIL, WAYPOINTS, total_time=4.5 + FD_STEP, pieces=3)["energy"]
          - racer.minco(HEAD, TAIL, WAYPOINTS, total_time=4.5 - FD_STEP, pieces=3)["energy"]) \
        / (2 * FD_STEP)
    assert r["grad_total_time"] == pytest.approx(fd, rel=FD_REL_TOL)


def test_single_piece_keeps_array_shapes():
    r = racer.minco(HEAD, TAIL, np.zeros((0, 3)), durations=[2.0])
    assert r["coeffs"].shape == (1, 3, 6)
    assert r["grad_waypoints"].shape == (0, 3)


def test_bad_input_messages_match_the_cli(run_cli, tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text(f"head: {_yaml_rows(HEAD)}\ntail: {_yaml_rows(TAIL)}\n"
                 f"waypoints: {_yaml_rows(WAYPOINTS)}\ndurations: [1.0, 1.0]\n")
    code, _, err = run_cli("traj", f)
    assert code == 2
    with pytest.raises(ValueError) as info:
        racer.minco(HEAD, TAIL, WAYPOINTS, durations=[1.0, 1.0])
    # Same message; the dict is named "minco" where the CLI names its file.
    assert "error: " + str(info.value) == err.replace(str(f), "minco")
    with pytest.raises(ValueError, match=r"^minco: durations\[1\]: must be in "):
        racer.minco(HEAD, TAIL, WAYPOINTS, durations=[1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="give either durations or total_time"):
        racer.minco(HEAD, TAIL, WAYPOINTS, durations=DURATIONS, total_time=3.0, pieces=3)
