"""Draws docs/through.png, the figure of a path through waypoints in docs/planning.md.

Left: the sky chart (azimuth = pan, radius = 90 - elevation) of one set of waypoints passing near
the zenith, joined three ways: pantilt's spline (the boresight's natural cubic spline, projected on
the sphere), scipy's RotationSpline of the head's frames (the same knots), and a natural cubic
spline of pan and tilt separately (what a joint-space trajectory controller does). Right: the
boresight's angular speed over time of pantilt's plan (arc-length timed, slowed where a joint limit
binds) and of RotationSpline sampled uniformly in its parameter over the same duration.
Run: .venv/bin/python docs/through_figure.py (needs pantilt[plot,test]).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy.interpolate import CubicSpline
from scipy.spatial.transform import Rotation, RotationSpline

from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.geometry import quaternion as quat
from pantilt.controller.geometry.boresight import arc_deg, boresight
from pantilt.controller.motion.spline import BoresightSpline
from pantilt.controller.motion.targets import JointTarget
from pantilt.controller.motion.through import plan_through
from pantilt.controller.sequence.timeline import boresight_speed_dps
from pantilt.controller.settings.model import DEFAULT_HEAD

OUT = Path(__file__).resolve().parent / "through.png"
START = (-150.0, 20.0)
WAYPOINTS = [(-90.0, 60.0), (10.0, 72.0), (100.0, 62.0), (150.0, 30.0), (110.0, 5.0)]
RATE_HZ = 100.0


def main() -> None:
    pan = np.array([START[0]] + [p for p, _ in WAYPOINTS])
    tilt = np.array([START[1]] + [t for _, t in WAYPOINTS])
    d = boresight(pan, tilt)
    knots = np.concatenate([[0.0], np.cumsum(np.radians(arc_deg(d[:-1], d[1:])))])
    u = np.linspace(0.0, knots[-1], 2000)

    ours, _, _ = BoresightSpline(d).direction(u)
    frames = [kin.forward(*START)]
    for k in range(1, len(d)):
        frames.append(quat.multiply(quat.shortest_arc(d[k - 1], d[k]), frames[-1]))
    rotation_spline = RotationSpline(knots, Rotation.from_quat(np.array(frames)[:, [1, 2, 3, 0]]))
    theirs = rotation_spline(u).apply([1.0, 0.0, 0.0])
    joint_pan = CubicSpline(knots, pan, bc_type="natural")(u)
    joint_tilt = CubicSpline(knots, tilt, bc_type="natural")(u)

    plan = plan_through(DEFAULT_HEAD, *START, [JointTarget(p, t) for p, t in WAYPOINTS], speed_dps=45.0,
                        accel_dps2=180.0, rate_hz=RATE_HZ)

    fig = Figure(figsize=(13, 5.2), dpi=100)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1, 2, width_ratios=(1, 1.1), left=0.02, right=0.98, bottom=0.12, top=0.9, wspace=0.6)
    sky = fig.add_subplot(grid[0, 0], projection="polar")
    sky.set_theta_zero_location("N")
    for label, curve, style in (("pantilt: boresight spline (C2, projected)", ours, "-"),
                                ("scipy RotationSpline of the head frames", theirs, "--")):
        c_pan, c_tilt = kin.track(curve, START[0])
        sky.plot(np.radians(c_pan), 90.0 - c_tilt, style, label=label)
    sky.plot(np.radians(joint_pan), 90.0 - joint_tilt, ":", label="pan and tilt splined separately")
    sky.plot(np.radians(pan), 90.0 - tilt, "D", markerfacecolor="none", color="tab:red", label="waypoints")
    sky.set_rlim(0.0, 90.0)
    sky.set_rticks([0, 30, 60, 90])
    sky.set_yticklabels(["90°", "60°", "30°", "0°"], fontsize=7)
    sky.set_title("sky chart (zenith at the centre)", fontsize="medium")
    sky.legend(loc="upper left", fontsize="small", bbox_to_anchor=(0.95, 1.05))

    speed = fig.add_subplot(grid[0, 1])
    speed.plot(plan.t_s, boresight_speed_dps(plan.t_s, plan.pan_deg, plan.tilt_deg), label="pantilt plan")
    uniform = rotation_spline(np.linspace(0.0, knots[-1], plan.n_samples)).apply([1.0, 0.0, 0.0])
    u_pan, u_tilt = kin.track(uniform, START[0])
    speed.plot(plan.t_s, boresight_speed_dps(plan.t_s, u_pan, u_tilt), "--",
               label="RotationSpline, uniform in its parameter")
    slowed = plan.t_s[plan.slowed]
    if slowed.size:
        speed.axvspan(slowed[0], slowed[-1], color="grey", alpha=0.15, label="slowed (joint limits)")
    for w in plan.waypoints[:-1]:
        speed.axvline(w.t_s, color="tab:red", linewidth=0.6, alpha=0.6)
    speed.set_xlabel("time (s); red lines: waypoint passes")
    speed.set_ylabel("boresight angular speed (deg/s)")
    speed.set_title("45 deg/s, 180 deg/s², default joint limits", fontsize="medium")
    speed.grid(True, alpha=0.3)
    speed.legend(loc="lower center", fontsize="small")
    fig.savefig(OUT, format="png")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
