"""Figure 10: feedforward and PD controls for a reference trajectory like that of Figure 2.

Three runs of the workspace controller on the mobile manipulator from the same initial error
(17.2 deg / 5.7 cm) along the Fig. 2-like reference: high gains with the Moore-Penrose
pseudoinverse of eq. (20); the same gains with the base joints weighted x100 in the
pseudoinverse; tuned (lower) gains with the heavy base. Each is compared with the same controller
from zero initial error, so the effect of the feedback on the base is measured directly.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from symse3.figures import _control_cases as cases
from symse3.figures._robot_draw import draw_robot, robot_points
from symse3.figures._style import equal_3d, save
from symse3.report import Claim

CAPTION = """
Paper: the combined effect of f_FF and f_PD along a reference (dotted) like that of Figure 2; the
high gain makes the error recovered "very promptly with quite an abrupt movement of the
end-effector that propagates down to the platform", afterwards the feedforward alone drives the
system and the base trajectory is smooth; the reaction can be reduced on the end effector by
tuning K1, K2, KD and on the base, independently, by the weights of the pseudoinversion. Ours:
the workspace controller (eqs. 18-19, dynamically consistent pull-back, 1 kHz) on the mobile
manipulator along the Fig. 2-like reference (1.2 m along x, 150 deg, T = 6 s) from an initial
error of 17.2 deg / 5.7 cm (arm joints offset from the configuration of Figure 6). Columns:
(a) high gains K1 = K2 = 100 I, KD = 20 I (10 rad/s) with the Moore-Penrose pseudoinverse
(W = I) of eq. (20); (b) the same gains with the three base joints weighted x100 in W; (c) tuned
gains 16 I, 16 I, 8 I (4 rad/s) with the heavy base. Rows: (1) the robot at t = 0 and t = T, the
reference end-effector path (dotted), the true one, the base path (solid) and the base path of
the same controller from zero initial error (dashed); (2) the rotational and translational parts
of f_FF and f_PD (unit-inertia wrenches = commanded accelerations, rad/s^2 and m/s^2; log
scale); (3) base speed and yaw rate, with the zero-error run dashed; (4) the effect of the
feedback on the base (distance of the base from its zero-error path, mm) and the end-effector
error (mm). The end-effector errors of (a) and (b) agree to a few micrometres (the dynamic
pull-back makes the end effector the rigid body of Prop. 3 whatever W; what remains is the error
of holding the torque over 1 ms): the weights move the correction from the base to the arm
without touching the end effector, while the gains set the end effector's reaction.
"""

FIGURES = {
    "fig10_ff_pd.png": (
        "Feedforward and PD controls from an initial error, three columns: (a) high gains, Moore- "
        "Penrose pull-back; (b) the same gains, base weighted x100; (c) tuned gains, heavy base. "
        "Look for: row 2, the PD wrench dominating at first, then the feedforward alone; row 3, "
        "the abrupt base reaction of (a) (peak acceleration in the title) against its zero-error "
        "run (dashed), much smaller in (b) and (c); row 4, the base's distance from its zero- "
        "error path shrinking from (a) to (c) while the end-effector error of (a) and (b) is the "
        "same."),
}


STEM = "fig10_ff_pd"
_PER_CASE = {
    "time_to_1pct_translation_error_s": ("time until the position error is 1 % of its initial "
                                         "value", "s"),
    "error_at_0.5s_mm": ("position error at t = 0.5 s", "mm"),
    "final_error_mm": ("final position error", "mm"),
    "final_error_deg": ("final rotation error", "deg"),
    "peak_f_pd_rot": ("peak |f_PD| rotation part", "rad/s^2"),
    "peak_f_pd_trans": ("peak |f_PD| translation part", "m/s^2"),
    "peak_f_ff_trans": ("peak |f_FF| translation part", "m/s^2"),
    "peak_base_speed": ("peak base speed", "m/s"),
    "peak_base_speed_zero_error": ("peak base speed, from zero initial error", "m/s"),
    "peak_base_acceleration": ("peak base acceleration", "m/s^2"),
    "peak_base_acceleration_zero_error": ("peak base acceleration, from zero initial error",
                                          "m/s^2"),
    "peak_yaw_rate": ("peak base yaw rate", "rad/s"),
    "max_base_deviation_from_zero_error_mm": ("largest distance of the base from its "
                                              "zero-error path", "mm"),
    "max_base_speed_deviation": ("largest difference of the base velocity from the zero-error "
                                 "run", "m/s"),
    "base_travel_m": ("length of the base path", "m"),
    "peak_base_force_N": ("peak base force |(tau_x, tau_y)|", "N"),
    "peak_arm_torque_Nm": ("peak arm joint torque", "N m"),
}
NUMBERS = {
    **{f"{c.key}_{k}": (f"{c.label}: {label}", unit) for c in cases.FIG10_CASES
       for k, (label, unit) in _PER_CASE.items()},
    "ee_error_difference_high_vs_heavy_base_mm": ("largest difference of the position errors "
                                                  "of (a) and (b)", "mm"),
    "ee_error_difference_high_vs_heavy_base_deg": ("largest difference of the rotation errors "
                                                   "of (a) and (b)", "deg"),
    "duration_s": ("simulated time", "s"),
}
CLAIMS = [
    Claim("high gains recover the error promptly", 'the error is recovered "very promptly" '
          "(Figure 10)", key=f"{STEM}_high_time_to_1pct_translation_error_s", at_most=1.0),
    Claim("... with an abrupt movement of the base", '"an abrupt movement of the end-effector '
          'that propagates down to the platform"', key=f"{STEM}_high_peak_base_acceleration",
          per=f"{STEM}_high_peak_base_acceleration_zero_error", at_least=3.0),
    Claim("weighting the base in the pseudoinverse reduces the feedback's effect on it",
          'its effect on the base can be "independently reduced" by the weights of the '
          "pseudoinversion", key=f"{STEM}_high_heavy_base_max_base_deviation_from_zero_error_mm",
          per=f"{STEM}_high_max_base_deviation_from_zero_error_mm", at_most=0.33),
    Claim("... without changing the end effector's error", "(ours: the dynamically consistent "
          "pull-back makes the end effector the rigid body of Prop. 3 whatever W)",
          key=f"{STEM}_ee_error_difference_high_vs_heavy_base_mm", at_most=0.01),
    Claim("lower gains reduce the reaction on the end effector", 'the reaction "can be reduced '
          'on the end-effector by tuning K1, K2 and KD"',
          key=f"{STEM}_tuned_heavy_base_peak_f_pd_trans", per=f"{STEM}_high_peak_f_pd_trans",
          at_most=0.5),
]
FF, PD = "tab:blue", "tab:red"


def _runs(quick: bool):
    """{case key: (run from the initial error, run from zero error)}."""
    out = {}
    for case in cases.FIG10_CASES:
        kw = dict(gains=case.sim_gains(), weighting=case.weighting, quick=quick)
        out[case.key] = (cases.run("fig2", cases.WORKSPACE, **kw),
                         cases.run("fig2", cases.WORKSPACE, initial_error=np.zeros(9), **kw))
    return out


def _base_speed(res):
    return np.linalg.norm(res.dq[:, :2], axis=1), res.dq[:, 2]


def _numbers(case, res, nominal) -> dict:
    t = res.times
    speed, yaw_rate = _base_speed(res)
    nom_speed, _ = _base_speed(nominal)
    acc = np.linalg.norm(np.diff(res.dq[:, :2], axis=0), axis=1) / res.dt
    nom_acc = np.linalg.norm(np.diff(nominal.dq[:, :2], axis=0), axis=1) / res.dt
    dev = np.linalg.norm(res.q[:, :2] - nominal.q[:, :2], axis=1)
    e = res.pose_error_translation
    below = np.nonzero(e <= 0.01 * e[0])[0]
    k = case.key
    return {
        f"{k}_time_to_1pct_translation_error_s": float(t[below[0]]) if below.size else None,
        f"{k}_error_at_0.5s_mm": float(1e3 * e[int(round(0.5 / res.dt))]),
        f"{k}_final_error_mm": float(1e3 * e[-1]),
        f"{k}_final_error_deg": float(np.degrees(res.pose_error_angle[-1])),
        f"{k}_peak_f_pd_rot": float(np.linalg.norm(res.f_pd[:, :3], axis=1).max()),
        f"{k}_peak_f_pd_trans": float(np.linalg.norm(res.f_pd[:, 3:], axis=1).max()),
        f"{k}_peak_f_ff_trans": float(np.linalg.norm(res.f_ff[:, 3:], axis=1).max()),
        f"{k}_peak_base_speed": float(speed.max()),
        f"{k}_peak_base_speed_zero_error": float(nom_speed.max()),
        f"{k}_peak_base_acceleration": float(acc.max()),
        f"{k}_peak_base_acceleration_zero_error": float(nom_acc.max()),
        f"{k}_peak_yaw_rate": float(np.abs(yaw_rate).max()),
        f"{k}_max_base_deviation_from_zero_error_mm": float(1e3 * dev.max()),
        f"{k}_max_base_speed_deviation": float(np.linalg.norm(
            res.dq[:, :2] - nominal.dq[:, :2], axis=1).max()),
        f"{k}_base_travel_m": float(np.linalg.norm(np.diff(res.q[:, :2], axis=0), axis=1).sum()),
        f"{k}_peak_base_force_N": float(np.linalg.norm(res.tau[:, :2], axis=1).max()),
        f"{k}_peak_arm_torque_Nm": float(np.abs(res.tau[:, 3:]).max()),
    }


#: the y axes of rows 2-4 (the units of each curve are in the legend)
YLABELS = {"f": "wrench part norm [rad/s^2, m/s^2]", "v": "base speed [m/s], yaw rate [rad/s]",
           "d": "distance [mm]"}


def make(out: Path, quick: bool = False) -> list[Path]:
    robot = cases.robot()
    runs = _runs(quick)
    ncol = len(cases.FIG10_CASES)
    fig = plt.figure(figsize=(5.2 * ncol, 16.0))
    gs = fig.add_gridspec(4, ncol, height_ratios=(1.5, 1.0, 1.0, 1.0), hspace=0.32, wspace=0.22)
    numbers = {}
    axes = {"f": [], "v": [], "d": []}
    all_pts = np.vstack([np.vstack([r.ee[:, :3, 3], robot_points(robot, r.q[0]),
                                    robot_points(robot, r.q[-1])])
                         for r, _ in runs.values()])
    for j, case in enumerate(cases.FIG10_CASES):
        res, nominal = runs[case.key]
        t = res.times
        numbers.update(_numbers(case, res, nominal))

        ax = fig.add_subplot(gs[0, j], projection="3d")
        draw_robot(ax, res.q[0], robot, color="tab:gray", alpha=0.45, triad_length=0.1)
        draw_robot(ax, res.q[-1], robot, color="tab:blue", alpha=0.9, triad_length=0.1)
        ax.plot(*res.reference[:, :3, 3].T, color="k", ls=":", lw=2.2,
                label="end-effector reference")
        ax.plot(*res.ee[:, :3, 3].T, color="tab:green", lw=1.6, label="end effector")
        zero = np.zeros(len(t))
        ax.plot(res.q[:, 0], res.q[:, 1], zero, color="tab:purple", lw=2.0, label="base")
        ax.plot(nominal.q[:, 0], nominal.q[:, 1], zero, color="0.3", ls="--", lw=1.0,
                label="base, zero initial error")
        equal_3d(ax, all_pts)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        ax.view_init(18, -70)
        ax.set_title(case.label, fontsize=10)
        if j == 0:
            ax.legend(loc="upper left", fontsize=9)

        fx = fig.add_subplot(gs[1, j])
        for w, color, name in ((res.f_ff, FF, "f_FF"), (res.f_pd, PD, "f_PD")):
            fx.semilogy(t[:-1], np.linalg.norm(w[:, :3], axis=1), color=color, lw=1.4,
                        label=f"{name} rotation [rad/s^2]")
            fx.semilogy(t[:-1], np.linalg.norm(w[:, 3:], axis=1), color=color, lw=1.0, ls="--",
                        label=f"{name} translation [m/s^2]")
        fx.set_title("(2) feedforward and PD wrenches (norms of the parts)", fontsize=9)
        axes["f"].append(fx)

        vx = fig.add_subplot(gs[2, j])
        speed, yaw_rate = _base_speed(res)
        nspeed, nyaw = _base_speed(nominal)
        vx.plot(t, speed, color="tab:purple", label="base speed [m/s]")
        vx.plot(t, nspeed, color="tab:purple", ls="--", lw=0.9, label="  zero initial error")
        vx.plot(t, yaw_rate, color="tab:brown", label="base yaw rate [rad/s]")
        vx.plot(t, nyaw, color="tab:brown", ls="--", lw=0.9, label="  zero initial error")
        m = numbers
        vx.set_title(f"(3) base velocity (peak acceleration "
                     f"{m[f'{case.key}_peak_base_acceleration']:.2f} m/s^2;\n"
                     f"{m[f'{case.key}_peak_base_acceleration_zero_error']:.2f} from zero "
                     "initial error)", fontsize=9)
        axes["v"].append(vx)

        dx = fig.add_subplot(gs[3, j])
        dev = np.linalg.norm(res.q[:, :2] - nominal.q[:, :2], axis=1)
        dx.semilogy(t, 1e3 * np.maximum(dev, 1e-9), color="tab:purple",
                    label="base: distance from its zero-error path [mm]")
        dx.semilogy(t, 1e3 * res.pose_error_translation, color="tab:green",
                    label="end-effector error |p - p_r| [mm]")
        dx.set_title(f"(4) feedback's effect on the base (max "
                     f"{m[f'{case.key}_max_base_deviation_from_zero_error_mm']:.1f} mm)\n"
                     "and end-effector error", fontsize=9)
        dx.set_xlabel("t [s]")
        axes["d"].append(dx)

    for key, row in axes.items():
        lo = min(a.get_ylim()[0] for a in row)
        hi = max(a.get_ylim()[1] for a in row)
        if key == "f":
            lo = max(lo, 1e-6)
        if key == "d":
            lo = max(lo, 1e-5)
        for a in row:
            a.set_ylim(lo, hi)
            a.set_xlim(0.0, runs[cases.FIG10_CASES[0].key][0].times[-1])
            a.grid(alpha=0.3, which="major")
        row[0].legend(fontsize=9, loc="lower left" if key == "f" else "best",
                      ncol=2 if key == "f" else 1)
        row[0].set_ylabel(YLABELS[key], fontsize=10)

    a, b = runs["high"][0], runs["high_heavy_base"][0]
    numbers["ee_error_difference_high_vs_heavy_base_mm"] = float(
        1e3 * np.abs(a.pose_error_translation - b.pose_error_translation).max())
    numbers["ee_error_difference_high_vs_heavy_base_deg"] = float(
        np.degrees(np.abs(a.pose_error_angle - b.pose_error_angle).max()))
    numbers["duration_s"] = float(a.times[-1])
    fig.suptitle("Figure 10 - feedforward and PD controls along a Fig. 2-like reference "
                 "(dotted): high gains, heavy base, tuned gains", fontsize=12)
    fig.subplots_adjust(left=0.05, right=0.98, top=0.95, bottom=0.04)
    json_path = out / f"{STEM}.json"
    json_path.write_text(json.dumps({f"{STEM}_{k}": v for k, v in numbers.items()}, indent=1))
    return save(fig, out, STEM) + [json_path]
