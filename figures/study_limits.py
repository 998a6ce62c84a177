"""Study: the robot's physical limits (joint and effort limits, a singularity), ours and MuJoCo.

Not a figure of the paper, which leaves the limits to "standard ways" (Section 1, eq. 22). The
drift case of the control study (odometry drift of the base) on the Fig. 2-like reference, from
the initial error, with stiff gains that ask for more than the actuators have, three ways: the
ideal controller on an ideal plant (the paper's world, and this simulator until now); the ideal
controller on a plant with hard stops and saturating actuators; the controller's limit handling
(torque saturation, the joint-limit term of eq. 21 in the null space, the damped pseudoinverse)
on that plant. Each run twice: on our generated RK4 plant and on MuJoCo (symse3.robot.to_mjcf,
MuJoCo's own joint limits and actuator force ranges). A second figure drives the robot through
the wrist singularity with the damped and the undamped pseudoinverse.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from symse3 import control, limits, sim
from symse3.figures import _control_cases as cases
from symse3.figures._style import save
from symse3.report import Claim

CAPTION = """
The workspace controller (dynamic pull-back, 1 kHz) on the mobile manipulator along the Fig.
2-like reference (1.2 m, 150 deg, 6 s) with the study's odometry drift (2 cm/s, 0.57 deg/s, 3 %
scale error), from the initial error of 17.2 deg / 5.7 cm, with stiff gains (K1 = K2 = 900 I,
KD = 60 I: 30 rad/s, stable, but at the start they ask for 2.2 times the effort limits). Colours:
the ideal controller on an ideal plant (grey); the ideal controller on a plant with hard stops
(stiff one-sided spring-dampers, 2 ms) and saturating actuators (orange); the controller's limit
handling on that plant (blue): its torque clipped to the effort limits, the joint-limit term of
eq. (21) in the null space (100/s^2 inside a 10 deg margin), the damped pseudoinverse. Solid: our
generated RK4 plant; dashed: MuJoCo (RK4, same step, its own joint limits, time constant 2 ms,
and actuator force ranges; the same generated controller). Rows: wrist joint 5 against its
+100 deg limit; the largest torque relative to its effort limit over the joints (commanded, and
unclipped dotted); the end-effector translation and rotation errors. The ideal controller drives
joint 5 0.65 deg past its limit; on the plant with stops it rests on the stop and the end
effector is pulled off by up to 0.5 deg; with limit handling joint 5 stays 1.1 deg inside and
the end-effector error is the ideal one. MuJoCo reproduces each case: without contact with a
stop the two plants agree to 1e-15 in end-effector pose, on the stop to 2.5e-5 (the two stop
models differ; joint 5 rests 0.0043 and 0.0044 deg deep for 0.45 s in both). Second figure: a
rest-to-rest rotation about wrist joint 5 through q5 = 0 with the arm L-shaped, where the
9-joint Jacobian loses rank: the undamped pseudoinverse asks for 8 times the effort limits at
the singularity (clipped by the saturation) and leaves a 0.4 deg error, the damped one
(manipulability-dependent, zero away from singularities) stays below 19 % of every limit and
tracks to 0.003 deg.
"""

FIGURES = {
    "study_limits.png": (
        "Drift case with stiff gains: rows are wrist joint 5 against its +100 deg limit, the "
        "largest torque over its effort limit (inset: the first 80 ms), and the end-effector "
        "translation and rotation errors; grey: ideal controller and plant, orange: plant with "
        "stops and saturation, blue: with limit handling; solid ours, dashed MuJoCo. Look for: "
        "joint 5 passing the limit only without stops, resting on the stop in orange and staying "
        "inside in blue; the blue command clipped at 1; every dashed MuJoCo curve on its solid "
        "twin."),
    "study_limits_singular.png": (
        "A rest-to-rest rotation through the wrist singularity (q5 = 0, arm L-shaped), damped "
        "(blue) against undamped (red) pseudoinverse. Look for: the undamped command (dotted) "
        "asking for about 8 times the effort limits at the singularity, the damped one staying "
        "far below 1, and the rotation error each leaves."),
}


STEM = "study_limits"
NUMBERS = {
    "ideal, symse3: joint 5 max [deg]": ("joint 5 at its highest, ideal controller and plant",
                                         "deg"),
    "handled, symse3: joint 5 max [deg]": ("joint 5 at its highest, limit handling on", "deg"),
    "handled, symse3: peak torque / effort limit (commanded)": (
        "peak commanded torque over effort limit, limit handling on", ""),
    "damped, symse3: peak torque / effort limit (unclipped)": (
        "peak unclipped command over effort limit through the singularity, damped", ""),
    "undamped, symse3: peak torque / effort limit (unclipped)": (
        "peak unclipped command over effort limit through the singularity, undamped", ""),
}


def _key(name: str) -> str:
    return f"{STEM}: {name}"


CLAIMS = [
    Claim("the ideal controller drives wrist joint 5 past its +100 deg limit under drift",
          "the paper leaves limits to 'standard ways' (Section 1, eq. 22)",
          key=_key("ideal, symse3: joint 5 max [deg]"), at_least=100.0, quick=False),
    Claim("with limit handling joint 5 stays within its limit (0.05 deg)",
          "the joint-limit term of eq. (21) in the null space (ours)",
          key=_key("handled, symse3: joint 5 max [deg]"), at_most=100.05),
    Claim("with saturation the commanded torque never exceeds the effort limits",
          "ours (the paper has no effort limits)",
          key=_key("handled, symse3: peak torque / effort limit (commanded)"), at_most=1.0,
          kind="consistency"),
    Claim("through the wrist singularity the damped pseudoinverse asks for no more than the "
          "effort limits (before any clipping)",
          "'excessive magnitude of the joint torques ... in proximity of a singularity' "
          "(Section 1)", key=_key("damped, symse3: peak torque / effort limit (unclipped)"),
          at_most=1.0),
    Claim("... where the undamped pseudoinverse asks for more than twice the limits",
          "(as above)", key=_key("undamped, symse3: peak torque / effort limit (unclipped)"),
          at_least=2.0),
    Claim("without stops MuJoCo and our plant give the same closed loop",
          "an independent simulator of the same model (ours)",
          key=_key("ideal: end-effector pose, ours vs MuJoCo, max difference [m, rad]"),
          at_most=1e-9, quick=False),
]
GAINS = sim.Gains(**cases.STIFF)
DRIFT = cases.DISTURBANCES["drift"]
COLORS = {"ideal": "tab:gray", "stops": "tab:orange", "handled": "tab:blue"}
PLANTS = {"symse3": "-", "mujoco": "--"}
JOINT5 = 7


def _runs(quick: bool) -> dict:
    out = {}
    for key, (_, options) in cases.LIMIT_CASES.items():
        for plant in PLANTS:
            if key == "ideal" and plant == "mujoco" and quick:
                continue
            out[(key, plant)] = cases.run("fig2", disturbances=DRIFT, gains=GAINS, quick=quick,
                                          plant=plant, **options)
    return out


def _singular_runs(quick: bool) -> dict:
    robot = cases.robot()
    qa, curve = cases.singular_reference(robot)
    return {name: sim.simulate(robot, curve, cases.WORKSPACE, q0=qa, dq0=np.zeros(9),
                               duration=2.5 if quick else 6.0, limit_handling=handling,
                               compiled=not quick)
            for name, handling in (("damped", control.Limits()),
                                   ("undamped", control.Limits(damping=0.0)))}


def _torque_ratio(tau) -> np.ndarray:
    return np.max(np.abs(tau) / limits.effort_limits(cases.robot()), axis=1)


def _limit_figure(runs, out: Path) -> list[Path]:
    robot = cases.robot()
    fig, axes = plt.subplots(4, 1, figsize=(12, 11), sharex=True)
    for (key, plant), r in runs.items():
        style = dict(color=COLORS[key], ls=PLANTS[plant], lw=1.4 if plant == "symse3" else 1.1)
        label = f"{cases.LIMIT_CASES[key][0]} ({'ours' if plant == 'symse3' else 'MuJoCo'})"
        axes[0].plot(r.times, np.degrees(r.q[:, JOINT5]), label=label, **style)
        axes[1].plot(r.times[:-1], _torque_ratio(r.tau), **style)
        if key != "handled":
            continue
        axes[1].plot(r.times[:-1], _torque_ratio(r.tau_unclipped), color=COLORS[key], ls=":",
                     lw=0.8, label="limit handling: unclipped command" if plant == "symse3"
                     else None)
    for (key, plant), r in runs.items():
        style = dict(color=COLORS[key], ls=PLANTS[plant], lw=1.4 if plant == "symse3" else 1.1)
        axes[2].semilogy(r.times, 1e3 * np.maximum(r.pose_error_translation, 1e-9), **style)
        axes[3].semilogy(r.times, np.degrees(np.maximum(r.pose_error_angle, 1e-12)), **style)
    axes[0].axhline(np.degrees(robot.upper[JOINT5]), color="k", lw=1, label="joint 5 limit")
    top = max(np.degrees(r.q[:, JOINT5]).max() for r in runs.values())
    axes[0].set_ylim(top - 12, top + 1)
    axes[0].set_ylabel("joint 5 [deg]")
    # beside the panel, not on it: the curves fill the panel's width
    axes[0].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[1].axhline(1.0, color="k", lw=1)
    axes[1].set_ylabel("max_i |tau_i| / tau_max,i")
    axes[1].set_yscale("log")
    axes[1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    inset = axes[1].inset_axes([0.35, 0.3, 0.3, 0.5])
    for (key, plant), r in runs.items():
        k = min(80, len(r.tau))
        inset.plot(r.times[:k], _torque_ratio(r.tau[:k]), color=COLORS[key], ls=PLANTS[plant])
        if key == "stops":  # on top: it runs along the limit line, under the clipped command
            inset.plot(r.times[:k], _torque_ratio(r.tau_applied[:k]), color=COLORS[key],
                       ls=(0, (1, 1.5)), lw=2.2, zorder=5)
    inset.axhline(1.0, color="k", lw=0.8)
    inset.set_title("first 80 ms; orange dotted: the torque the saturating\n"
                    "actuators apply (it stays at the limit, 1)", fontsize=7, pad=3)
    inset.tick_params(labelsize=7)
    axes[2].set_ylabel("end-effector translation error [mm]")
    return _finish(fig, axes, "Drift case, stiff gains: joint limits and effort limits, ours "
                   "(solid) and MuJoCo (dashed)", out, STEM)


def _finish(fig, axes, title, out, stem) -> list[Path]:
    """The last row: rotation error against time; grids, title, saved."""
    axes[-1].set_ylabel("end-effector rotation error [deg]")
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return save(fig, out, stem)


def _singular_figure(runs, out: Path) -> list[Path]:
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    colors = {"damped": "tab:blue", "undamped": "tab:red"}
    for name, r in runs.items():
        c = colors[name]
        axes[0].plot(r.times, np.degrees(r.q[:, JOINT5]), color=c, label=f"{name} pseudoinverse")
        axes[1].semilogy(r.times[:-1], _torque_ratio(r.tau_unclipped), color=c, ls=":", lw=0.8)
        axes[1].semilogy(r.times[:-1], _torque_ratio(r.tau), color=c)
        axes[2].semilogy(r.times, np.degrees(np.maximum(r.pose_error_angle, 1e-12)), color=c)
    axes[1].axhline(1.0, color="k", lw=1)
    axes[0].axhline(0.0, color="k", lw=0.8)
    axes[0].set_ylabel("joint 5 [deg]")
    axes[0].legend(fontsize=8)
    axes[1].set_ylabel("max_i |tau_i| / tau_max,i\n(dotted: unclipped)")
    return _finish(fig, axes, "Through the wrist singularity (q5 = 0, arm L-shaped): damped vs "
                   "undamped pseudoinverse", out, f"{STEM}_singular")


def _rows(runs, singular) -> list[dict]:
    rows = []
    for (key, plant), r in list(runs.items()) + [((k, "symse3"), r) for k, r in singular.items()]:
        s = r.summary()
        late = r.times >= min(1.0, r.times[-1] / 2)
        rows.append({
            "case": key, "plant": plant,
            "joint5_max_deg": float(np.degrees(r.q[:, JOINT5].max())),
            "max_excursion_deg": float(np.degrees(r.limit_excursion.max())),
            "time_beyond_limit_s": float(r.limit_time.max()),
            "peak_torque_ratio": float(_torque_ratio(r.tau).max()),
            "peak_unclipped_torque_ratio": float(_torque_ratio(r.tau_unclipped).max()),
            "peak_applied_torque_ratio": float(_torque_ratio(r.tau_applied).max()),
            "max_translation_after_1s_mm": float(1e3 * r.pose_error_translation[late].max()),
            "max_rotation_after_1s_deg": float(np.degrees(r.pose_error_angle[late].max())),
            "final_translation_mm": 1e3 * s["final_translation"],
            "wall_s": float(r.wall_time)})
    return rows


def _key_numbers(runs, rows) -> dict:
    table = {(r["case"], r["plant"]): r for r in rows}
    out = {}
    for (key, plant), r in table.items():
        label = f"{key}, {plant}"
        out[f"{label}: joint 5 max [deg]"] = r["joint5_max_deg"]
        out[f"{label}: peak torque / effort limit (commanded)"] = r["peak_torque_ratio"]
        out[f"{label}: peak torque / effort limit (unclipped)"] = r["peak_unclipped_torque_ratio"]
        out[f"{label}: max rotation error after 1 s [deg]"] = r["max_rotation_after_1s_deg"]
        out[f"{label}: deepest past the limit [deg]"] = r["max_excursion_deg"]
        out[f"{label}: time beyond the limit [s]"] = r["time_beyond_limit_s"]
        out[f"{label}: peak torque / effort limit (applied)"] = r["peak_applied_torque_ratio"]
    for key in cases.LIMIT_CASES:
        if (key, "mujoco") in runs:
            a, b = runs[(key, "symse3")], runs[(key, "mujoco")]
            out[f"{key}: end-effector pose, ours vs MuJoCo, max difference [m, rad]"] = float(
                np.abs(a.ee - b.ee).max())
    return {_key(k): v for k, v in out.items()}


def make(out: Path, quick: bool = False) -> list[Path]:
    runs, singular = _runs(quick), _singular_runs(quick)
    rows = _rows(runs, singular)
    csv_path = out / f"{STEM}.csv"
    with csv_path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    json_path = out / f"{STEM}.json"
    json_path.write_text(json.dumps(_key_numbers(runs, rows), indent=1))
    return [csv_path, json_path] + _limit_figure(runs, out) + _singular_figure(singular, out)
