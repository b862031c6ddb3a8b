#!/usr/bin/env python3
"""The Split-S global plan drawn with racer's run figure and run viewer, from Python.

    PYTHONPATH=build/python python3 python/examples/split_s_figures.py OUT_DIR

Writes OUT_DIR/split_s_plot.png and OUT_DIR/split_s_view.html. This is the *plan* (no flight):
the "flown" path is the planned trajectory sampled every 10 ms, thrust is m |a + g e_z| (the
benchmark quadrotor has no drag) and the body rate is the tilt rate |d z_body / dt|.
"""
import math
import pathlib
import sys

import numpy as np
import yaml

import racer

REPO = pathlib.Path(__file__).resolve().parents[2]
PROBLEM = REPO / "config/problems/split_s_global.yaml"
TRACK = REPO / "config/tracks/split_s.yaml"
QUAD = REPO / "config/quadrotors/split_s_quadrotor.yaml"


def main(out_dir):
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan = racer.plan(str(PROBLEM))
    track = yaml.safe_load(TRACK.read_text())
    quad = yaml.safe_load(QUAD.read_text())
    s = plan["samples"]
    t, p, v, a = s["t"], s["position"], s["velocity"], s["acceleration"]
    speed = np.linalg.norm(v, axis=1)
    thrust_vector = quad["mass"] * (a + np.array([0.0, 0.0, quad["gravity"]]))
    thrust = np.linalg.norm(thrust_vector, axis=1)
    z_body = thrust_vector / thrust[:, None]
    tilt_rate = np.linalg.norm(np.gradient(z_body, t, axis=0), axis=1)
    gates = {g["id"]: g for g in track["gates"]}
    marks = [{"id": g["id"], "center": g["center"], "yaw_deg": g["yaw_deg"],
              "extent": max(g["size"]) / 2} for g in track["gates"]]
    racer.write_run_plot({
        "title": f"Split-S global plan, {plan['total_time']:.2f} s (planned, not flown)",
        "flown_position": p, "flown_speed": speed,
        "true_gates": marks,
        "time": t, "speed": speed, "thrust": thrust, "body_rate": tilt_rate,
        "thrust_max": quad["thrust_max"], "thrust_min": quad["thrust_min"],
        "body_rate_max": quad["body_rate_max"],
        "gate_crossing_times": plan["gate_times"],
    }, str(out / "split_s_plot.png"))

    # The viewer: the plan as the flight, and as "plans in flight" every second (the remaining
    # part of the global plan), gates static.
    plans = []
    for k in range(0, int(math.floor(t[-1])) + 1):
        rest = p[t >= k][::5]
        plans.append({"t": float(k), "points": rest})
    view_gates = [{"id": g["id"], "shape": g["shape"], "size": g["size"],
                   "thickness": g["thickness"], "yaw_deg": g["yaw_deg"],
                   "center": {"t": [0.0], "p": [g["center"]]}} for g in gates.values()]
    racer.write_run_viewer({
        "title": "Split-S global plan (planned, not flown)",
        "time": t, "position": p, "speed": speed, "gates": view_gates, "plans": plans,
    }, str(out / "split_s_view.html"))
    print(out / "split_s_plot.png")
    print(out / "split_s_view.html")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/figures")
