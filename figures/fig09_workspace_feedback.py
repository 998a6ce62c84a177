"""Figure 9: reference, true and error trajectory for a workspace feedback controller.

The workspace controller of Prop. 3 (f_FF + f_PD of eqs. 18-19, dynamically consistent pull-back)
on the mobile manipulator, from an initial pose error of 34.8 deg / 11.5 cm, along the Fig. 2-like
reference. Besides the three trajectories, the figure checks why the transport map is needed: the
error gamma_e = gamma_r^-1 gamma is rebuilt from its initial value by integrating
d/dt gamma_e = gamma_e X_e with the transported velocity error X_e = X - Ad_{gamma_e^-1} X_r
(eq. 16), and, for contrast, with the untransported difference X - X_r.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import casadi as ca
import matplotlib.pyplot as plt
import numpy as np

from symse3 import control, se3
from symse3.figures import _control_cases as cases
from symse3.figures._style import equal_3d, save, triad
from symse3.report import Claim

CAPTION = """
Paper: a sketch of the reference curve gamma_r(t), the true end-effector curve gamma(t) and the
right group error gamma_e = gamma_r^-1 gamma of eq. (15), "the pictorial representation of the
group error and of why we need to use the transport map". Ours, measured on the mobile
manipulator: the workspace controller (f_FF + f_PD, eqs. 18-19, tuned gains K1 = K2 = 16 I,
KD = 8 I, dynamically consistent pull-back, W = diag M(q)) from an initial error of 34.8 deg and
11.5 cm (arm joints offset from the configuration of Figure 6) along the Fig. 2-like reference
(1.2 m along x, 150 deg, T = 6 s), 1 kHz. (a) gamma_r (dotted) and gamma (solid) with their frames
at the marked times, joined by grey lines (the error at that time). (b) The error trajectory
gamma_e(t) (position p_e in the reference's frame, frames R_e) converging to the identity (thick
triad at the origin); dashed: the same error rebuilt from gamma_e(0) by integrating
d/dt gamma_e = gamma_e (X - X_r), i.e. without the transport Ad_{gamma_e^-1} of eq. (16): it goes
astray, while the rebuild with X_e = X - Ad_{gamma_e^-1} X_r retraces gamma_e (dotted, on top of
the solid line). (c) Rotation angle and translation of gamma_e and phi of eq. (17) over time (log
scale): exponential convergence. (d) |X_e| and |X - X_r|, and the distance of each rebuilt error
from the true gamma_e.
"""

FIGURES = {
    "fig09_workspace_feedback.png": (
        "The workspace controller (Prop. 3) from an initial error of 35 deg and 11.5 cm. Look "
        "for: (a) the true end-effector curve (solid) joining the reference (dotted); (b) the "
        "right group error gamma_e converging to the identity, its rebuild with the transport of "
        "eq. (16) on top of it, the rebuild without the transport (dashed) going astray; (c) "
        "exponential decay of the error's angle, translation and phi of eq. (17); (d) the rebuild "
        "errors: about 1e-7 with the transport, 1e-1 without."),
}


STEM = "fig09_workspace_feedback"
_REBUILD = "norm of log(gamma_e^-1 rebuilt), (rad, m)"
NUMBERS = {
    "initial_error_deg": ("initial rotation error of gamma_e", "deg"),
    "initial_error_mm": ("initial position error |p - p_r|", "mm"),
    "final_error_deg": ("final rotation error", "deg"),
    "final_error_mm": ("final position error", "mm"),
    "max_error_last_second_deg": ("largest rotation error over the last second", "deg"),
    "max_error_last_second_mm": ("largest position error over the last second", "mm"),
    "phi_ratio_final_initial": ("phi of eq. (17), final / initial", ""),
    "rebuild_with_transport_max_distance": ("largest distance of gamma_e rebuilt with X_e "
                                            "(eq. 16) from gamma_e", _REBUILD),
    "rebuild_without_transport_max_distance": ("largest distance of gamma_e rebuilt with "
                                               "X - X_r (no transport)", _REBUILD),
    "rebuild_without_transport_final_distance": ("final distance of the rebuild without the "
                                                 "transport", _REBUILD),
    "duration_s": ("simulated time", "s"),
    "wall_time_s": ("wall time of the simulation", "s"),
}
CLAIMS = [
    Claim("the position error converges", "the workspace controller makes the group error "
          "gamma_e converge to the identity (Prop. 3, Figure 9)", key=f"{STEM}_final_error_mm",
          per=f"{STEM}_initial_error_mm", at_most=0.01, quick=False),
    Claim("the rotation error converges", "(as above)", key=f"{STEM}_final_error_deg",
          per=f"{STEM}_initial_error_deg", at_most=0.01, quick=False),
    Claim("with the transport Ad(gamma_e^-1), X_e rebuilds gamma_e", "the velocity error needs "
          "the transport map (eq. 16, Figure 9)",
          key=f"{STEM}_rebuild_with_transport_max_distance", at_most=1e-5),
    Claim("without the transport, X - X_r does not", "(as above)",
          key=f"{STEM}_rebuild_without_transport_max_distance", at_least=1e-2),
]
MARKS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5)
WINDOW = 2.5  # s: panel (a) shows the recovery
COLORS = {"reference": "0.15", "true": "tab:blue", "error": "tab:red", "naive": "tab:orange",
          "transported": "tab:green"}


@functools.cache
def _signals(robot, n: int) -> ca.Function:
    """(q, dq, g_r, X_r) -> (X, X_e, X - X_r), mapped over n samples."""
    q, dq = ca.SX.sym("q", robot.nq), ca.SX.sym("dq", robot.nq)
    gr, Xr = ca.SX.sym("gr", 4, 4), ca.SX.sym("Xr", 6)
    g, X = robot.fk(q), robot.jacobian(q) @ dq
    Xe = control.velocity_error(g, X, gr, Xr)
    f = ca.Function("fig09_signals", [q, dq, gr, Xr], [X, Xe, X - Xr])
    return f.map(n)


@functools.cache
def _rebuild(steps: int) -> ca.Function:
    """Integrate d/dt g = g V from g0 with the twists V at the sample times (midpoint twist,
    g_{k+1} = g_k exp(dt (V_k + V_{k+1}) / 2)): a mapaccum over the steps."""
    g, v0, v1, dt = ca.SX.sym("g", 4, 4), ca.SX.sym("v0", 6), ca.SX.sym("v1", 6), ca.SX.sym("dt")
    step = ca.Function("lie_step", [g, v0, v1, dt], [g @ se3.exp(dt * (v0 + v1) / 2)])
    return step.mapaccum("lie_steps", steps)


def _log_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|log(a^-1 b)| per sample, rotation angle (rad) and translation (m) combined as a norm."""
    f = _distance_function(len(a))
    return np.array(f(np.hstack(a), np.hstack(b))).ravel()


