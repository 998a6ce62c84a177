"""Study: the paper's controllers on a Puma with Corke's joint friction, uncompensated and
compensated.

Not a figure of the paper, whose robot is frictionless (eq. 22 has no friction term). The
workspace controller of Proposition 3 (dynamic pull-back) and the joint-space controller
(feedforward + PD) along the Fig. 2-like reference from the paper's initial error, each on three
plants: frictionless (the paper's world); with Corke's viscous and Coulomb friction on the arm
joints (``mobile_manipulator(friction=True)``, docs/robot.md) and the controllers unaware of it;
with the same friction and the controllers adding the model's friction at the measured rates
(``robot.with_friction(compensated=True)``).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from symse3 import sim
from symse3.figures import _control_cases as cases
from symse3.figures._style import save
from symse3.report import Claim
from symse3.robot import mobile_manipulator

CAPTION = """
The paper's robot is frictionless; a real Puma 560 is not. Corke's model gives each arm joint a
viscous damping B G^2 (5.8, 9.5, 4.0, 0.41, 0.43, 0.22 N m s/rad) and a Coulomb friction |G| Tc
(26, 10.6, 6.4, 1.1, 0.85, 0.55 N m), the base none. The workspace controller of Prop. 3
(dynamic pull-back) and the joint-space controller (feedforward + PD), tuned gains, along the
Fig. 2-like reference (1.2 m, 150 deg, 6 s) from the initial error of 17.2 deg / 5.7 cm, 1 kHz,
RK4, on three plants: frictionless (grey); with the friction, the controllers unaware of it
(red); with the friction and the controllers adding the model's friction torque at the measured
joint rates to their command (blue). Rows: end-effector translation and rotation errors (log
scale), and the largest arm joint torque. Unaware of the friction, both controllers are left
tens of degrees and centimetres off the reference: the PD action balances the friction only with
a large error. Compensated, both track to a tenth of a millimetre; the small remainder is the
torque held over each 1 ms step while a Coulomb term reverses within 0.01 rad/s.
"""

FIGURES = {
    "study_friction.png": (
        "Two controllers (columns) on a Puma with Corke's joint friction: grey frictionless, red "
        "friction uncompensated, blue compensated. Look for: the red errors staying at tens of "
        "millimetres and degrees while grey and blue converge together; the steps of the blue "
        "errors where a joint turns back and its Coulomb term reverses; the torque row: what "
        "each run asks of the arm, compensation included."),
}

STEM = "study_friction"
CONTROLLERS = {cases.WORKSPACE: "workspace, dynamic pull-back (Prop. 3)",
               "joint": "joint space (feedforward + PD)"}
PLANTS = {"frictionless": ("frictionless (the paper)", "tab:gray"),
          "uncompensated": ("Corke's friction, uncompensated", "tab:red"),
          "compensated": ("Corke's friction, compensated", "tab:blue")}
ARM = slice(3, 9)


def _robots() -> dict:
    rough = mobile_manipulator(friction=True)
    return {"frictionless": mobile_manipulator(), "uncompensated": rough,
            "compensated": rough.with_friction(compensated=True)}


def _key(controller: str, plant: str, what: str) -> str:
    return f"{STEM}: {controller}, {plant}: {what}"


NUMBERS = {_key(c, p, w): (f"{CONTROLLERS[c]}, {PLANTS[p][0]}: {w}", unit)
           for c in CONTROLLERS for p in PLANTS
           for w, unit in (("final translation error [mm]", "mm"),
                           ("final rotation error [deg]", "deg"),
                           ("peak arm torque [N m]", "N m"))}

CLAIMS = [
    Claim("uncompensated, Corke's friction leaves the workspace controller centimetres off",
          "the paper's robot is frictionless (eq. 22)",
          key=_key(cases.WORKSPACE, "uncompensated", "final translation error [mm]"),
          at_least=10.0, quick=False),
    Claim("with friction compensation the workspace controller tracks to 1 mm",
          "ours (model-based compensation, as the rest of eq. 22)",
          key=_key(cases.WORKSPACE, "compensated", "final translation error [mm]"),
          at_most=1.0, quick=False),
    Claim("with friction compensation the joint-space controller tracks to 1 mm",
          "ours", key=_key("joint", "compensated", "final translation error [mm]"),
          at_most=1.0, quick=False),
]


def _runs(quick: bool) -> dict:
    curve = cases.reference("fig2")
    out = {}
    for name, robot in _robots().items():
        for controller in CONTROLLERS:
            out[(controller, name)] = sim.simulate(
                robot, curve, controller, q0=cases.Q_START + cases.INITIAL_ERROR, dt=cases.DT,
                duration=cases.QUICK_DURATION if quick else curve.T,
                gains=sim.Gains(**cases.TUNED), q_reference0=cases.Q_START, compiled=not quick)
    return out


def _numbers(runs) -> dict:
    out = {}
    for (controller, plant), r in runs.items():
        out[_key(controller, plant, "final translation error [mm]")] = float(
            1e3 * r.pose_error_translation[-1])
        out[_key(controller, plant, "final rotation error [deg]")] = float(
            np.degrees(r.pose_error_angle[-1]))
        out[_key(controller, plant, "peak arm torque [N m]")] = float(
            np.abs(r.tau[:, ARM]).max())
    return out


def _figure(runs, out: Path) -> list[Path]:
    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    for col, (controller, title) in enumerate(CONTROLLERS.items()):
        for plant, (label, color) in PLANTS.items():
            r = runs[(controller, plant)]
            axes[0, col].semilogy(r.times, 1e3 * np.maximum(r.pose_error_translation, 1e-9),
                                  color=color, label=label)
            axes[1, col].semilogy(r.times, np.degrees(np.maximum(r.pose_error_angle, 1e-12)),
                                  color=color)
            axes[2, col].plot(r.times[:-1], np.abs(r.tau[:, ARM]).max(axis=1), color=color,
                              lw=1.0)
        axes[0, col].set_title(title, fontsize=10)
        axes[2, col].set_xlabel("t [s]")
    axes[0, 0].set_ylabel("translation error [mm]")
    axes[1, 0].set_ylabel("rotation error [deg]")
    axes[2, 0].set_ylabel("max |tau_i| over the arm joints [N m]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=10)   # below the panels
    fig.suptitle("The paper's controllers on a Puma 560 with Corke's joint friction "
                 "(Fig. 2-like reference, initial error 17.2 deg / 5.7 cm)", fontsize=11)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    return save(fig, out, STEM)


def make(out: Path, quick: bool = False) -> list[Path]:
    runs = _runs(quick)
    numbers = _numbers(runs)
    csv_path = out / f"{STEM}.csv"
    with csv_path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["controller", "plant", "final_translation_mm", "final_rotation_deg",
                    "peak_arm_torque_Nm"])
        for controller, plant in runs:
            w.writerow([controller, plant] + [
                f"{numbers[_key(controller, plant, k)]:.6g}" for k in (
                    "final translation error [mm]", "final rotation error [deg]",
                    "peak arm torque [N m]")])
    json_path = out / f"{STEM}.json"
    json_path.write_text(json.dumps(numbers, indent=1))
    return [csv_path, json_path] + _figure(runs, out)
