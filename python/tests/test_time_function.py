"""racer.TimeFunction: track-file motion models evaluated from Python."""
import numpy as np
import pytest

import racer

EXACT = 1e-12
FD_STEP = 1e-6
FD_TOL = 1e-6  # central difference of a sinusoid of amplitude ~1: h^2 w^3 A / 6 << 1e-6


def test_sinusoid_matches_its_formula():
    centre = np.array([1.0, 2.0, 3.0])
    f = racer.TimeFunction({"type": "sinusoid", "axis": [0, 0, 2], "amplitude": 0.5,
                            "period": 4.0, "phase": 1.0}, centre)
    t = np.linspace(0.0, 8.0, 17)
    expected = centre + np.outer(0.5 * np.sin(2 * np.pi * (t + 1.0) / 4.0), [0, 0, 1])
    np.testing.assert_allclose(f.position(t), expected, atol=EXACT)
    assert f.position(0.5).shape == (3,)
    fd = (f.position(t + FD_STEP) - f.position(t - FD_STEP)) / (2 * FD_STEP)
    np.testing.assert_allclose(f.velocity(t), fd, atol=FD_TOL)
    p, v, a = f.evaluate(t)
    np.testing.assert_allclose(a, -((2 * np.pi / 4.0) ** 2) * (p - centre), atol=1e-9)


def test_static_and_linear():
    static = racer.TimeFunction(None, [1.0, 0.0, 2.0])
    np.testing.assert_allclose(static.position([0.0, 5.0]), [[1, 0, 2], [1, 0, 2]])
    np.testing.assert_allclose(racer.TimeFunction("static", [0, 0, 1]).velocity(3.0), 0.0)
    linear = racer.TimeFunction({"type": "linear", "velocity": [1, -1, 0]}, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(linear.position(2.0), [2.0, -2.0, 1.0], atol=EXACT)


def test_back_and_forth_turns_at_the_amplitude():
    f = racer.TimeFunction({"type": "back_and_forth", "axis": [1, 0, 0], "amplitude": 1.0,
                            "speed": 2.0}, [0.0, 0.0, 0.0])
    # tri period 4 A / v = 2 s: 0 -> +A at 0.5 s -> 0 at 1 s -> -A at 1.5 s.
    np.testing.assert_allclose(f.position([0.5, 1.0, 1.5])[:, 0], [1.0, 0.0, -1.0], atol=EXACT)
    np.testing.assert_allclose(np.linalg.norm(f.velocity(0.25)), 2.0, atol=EXACT)


def test_bad_motion_raises_value_error():
    with pytest.raises(ValueError, match=r"^motion: type: unknown motion type 'spin'"):
        racer.TimeFunction({"type": "spin"}, [0, 0, 0])
    with pytest.raises(ValueError, match=r"^motion: period: must be in "):
        racer.TimeFunction({"type": "sinusoid", "axis": [1, 0, 0], "amplitude": 1,
                            "period": -1}, [0, 0, 0])