@functools.cache
def _distance_function(n: int) -> ca.Function:
    a, b = ca.SX.sym("a", 4, 4), ca.SX.sym("b", 4, 4)
    return ca.Function("dist", [a, b], [ca.norm_2(se3.log(se3.compose(se3.inv(a), b)))]).map(n)


def _errors(res, curve):
    """The error signals of the run (see module docstring)."""
    robot, n = cases.robot(), len(res.times)
    Xr = curve.twist(res.times)
    X, Xe, Xnaive = (np.array(v).T for v in _signals(robot, n)(
        res.q.T, res.dq.T, np.hstack(res.reference), Xr.T))
    Re = np.einsum("kji,kjl->kil", res.reference[:, :3, :3], res.ee[:, :3, :3])
    pe = np.einsum("kji,kj->ki", res.reference[:, :3, :3], res.ee[:, :3, 3] -
                   res.reference[:, :3, 3])
    ge = np.zeros((n, 4, 4))
    ge[:, :3, :3], ge[:, :3, 3], ge[:, 3, 3] = Re, pe, 1.0
    rebuilt = {}
    for key, V in (("transported", Xe), ("naive", Xnaive)):
        out = np.array(_rebuild(n - 1)(ge[0], V[:-1].T, V[1:].T, res.dt))
        rebuilt[key] = np.concatenate([ge[:1], out.reshape(4, n - 1, 4).transpose(1, 0, 2)])
    return X, Xr, Xe, Xnaive, ge, rebuilt


