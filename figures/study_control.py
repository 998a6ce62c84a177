"""Study: workspace vs joint-space control under base drift and base lag, measured.

The paper's argument for workspace control (Section 6: the base is slower and its pose less
accurately known than the arm's, so the end effector should be controlled where it is measured)
as numbers: the workspace controller of Prop. 3 with both pull-backs ("workspace-pinv", eqs.
20-21 at the acceleration level; "workspace-dynamic", dynamically consistent) and the joint-space
controller of eq. (22) plus PD on the differential-IK reference ("joint"), on the same references
(figures/_control_cases.py), from the reference's start and from an initial error, without and
with odometry drift, base-actuator lag, and both. One row per run: final and RMS pose error
(rotation and translation of gamma_r^-1 gamma), peak commanded torques (base forces, base yaw
torque, arm), and wall times (the generated C of the run, and the whole ``simulate`` call).
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import functools
import json
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LogNorm
from tqdm import tqdm

from symse3 import sim
from symse3.figures import _control_cases as cases
from symse3.figures._style import save
from symse3.report import Claim

CAPTION = """
Not a figure of the paper: its argument for workspace control, measured. The mobile manipulator
(Puma 560 on the holonomic base) tracks three De Casteljau references of 6 s (Fig. 2-like: 1.2 m,
150 deg; generic: 1.0 m, 60 deg, screw cubic; large rotation: 170 deg) at 1 kHz with the three
controllers at the same bandwidth (workspace K1 = K2 = 16 I, KD = 8 I; joint PD critically damped
at 4 rad/s with the diagonal inertia), W = diag M(q) in every pseudoinverse, starting on the
reference ("on ref.") or 17.2 deg / 5.7 cm off it ("init. err."). Disturbances: odometry drift of
the base (2 cm/s in x and y, 0.57 deg/s in yaw, plus a 3 % scale error: the joint controller
sees only the drifting joint measurements, the workspace controllers measure the end effector in
the workspace) and a first-order lag of 0.2 s on the base actuators. Heat tables (log colour):
RMS translation and rotation error over the run from the reference's start, and the final errors
from the initial error. The second figure gives the peak commanded base force, base yaw torque and
arm torque. Drift leaves the workspace controllers within a millimetre while the joint controller
ends off by the accumulated drift (about 20 cm and 3.5 deg after 6 s); the lag alone costs the
dynamic workspace controller more than the joint controller on two of the three references (the
joint PD acts on the base coordinates directly with a stiffness scaled by the 173 kg base).
"""

FIGURES = {
    "study_control.png": (
        "Pose errors of the three controllers (columns of each table: workspace with the "
        "pseudoinverse pull-back, workspace with the dynamic pull-back, joint-space PD of eq. 22) "
        "on the references and disturbances of the rows; log colour scale, values in the cells. "
        "Look for: under odometry drift the joint controller's errors grow to centimetres while "
        "the workspace controllers stay within a millimetre (dynamic) or a few (pseudoinverse)."),
    "study_control_torques.png": (
        "Peak commanded base force, base yaw torque and arm torque of the same runs. Look for: "
        "which controller and disturbance ask for the most effort, and that the workspace "
        "controllers' smaller errors under drift do not come from larger torques."),
}


STEM = "study_control"
NUMBERS = {"runs": ("runs", ""), "median_sim_wall_s": ("median wall time of a simulation", "s"),
           "median_run_wall_s": ("median wall time of a run (simulation and set-up)", "s"),
           "total_run_wall_s": ("total wall time of the runs", "s")}
_DRIFT = "study_control: drift, worst final translation over references and starts, {} [mm]"
CLAIMS = [
    Claim("without disturbance the dynamic workspace controller tracks within 1 mm",
          "workspace control of the end effector (Prop. 3, Section 6.3)",
          key="study_control: fig2 on ref., none, workspace-dynamic: RMS translation [mm]",
          at_most=1.0),
    Claim("under base drift the joint controller ends off, the workspace controllers do not",
          "the base's odometry drifts and joint measurements alone are not enough: the "
          "motivation for workspace control (Section 1)", key=_DRIFT.format("joint"),
          per=_DRIFT.format("workspace-dynamic"), at_least=3.0),
    Claim("... the same for the pseudoinverse pull-back", "(as above)",
          key=_DRIFT.format("joint"), per=_DRIFT.format("workspace-pinv"), at_least=3.0),
]
STARTS = {"on_reference": np.zeros(9), "initial_error": cases.INITIAL_ERROR}
START_LABELS = {"on_reference": "on ref.", "initial_error": "init. err."}
CONTROLLER_LABELS = {"workspace-pinv": "workspace\npinv (20-21)",
                     "workspace-dynamic": "workspace\ndynamic", "joint": "joint (22)\n+ PD"}
COLUMNS = ["reference", "start", "disturbance", "controller", "final_rotation_deg",
           "final_translation_mm", "rms_rotation_deg", "rms_translation_mm",
           "peak_base_force_N", "peak_base_yaw_torque_Nm", "peak_arm_torque_Nm",
           "peak_arm_torque_minus_gravity_Nm", "joint_limit_margin_rad", "sim_wall_s",
           "run_wall_s"]


@functools.cache
def _gravity(n: int):
    return cases.robot().function("gravity").map(n)


def _row(ref, start, dist, controller, res, seconds) -> dict:
    n, robot = len(res.tau), cases.robot()
    gravity = np.array(_gravity(n)(res.q[:-1].T)).T  # at the start of each held step
    return {
        "reference": ref, "start": start, "disturbance": dist, "controller": controller,
        "final_rotation_deg": float(np.degrees(res.pose_error_angle[-1])),
        "final_translation_mm": float(1e3 * res.pose_error_translation[-1]),
        "rms_rotation_deg": float(np.degrees(np.sqrt(np.mean(res.pose_error_angle ** 2)))),
        "rms_translation_mm": float(1e3 * np.sqrt(np.mean(res.pose_error_translation ** 2))),
        "peak_base_force_N": float(np.linalg.norm(res.tau[:, :2], axis=1).max()),
        "peak_base_yaw_torque_Nm": float(np.abs(res.tau[:, 2]).max()),
        "peak_arm_torque_Nm": float(np.abs(res.tau[:, 3:]).max()),
        "peak_arm_torque_minus_gravity_Nm": float(np.abs(res.tau[:, 3:] - gravity[:, 3:]).max()),
        # smallest distance of any joint from its limits over the run (negative: beyond a limit;
        # the simulator does not enforce limits)
        "joint_limit_margin_rad": float(np.minimum(robot.upper - res.q, res.q - robot.lower).min()),
        "sim_wall_s": float(res.wall_time),
        "run_wall_s": float(seconds),
    }


def combinations(quick: bool = False) -> list[tuple[str, str, str, str]]:
    """(reference, start, disturbance, controller) of every run of the study (quick: the Fig. 2
    reference only)."""
    refs = ["fig2"] if quick else list(cases.REFERENCES)
    return [(r, s, d, c) for r in refs for s in STARTS for d in cases.DISTURBANCES
            for c in sim.CONTROLLERS]


def run_one(combo: tuple[str, str, str, str], quick: bool = False,
            compiled: bool | None = None) -> dict:
    """The row of one run (a plain function of picklable data, for any executor)."""
    ref, start, dist, controller = combo
    t0 = time.perf_counter()
    res = cases.run(ref, controller, initial_error=STARTS[start],
                    disturbances=cases.DISTURBANCES[dist], quick=quick, compiled=compiled)
    return _row(ref, start, dist, controller, res, time.perf_counter() - t0)


def runs(quick: bool = False, executor=None, compiled: bool | None = None,
         combos=None) -> list[dict]:
    """Every combination of reference, start, disturbance and controller (one row each, in the
    order of :func:`combinations`), or the given ``combos``. ``executor``: any
    ``concurrent.futures.Executor`` (threads, processes, or a Dask cluster's
    ``client.get_executor()``) to run them on; the rows do not depend on it, but for the wall
    times. ``compiled``: generated C or CasADi's virtual machine (default: C, the virtual machine
    in quick mode)."""
    combos = combinations(quick) if combos is None else list(combos)
    bar = tqdm(total=len(combos), desc=STEM, unit="run", leave=False)
    if executor is None:
        rows = []
        for combo in combos:
            rows.append(run_one(combo, quick, compiled))
            bar.update()
    else:
        futures = [executor.submit(run_one, combo, quick, compiled) for combo in combos]
        for _ in cf.as_completed(futures):
            bar.update()
        rows = [f.result() for f in futures]
    bar.close()
    return rows


def write_csv(rows, path: Path) -> Path:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return path


def _lookup(rows):
    return {(r["reference"], r["start"], r["disturbance"], r["controller"]): r for r in rows}


def _fmt(v: float) -> str:
    return f"{v:.0f}" if v >= 10 else f"{v:.2g}" if v >= 0.01 else f"{v:.1e}"


def _heat_figure(rows, out: Path) -> list[Path]:
    table = _lookup(rows)
    refs = list(dict.fromkeys(r["reference"] for r in rows))
    dists = list(cases.DISTURBANCES)
    ylabels = [f"{ref} / {d}" for ref in refs for d in dists]
    panels = [("on_reference", "rms_translation_mm", "RMS translation error [mm]"),
              ("on_reference", "rms_rotation_deg", "RMS rotation error [deg]"),
              ("initial_error", "final_translation_mm", "final translation error [mm]"),
              ("initial_error", "final_rotation_deg", "final rotation error [deg]")]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 0.5 * len(ylabels) + 2.6))
    for i, (ax, (start, key, title)) in enumerate(zip(axes, panels, strict=True)):
        data = np.array([[table[(ref, start, d, c)][key] for c in sim.CONTROLLERS]
                         for ref in refs for d in dists])
        floor = max(data[data > 0].min(), 1e-9) if np.any(data > 0) else 1e-9
        im = ax.imshow(np.maximum(data, floor), cmap="viridis", aspect="auto",
                       norm=LogNorm(vmin=floor, vmax=max(data.max(), floor * 10)))
        for (r, c), v in np.ndenumerate(data):
            ax.text(c, r, _fmt(v), ha="center", va="center", fontsize=8,
                    color="white" if v < np.sqrt(floor * data.max()) else "black")
        ax.set_xticks(range(len(sim.CONTROLLERS)))
        ax.set_xticklabels([CONTROLLER_LABELS[c] for c in sim.CONTROLLERS], fontsize=8)
        ax.set_yticks(range(len(ylabels)))
        ax.set_yticklabels(ylabels if i == 0 else [], fontsize=8)
        for k in range(1, len(refs)):
            ax.axhline(k * len(dists) - 0.5, color="white", lw=2)
        ax.set_title(f"{title}\n({START_LABELS[start]})", fontsize=10)
        fig.colorbar(im, ax=ax, fraction=0.05, pad=0.03)
    fig.suptitle("Workspace vs joint-space control of the mobile manipulator: pose errors "
                 "(drift: 2 cm/s + 3 % odometry; lag: 0.2 s on the base)", fontsize=11)
    fig.subplots_adjust(left=0.11, right=0.98, top=0.86, bottom=0.1, wspace=0.25)
    return save(fig, out, STEM)


def _torque_figure(rows, out: Path) -> list[Path]:
    table = _lookup(rows)
    refs = list(dict.fromkeys(r["reference"] for r in rows))
    dists = list(cases.DISTURBANCES)
    groups = [(ref, d) for ref in refs for d in dists]
    keys = [("peak_base_force_N", "peak base force |(tau_x, tau_y)| [N]"),
            ("peak_base_yaw_torque_Nm", "peak base yaw torque [N m]"),
            ("peak_arm_torque_minus_gravity_Nm",
             "peak arm joint torque minus gravity, |tau - g(q)| [N m]")]
    fig, axes = plt.subplots(len(keys), 1, figsize=(max(8.0, 0.9 * len(groups) + 2), 8.5),
                             sharex=True)
    width = 0.8 / len(sim.CONTROLLERS)
    colors = {"workspace-pinv": "tab:orange", "workspace-dynamic": "tab:blue",
              "joint": "tab:gray"}
    x = np.arange(len(groups))
    for ax, (key, title) in zip(axes, keys, strict=True):
        for j, c in enumerate(sim.CONTROLLERS):
            vals = [table[(ref, "on_reference", d, c)][key] for ref, d in groups]
            ax.bar(x + (j - 1) * width, vals, width, color=colors[c],
                   label=CONTROLLER_LABELS[c].replace("\n", " "))
        ax.set_title(title + " (from the reference's start)", fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8, ncol=3)
    axes[-1].set_xticks(x)
    axes[-1].set_xticklabels([f"{ref}\n{d}" for ref, d in groups], fontsize=8)
    fig.tight_layout()
    return save(fig, out, f"{STEM}_torques")


def _key_numbers(rows) -> dict:
    t = _lookup(rows)
    out = {"runs": len(rows),
           "median_sim_wall_s": float(np.median([r["sim_wall_s"] for r in rows])),
           "median_run_wall_s": float(np.median([r["run_wall_s"] for r in rows])),
           "total_run_wall_s": float(np.sum([r["run_wall_s"] for r in rows]))}
    for c in sim.CONTROLLERS:
        for d in ("none", "drift", "lag"):
            out[f"fig2 on ref., {d}, {c}: RMS translation [mm]"] = \
                t[("fig2", "on_reference", d, c)]["rms_translation_mm"]
    for c in sim.CONTROLLERS:
        out[f"drift, worst final translation over references and starts, {c} [mm]"] = max(
            r["final_translation_mm"] for k, r in t.items() if k[2] == "drift" and k[3] == c)
    return {f"{STEM}: {k}": v for k, v in out.items()}


def _cells(rows) -> dict:
    """Per (reference, disturbance, controller): the RMS errors started on the reference and
    the final translation error from the initial error."""
    out = {}
    for (ref, start, d, c), r in _lookup(rows).items():
        if start == "on_reference":
            out[f"{STEM}: {ref} on ref., {d}, {c}: RMS translation [mm]"] = r["rms_translation_mm"]
            out[f"{STEM}: {ref} on ref., {d}, {c}: RMS rotation [deg]"] = r["rms_rotation_deg"]
        else:
            out[f"{STEM}: {ref} init. err., {d}, {c}: final translation [mm]"] = \
                r["final_translation_mm"]
    return out


SUMMARY = [("on_reference", "rms_translation_mm", "RMS translation on ref. [mm]"),
           ("initial_error", "final_translation_mm", "final translation from init. err. [mm]")]


def write_summary(rows, path: Path) -> Path:
    """One row per (reference, disturbance): the two error measures of the heat tables' first
    and third panels, one column per controller."""
    t = _lookup(rows)
    refs = list(dict.fromkeys(r["reference"] for r in rows))
    header = ["reference", "disturbance"] + [f"{title}: {c}" for _, _, title in SUMMARY
                                             for c in sim.CONTROLLERS]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for ref in refs:
            for d in cases.DISTURBANCES:
                w.writerow([ref, d] + [f"{t[(ref, start, d, c)][key]:.4g}"
                                       for start, key, _ in SUMMARY for c in sim.CONTROLLERS])
    return path


def make(out: Path, quick: bool = False) -> list[Path]:
    rows = runs(quick)
    paths = [write_summary(rows, out / f"{STEM}_summary.csv"),
             write_csv(rows, out / f"{STEM}.csv")]
    json_path = out / f"{STEM}.json"
    json_path.write_text(json.dumps(_key_numbers(rows), indent=1))
    paths.append(json_path)
    # every run's error measures for the documentation's tables (symse3 reproduce --record);
    # not one of the report's numbers
    (out / f"{STEM}_cells.json").write_text(json.dumps(_cells(rows), indent=1))
    return paths + _heat_figure(rows, out) + _torque_figure(rows, out)
