"""A Franka Panda on a holonomic base: the workspace controller on a robot of example-robot-data.

Not a figure of the paper: its method (Sections 4-6) on another arm. The Panda of the PyPI package
example-robot-data, its fingers locked, on the paper's kind of base (``base="planar"``: base x,
base y, base yaw under the arm, Section 5), tracks a De Casteljau cubic (Section 3.2) with the
workspace controller of Prop. 3 and the dynamically consistent pull-back, from an initial error,
in the code-generated simulator (Section 6.3). docs/tutorials/mobile-base.md is the same run,
step by step. Needs example-robot-data (``pip install example-robot-data``); ``symse3
reproduce`` skips this step without it.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from symse3 import casteljau, se3, sim, so3
from symse3.figures._style import save
from symse3.report import Claim
from symse3.robot import Robot, example_robots

NEEDS = example_robots.DISTRIBUTION

CAPTION = """
The Franka Panda of example-robot-data (panda.urdf, tip panda_hand_tcp; fingers locked at 2 cm)
on a holonomic planar base (base="planar"; the base body is the Panda's root link plus an
assumed 40 kg platform), 10 joints. Reference: a De Casteljau cubic (double-geodesic, T = 6 s)
from rest to rest, 1 m along x, 0.5 m along y, 0.2 m down, 90 deg about the vertical, then held
for 2 s. Controller: Prop. 3 (f_FF + f_PD, K1 = K2 = 16 I, KD = 8 I), dynamic pull-back with
W = diag M(q), default null-space posture gains; the end effector starts 22 deg and 17 cm off
the reference (arm joints offset). 1 kHz, zero-order hold, generated C. (a) Top view: reference
and true end-effector paths, and the base path with its heading (grey: base to end effector).
(b) Side view (x, z) of the end-effector paths. (c) Rotation angle and translation of the error
gamma_r^-1 gamma (eq. 15), log scale: below 1% of its initial value within 2 s, then below a
tenth of a millimetre while the robot moves (the base travels about a metre).
"""

FIGURES = {
    "fig_panda_mobile_base.png": (
        "The Franka Panda on a holonomic base under the workspace controller (Prop. 3) from an "
        "initial error of 22 deg and 17 cm. Look for: (a) the base carrying the arm about a metre "
        "while the end effector follows the reference; (b) the end-effector paths seen from the "
        "side; (c) the error falling below 1 % of its initial value within 2 s (log scale). The "
        "run in 3D, to turn, zoom and scrub through: fig_panda_mobile_base_replay.html."),
}


STEM = "fig_panda_mobile_base"
NUMBERS = {
    "initial_error_deg": ("initial rotation error", "deg"),
    "initial_error_mm": ("initial translation error", "mm"),
    "final_error_deg": ("final rotation error", "deg"),
    "final_error_mm": ("final translation error", "mm"),
    "max_error_after_3s_deg": ("largest rotation error after 3 s", "deg"),
    "max_error_after_3s_mm": ("largest translation error after 3 s", "mm"),
    "time_to_1_percent_s": ("time until the error stays below 1 % of its initial value", "s"),
    "base_travel_m": ("base travel", "m"),
    "base_turn_deg": ("base turn", "deg"),
    "peak_torque_Nm": ("peak commanded torque", "N m"),
    "real_time_factor": ("simulated seconds per wall-clock second", ""),
}
CLAIMS = [
    Claim("the workspace controller on another arm recovers from an initial error",
          "Prop. 3 (exponential convergence for any robot whose pull-back realises the wrench); "
          "not a figure of the paper", key=f"{STEM}_max_error_after_3s_mm", at_most=1.0,
          quick=False),
    Claim("the holonomic base carries the arm", "Section 5 (a redundant chain: base and arm "
          "share the motion)", key=f"{STEM}_base_travel_m", at_least=0.5, quick=False),
]
URDF = "panda_description/urdf/panda.urdf"
TIP = "panda_hand_tcp"
#: ASSUMED platform under the arm (none in the URDF): 40 kg, COM 15 cm below the arm's base,
#: inertia of a 0.6 x 0.6 x 0.3 m box.
PLATFORM = (40.0, [0.0, 0.0, -0.15], np.diag([1.5, 1.5, 2.4]))
#: the posture at the reference's start: base at the origin, the arm bent over its front
Q_START = np.array([0.0, 0.0, 0.0, 0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
#: initial error, on the arm joints (rad)
INITIAL_ERROR = np.array([0.0, 0.0, 0.0, 0.1, -0.1, 0.1, 0.15, -0.1, 0.1, 0.1])
MOVE, TURN, T, HOLD = np.array([1.0, 0.5, -0.2]), np.radians(90.0), 6.0, 2.0


def robot() -> Robot:
    """The Panda on a planar base, fingers locked (ValueError if example-robot-data is
    absent)."""
    return Robot.from_urdf(example_robots.urdf(URDF), TIP, base="planar", base_inertia=PLATFORM,
                           locked={"panda_finger_joint1": 0.02})


def reference(r: Robot) -> casteljau.Curve:
    """Rest to rest from fk(Q_START): MOVE in the world, TURN about the vertical, T seconds."""
    g0 = r.fk(Q_START)
    gf = se3.pose(so3.exp(TURN * np.array([0.0, 0.0, 1.0])) @ g0[:3, :3], g0[:3, 3] + MOVE)
    return casteljau.cubic(g0, np.zeros(6), gf, np.zeros(6), "double_geodesic", T)


def run(r: Robot, duration: float = T + HOLD) -> sim.SimResult:
    return sim.simulate(r, reference(r), "workspace-dynamic", q0=Q_START + INITIAL_ERROR,
                        q_reference0=Q_START, duration=duration)


def numbers(res: sim.SimResult) -> dict[str, float]:
    """The tracking numbers of a run (angles in degrees, lengths in mm)."""
    a, p = np.degrees(res.pose_error_angle), 1000 * res.pose_error_translation
    settle = np.flatnonzero((a > 0.01 * a[0]) | (p > 0.01 * p[0]))
    return {"initial_error_deg": float(a[0]), "initial_error_mm": float(p[0]),
            "final_error_deg": float(a[-1]), "final_error_mm": float(p[-1]),
            "max_error_after_3s_deg": float(a[res.times >= 3.0].max(initial=0.0)),
            "max_error_after_3s_mm": float(p[res.times >= 3.0].max(initial=0.0)),
            "time_to_1_percent_s": float(res.times[min(settle[-1] + 1, len(a) - 1)]),
            "base_travel_m": float(np.linalg.norm(res.q[-1, :2] - res.q[0, :2])),
            "base_turn_deg": float(np.degrees(res.q[-1, 2] - res.q[0, 2])),
            "peak_torque_Nm": float(np.abs(res.tau).max()),
            "real_time_factor": float(res.real_time_factor)}


def _plot(res: sim.SimResult):
    fig, axes = plt.subplots(1, 3, figsize=(15.0, 4.6), width_ratios=(1.3, 1.0, 1.0))
    pr, p = res.reference[:, :3, 3], res.ee[:, :3, 3]
    ax = axes[0]
    ax.plot(pr[:, 0], pr[:, 1], color="0.15", ls=":", lw=2.0, label="reference")
    ax.plot(p[:, 0], p[:, 1], color="tab:blue", lw=1.6, label="end effector")
    ax.plot(res.q[:, 0], res.q[:, 1], color="tab:orange", lw=1.6, label="base (x, y)")
    for k in np.linspace(0, len(res.times) - 1, 6).astype(int):
        x, y, yaw = res.q[k, :3]
        ax.annotate("", (x + 0.12 * np.cos(yaw), y + 0.12 * np.sin(yaw)), (x, y),
                    arrowprops={"arrowstyle": "->", "color": "tab:orange"})
        ax.plot([x, p[k, 0]], [y, p[k, 1]], color="0.6", lw=0.8)
    ax.scatter(*p[0, :2], color="tab:blue", s=20, zorder=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="(a) top view: paths, base heading (arrows)")
    ax.legend(fontsize=8)
    bx = axes[1]
    bx.plot(pr[:, 0], pr[:, 2], color="0.15", ls=":", lw=2.0, label="reference")
    bx.plot(p[:, 0], p[:, 2], color="tab:blue", lw=1.6, label="end effector")
    bx.scatter(p[0, 0], p[0, 2], color="tab:blue", s=20, zorder=3)
    bx.set_aspect("equal", adjustable="datalim")
    bx.set(xlabel="x [m]", ylabel="z [m]", title="(b) side view of the end-effector paths")
    cx = axes[2]
    cx.semilogy(res.times, np.degrees(res.pose_error_angle), label="rotation [deg]")
    cx.semilogy(res.times, 1000 * res.pose_error_translation, label="translation [mm]")
    cx.axvline(T, color="0.6", lw=0.8, ls="--")
    cx.set(xlabel="t [s]", title="(c) error gamma_r^-1 gamma (eq. 15); dashed: end of motion")
    cx.legend(fontsize=8)
    fig.tight_layout()
    return fig


def make(out: Path, quick: bool = False) -> list[Path]:
    r = robot()
    res = run(r, duration=1.0 if quick else T + HOLD)
    key = {f"{STEM}_{k}": v for k, v in numbers(res).items()}
    path = out / f"{STEM}.json"
    path.write_text(json.dumps(key, indent=1))
    return [*save(_plot(res), out, STEM), path, res.replay(out / f"{STEM}_replay.html")]