def _marks(times, quick):
    end = times[-1]
    marks = [t for t in MARKS if t <= end + 1e-9] if not quick else list(np.linspace(0, end, 6))
    return [int(round(t / (times[1] - times[0]))) for t in marks]


def make(out: Path, quick: bool = False) -> list[Path]:
    curve = cases.reference("fig2")
    res = cases.run("fig2", cases.WORKSPACE, initial_error=cases.FIG9_INITIAL_ERROR, quick=quick)
    X, Xr, Xe, Xnaive, ge, rebuilt = _errors(res, curve)
    t = res.times
    idx = _marks(t, quick)

    fig = plt.figure(figsize=(14.0, 10.0))
    gs = fig.add_gridspec(2, 2, height_ratios=(1.25, 1.0), hspace=0.28, wspace=0.15)

    # (a) reference and true paths with frames
    ax = fig.add_subplot(gs[0, 0], projection="3d")
    win = t <= WINDOW + 1e-9
    pr, p = res.reference[win, :3, 3], res.ee[win, :3, 3]
    ax.plot(*pr.T, color=COLORS["reference"], ls=":", lw=2.0, label="reference gamma_r(t)")
    ax.plot(*p.T, color=COLORS["true"], lw=2.0, label="true gamma(t)")
    for k in idx:
        triad(ax, res.reference[k], length=0.06)
        triad(ax, res.ee[k], length=0.06, alpha=0.45)
        ax.plot(*np.array([pr[k], p[k]]).T, color="0.5", lw=0.9)
        ax.text(*(pr[k] + [0, 0, 0.03]), f"{t[k]:g}", fontsize=7, color="0.3")
    ax.scatter(*p[0], color=COLORS["true"], s=25, depthshade=False)
    equal_3d(ax, np.vstack([pr, p]))
    ax.view_init(40, 100)  # about normal to the path and the initial error
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"(a) reference and true end-effector trajectories, first {WINDOW:g} s (frames "
                 "at the\n marked times [s]; reference frames opaque, true frames faded; grey: "
                 "the error)",
                 fontsize=10)

    # (b) the error trajectory gamma_e and its rebuilds
    bx = fig.add_subplot(gs[0, 1], projection="3d")
    pe = ge[:, :3, 3]
    bx.plot(*pe.T, color=COLORS["error"], lw=2.0, label="gamma_e(t) = gamma_r^-1 gamma")
    bx.plot(*rebuilt["transported"][:, :3, 3].T, color=COLORS["transported"], ls=":", lw=2.5,
            label="rebuilt with X_e = X - Ad(gamma_e^-1) X_r  (eq. 16)")
    bx.plot(*rebuilt["naive"][:, :3, 3].T, color=COLORS["naive"], ls="--", lw=1.6,
            label="rebuilt with X - X_r  (no transport), to t = T")
    for k in idx:
        triad(bx, ge[k], length=0.03)
    end = rebuilt["naive"][-1]
    triad(bx, end, length=0.03, alpha=0.6)
    bx.scatter(*end[:3, 3], color=COLORS["naive"], s=25, depthshade=False)
    bx.text(*(end[:3, 3] + [0, 0, 0.01]), f"t = {t[-1]:g} s", fontsize=8, color=COLORS["naive"])
    triad(bx, np.eye(4), length=0.05)
    bx.scatter(0, 0, 0, color="k", s=30, depthshade=False)
    bx.text(0, 0, -0.012, "identity", fontsize=8)
    equal_3d(bx, np.vstack([pe, rebuilt["naive"][:, :3, 3], np.zeros((1, 3))]))
    bx.view_init(24, -60)
    bx.set_xlabel("p_e,x [m]")
    bx.set_ylabel("p_e,y [m]")
    bx.set_zlabel("p_e,z [m]")
    bx.legend(loc="upper left", fontsize=8)
    bx.set_title("(b) error trajectory gamma_e(t) (frames R_e at the marked times) and its "
                 "rebuild\n from gamma_e(0) by integrating d/dt gamma_e = gamma_e V, t in [0, T]",
                 fontsize=10)

    # (c) error magnitudes
    cx = fig.add_subplot(gs[1, 0])
    cx.semilogy(t, np.degrees(res.pose_error_angle), color=COLORS["error"],
                label="rotation angle of gamma_e [deg]")
    cx.semilogy(t, 1e3 * res.pose_error_translation, color=COLORS["true"],
                label="|p_e| = |p - p_r| [mm]")
    cx.semilogy(t, res.phi, color="0.3", ls="--", label="phi of eq. (17)")
    cx.set_xlabel("t [s]")
    cx.set_xlim(t[0], t[-1])
    cx.grid(alpha=0.3, which="both")
    cx.legend(fontsize=8)
    cx.set_title("(c) size of the error gamma_e(t)", fontsize=10)

    # (d) velocity errors and the rebuilds' distance from gamma_e
    dx = fig.add_subplot(gs[1, 1])
    dx.semilogy(t, np.linalg.norm(Xe, axis=1), color=COLORS["transported"],
                label="|X_e| = |X - Ad(gamma_e^-1) X_r|")
    dx.semilogy(t, np.linalg.norm(Xnaive, axis=1), color=COLORS["naive"], label="|X - X_r|")
    dist = {k: _log_distance(ge, v) for k, v in rebuilt.items()}
    dx.semilogy(t[1:], dist["transported"][1:], color=COLORS["transported"], ls=":", lw=2.0,
                label="distance |log(gamma_e^-1 rebuilt)|, with X_e")
    dx.semilogy(t[1:], dist["naive"][1:], color=COLORS["naive"], ls="--",
                label="distance |log(gamma_e^-1 rebuilt)|, with X - X_r")
    dx.set_xlabel("t [s]")
    dx.set_xlim(t[0], t[-1])
    dx.set_ylim(1e-9, None)
    dx.grid(alpha=0.3, which="both")
    dx.legend(fontsize=8)
    dx.set_title("(d) velocity errors [norm of (rad/s, m/s)] and rebuild errors", fontsize=10)

    fig.suptitle("Figure 9 - reference, true and error trajectory, workspace feedback controller "
                 "(mobile manipulator)", fontsize=12)
    fig.subplots_adjust(left=0.03, right=0.98, top=0.91, bottom=0.06)

    tail = t >= t[-1] - 1.0
    numbers = {
        f"{STEM}_initial_error_deg": float(np.degrees(res.pose_error_angle[0])),
        f"{STEM}_initial_error_mm": float(1e3 * res.pose_error_translation[0]),
        f"{STEM}_final_error_deg": float(np.degrees(res.pose_error_angle[-1])),
        f"{STEM}_final_error_mm": float(1e3 * res.pose_error_translation[-1]),
        f"{STEM}_max_error_last_second_deg": float(np.degrees(res.pose_error_angle[tail].max())),
        f"{STEM}_max_error_last_second_mm": float(1e3 * res.pose_error_translation[tail].max()),
        f"{STEM}_phi_ratio_final_initial": float(res.phi[-1] / res.phi[0]),
        f"{STEM}_rebuild_with_transport_max_distance": float(dist["transported"].max()),
        f"{STEM}_rebuild_without_transport_max_distance": float(dist["naive"].max()),
        f"{STEM}_rebuild_without_transport_final_distance": float(dist["naive"][-1]),
        f"{STEM}_duration_s": float(t[-1]),
        f"{STEM}_wall_time_s": float(res.wall_time),
    }
    json_path = out / f"{STEM}.json"
    json_path.write_text(json.dumps(numbers, indent=1))
    return save(fig, out, STEM) + [json_path]
