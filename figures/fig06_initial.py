"""Figure 6: initial configuration of the mobile manipulator (Puma 560 on a Nomad XR4000 base)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from symse3 import ik
from symse3.figures._robot_draw import INITIAL_Q, draw_robot, robot_points
from symse3.figures._style import equal_3d, save, triad
from symse3.report import Claim
from symse3.robot import mobile_manipulator

CAPTION = f"""
Paper: the initial joint configuration of the robotic chain (23) from which the nominal motions of
Figures 7 and 8 start. Ours: the shipped model (symse3.robot.mobile_manipulator) at
q0 = ({', '.join(f'{v:g}' for v in INITIAL_Q[:3])} | {', '.join(f'{v:g}' for v in INITIAL_Q[3:])})
(base x, y, yaw | Puma joints 1-6, m and rad): upper arm raised 34 deg, forearm about 80 deg from
the upper arm, wrist bent: away from singularities (condition number 1.48 of the normalised
Jacobian of symse3.ik, against about 1.43 at best over the arm's joints). The base is the assumed
cylinder (radius 0.3 m, height 0.6 m) with a heading mark; the arm is drawn through the joint
origins (deck mount, shoulder, elbow, the 0.15 m forearm offset, wrist centre); the end-effector
frame (x red, y green, z blue) is at the wrist centre (identity tool). The base yaw and arm joint
1 share the vertical axis through the mount.
"""

FIGURES = {
    "fig06_initial.png": (
        "The initial configuration of the mobile manipulator (Puma 560 on the XR4000 base, drawn "
        "as an assumed cylinder), from which Figures 7 and 8 start. Look for: the arm away from "
        "its singularities (elbow bent, wrist bent): condition number 1.48 of the normalised "
        "Jacobian."),
}


NUMBERS = {"condition": ("condition number of the normalised Jacobian at q0", ""),
           "manipulability": ("manipulability of the normalised Jacobian at q0", "")}
CLAIMS = [
    Claim("the initial configuration is away from singularities", "the initial configuration "
          "of the chain (Figure 6), from which Figures 7 and 8 start",
          key="fig06_initial_condition", at_most=2.0),
]


def make(out: Path, quick: bool = False) -> list[Path]:
    robot = mobile_manipulator()
    fig = plt.figure(figsize=(6.8, 6.4))
    ax = fig.add_subplot(projection="3d")
    draw_robot(ax, INITIAL_Q, robot, color="tab:blue", triad_length=0.18)
    triad(ax, np.eye(4), length=0.3)
    ax.text(0.0, 0.0, -0.08, "world", fontsize=8)
    g = robot.fk(INITIAL_Q)
    ax.text(*(g[:3, 3] + [0.05, 0.0, -0.12]), "end effector", fontsize=8)
    cond, manip = (float(x) for x in ik.measures_function(robot)(INITIAL_Q))
    pts = np.vstack([robot_points(robot, INITIAL_Q), [[0.0, 0.0, 0.0]]])
    equal_3d(ax, pts)
    ax.view_init(elev=14, azim=-72)
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.set_title("Figure 6 - initial configuration\n"
                 f"q0 = ({', '.join(f'{v:g}' for v in INITIAL_Q)})\n"
                 f"condition number {cond:.2f}, manipulability {manip:.3f} "
                 "(normalised Jacobian)", fontsize=9)
    json_path = out / "fig06_initial.json"
    json_path.write_text(json.dumps({"fig06_initial_condition": cond,
                                     "fig06_initial_manipulability": manip}, indent=1))
    return save(fig, out, "fig06_initial") + [json_path]
