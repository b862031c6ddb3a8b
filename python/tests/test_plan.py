"""racer.plan: same result and same messages as `racer plan`, plus numpy samples."""
import os
import subprocess
import sys

import numpy as np
import pytest

import racer

SPLIT_S = "config/problems/split_s_global.yaml"
# JSON numbers round-trip doubles exactly (17 significant digits); a deterministic planner on
# the same input must then agree to the last bit, up to the printing of the CLI's JSON.
EXACT = 1e-12
# Polynomial evaluation in numpy vs the C++ Horner scheme: a few ulps of values up to ~1e2.
EVAL_TOL = 1e-9


@pytest.fixture(scope="module")
def split_s_plan():
    return racer.plan(os.path.join(os.path.dirname(__file__), "..", "..", SPLIT_S))


def test_issue_one_liner_prints_the_cli_lap(run_cli, repo):
    code, cli, _ = run_cli("plan", SPLIT_S)
    assert code == 0 and cli["status"] == "ok"
    env = dict(os.environ)
    proc = subprocess.run(
        [sys.executable, "-c",
         f"import racer; print(racer.plan('{SPLIT_S}')['total_time'])"],
        cwd=repo, env=env, capture_output=True, text=True, timeout=120, check=True)
    assert float(proc.stdout) == pytest.approx(cli["total_time"], rel=EXACT)


def test_same_fields_as_cli(split_s_plan, run_cli):
    _, cli, _ = run_cli("plan", SPLIT_S)
    py = split_s_plan
    assert set(cli) | {"samples"} == set(py)
    for key in ("status", "message", "iterations"):
        assert py[key] == cli[key]
    for key in ("total_time", "max_thrust", "max_body_rate", "max_speed"):
        assert py[key] == pytest.approx(cli[key], rel=EXACT)
    np.testing.assert_allclose(py["gate_times"], cli["gate_times"], rtol=EXACT)
    assert len(py["trajectory"]["pieces"]) == len(cli["trajectory"]["pieces"])


def _evaluate(trajectory, t, order):
    """Derivative `order` of the JSON trajectory (ascending powers, local time) at time t."""
    tau = t - trajectory["start_time"]
    for piece in trajectory["pieces"]:
        if tau <= piece["duration"] or piece is trajectory["pieces"][-1]:
            break
        tau -= piece["duration"]
    coeffs = np.asarray(piece["coeffs"])  # 3 x 6
    value = np.zeros(3)
    for k in range(order, coeffs.shape[1]):
        factor = np.prod(np.arange(k - order + 1, k + 1)) if order else 1.0
        value += factor * coeffs[:, k] * tau ** (k - order)
    return value


def test_samples_follow_the_trajectory(split_s_plan):
    s = split_s_plan["samples"]
    t = s["t"]
    assert isinstance(t, np.ndarray) and t.ndim == 1
    assert s["position"].shape == (t.size, 3) == s["velocity"].shape == s["acceleration"].shape
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(split_s_plan["total_time"], rel=EXACT)
    np.testing.assert_allclose(np.diff(t[:-1]), 0.01, atol=1e-12)
    for i in range(0, t.size, 97):
        for order, key in enumerate(("position", "velocity", "acceleration")):
            np.testing.assert_allclose(s[key][i], _evaluate(split_s_plan["trajectory"], t[i], order),
                                       atol=EVAL_TOL * 100)
    # From rest: zero initial velocity. The summary's maximum speed comes from its own dense
    # samples (50 per ~0.3 s piece); at <= 35 m/s^2 the speed moves < 0.2 m/s (1 % of ~23 m/s)
    # between those and these 10 ms samples.
    np.testing.assert_allclose(s["velocity"][0], 0.0, atol=1e-9)
    speeds = np.linalg.norm(s["velocity"], axis=1)
    assert speeds.max() == pytest.approx(split_s_plan["max_speed"], rel=0.01)


def test_dict_problem_equals_file_problem(split_s_plan, repo, monkeypatch):
    monkeypatch.chdir(repo)  # relative paths of a dict resolve against the working directory
    problem = {
        "track": "config/tracks/split_s.yaml",
        "quadrotor": "config/quadrotors/split_s_quadrotor.yaml",
        "planner": {"horizon": "all", "floor_height": 0.3, "floor_weight": 1.0e8,
                    "time_weight": 1.0e7, "limit_margin": 0.975},
        "start": {"time": 0.0, "next_gate": 0},
    }
    result = racer.plan(problem, sample_dt=0.05)
    assert result["total_time"] == pytest.approx(split_s_plan["total_time"], rel=EXACT)
    assert result["samples"]["t"][1] == pytest.approx(0.05)


def test_bad_input_raises_value_error_with_the_cli_message(run_cli, tmp_path):
    problem = tmp_path / "bad_problem.yaml"
    problem.write_text(
        f"track: {os.path.abspath('config/tracks/split_s.yaml')}\n"
        f"quadrotor: {os.path.abspath('config/quadrotors/split_s_quadrotor.yaml')}\n"
        "start:\n  next_gate: 99\n")
    code, _, err = run_cli("plan", problem)
    assert code == 2
    with pytest.raises(ValueError) as info:
        racer.plan(str(problem))
    assert "error: " + str(info.value) == err  # the CLI prefixes "error: "
    assert "start.next_gate" in err and "\n" not in err


def test_dict_errors_name_the_dict_and_field():
    with pytest.raises(ValueError, match=r"^problem: track: missing$"):
        racer.plan({"quadrotor": "x.yaml"})
    with pytest.raises(ValueError, match="sample_dt"):
        racer.plan({"track": "x"}, sample_dt=0.0)
    with pytest.raises(ValueError, match="expected a file path or a dict"):
        racer.plan(42)
