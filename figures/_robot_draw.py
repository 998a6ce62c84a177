"""Drawing the mobile manipulator, and the nominal motion of Figures 6-8 (paper Section 6.2.4).

The base is drawn as the cylinder of the model's assumed inertia (``parameters.BASE_RADIUS``,
``BASE_HEIGHT``) with a heading mark; the arm as thick segments through the joint origins
(``symse3.robot.algorithms.link_poses``), ending at the end-effector frame. The nominal example
(:data:`INITIAL_Q`, :func:`boundary_data`, :func:`nominal_motion`) is shared by Figures 6-8.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
from PIL import Image

from symse3 import casteljau, ik, se3, so3
from symse3.figures._style import equal_3d, save, triad
from symse3.report import Claim
from symse3.robot import algorithms, mobile_manipulator, parameters

#: Initial joints of Figure 6: base at the origin, upper arm raised 34 deg, elbow bent (forearm
#: about 80 deg from the upper arm), wrist bent 57 deg: away from the elbow, wrist and shoulder
#: singularities (condition number 1.48 of the normalised Jacobian, symse3.ik; about 1.43 is
#: the best over the arm's joints).
INITIAL_Q = np.array([0.0, 0.0, 0.0, 0.0, 0.6, -3.0, 0.3, 1.0, 0.2])

#: Duration (s) and sampling period (s) of the nominal motion.
DURATION = 6.0
DT = 0.01
DT_QUICK = 0.03
#: "A similar example to Figure 2": the translation and both translational boundary velocities
#: along world x, plus a large rotation (150 deg, as in Figure 2). Translation (m), rotation
#: vector (world frame, rad), spatial position velocities (m/s) and body angular velocities
#: (rad/s) at both ends. The rotation axis is one for which the wrist stays clear of its
#: singularity and of the joint limits along both curves (checked: no damping, no limit
#: violation; other axes, e.g. (0, 1, 1), drive wrist joint 4 past its limit).
TRANSLATION = np.array([1.2, 0.0, 0.0])
ROTATION = np.radians(150.0) * np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)
PDOT0 = np.array([0.25, 0.0, 0.0])
PDOTF = np.array([0.2, 0.0, 0.0])
OMEGA0 = np.array([0.0, 0.0, 0.15])
OMEGAF = np.array([0.15, 0.0, 0.0])
#: IK settings of Figures 7-8: condition number as secondary objective (Section 6.2.4).
IK_OPTIONS = {"objective": "condition", "k0": 2.0}

COLORS = {"double_geodesic": "tab:purple", "screw": "tab:orange"}
LABELS = {"double_geodesic": "double geodesic", "screw": "Ad-invariant (screw)"}


def boundary_data(robot=None):
    """(g0, X0, gf, Xf, T): g0 = fk(INITIAL_Q); gf translated by TRANSLATION and rotated by
    ROTATION (world frame); body twists from the spatial velocities."""
    robot = robot or mobile_manipulator()
    g0 = robot.fk(INITIAL_Q)
    Rf = so3.exp(ROTATION) @ g0[:3, :3]
    gf = se3.pose(Rf, g0[:3, 3] + TRANSLATION)
    X0 = np.concatenate([OMEGA0, g0[:3, :3].T @ PDOT0])
    Xf = np.concatenate([OMEGAF, Rf.T @ PDOTF])
    return g0, X0, gf, Xf, DURATION


@functools.cache
def nominal_motion(structure: str, quick: bool = False, objective: str | None = "condition"):
    """The IK result (symse3.ik.track) along the De Casteljau curve of the given structure."""
    robot = mobile_manipulator()
    g0, X0, gf, Xf, T = boundary_data(robot)
    curve = casteljau.cubic(g0, X0, gf, Xf, structure, T)
    options = dict(IK_OPTIONS, objective=objective)
    return ik.track(robot, curve, INITIAL_Q, DT_QUICK if quick else DT, **options)


@functools.cache
def _frames_function(robot) -> ca.Function:
    q = ca.SX.sym("q", robot.nq)
    return ca.Function("frames", [q], [ca.vertcat(*algorithms.link_poses(robot.chain, q)),
                                       robot.fk(q)])


def joint_frames(robot, q) -> tuple[np.ndarray, np.ndarray]:
    """(link frames (nq, 4, 4) after each joint's motion, end-effector pose (4, 4))."""
    frames, ee = _frames_function(robot)(np.asarray(q, dtype=float))
    return np.array(frames).reshape(robot.nq, 4, 4), np.array(ee)


def arm_points(robot, q) -> np.ndarray:
    """The arm's polyline: deck mount, shoulder, elbow, forearm offset, wrist, end effector."""
    frames, ee = joint_frames(robot, q)
    pts = [frames[i, :3, 3] for i in range(3, robot.nq)] + [ee[:3, 3]]
    keep = [pts[0]]
    for p in pts[1:]:  # coincident origins (the wrist joints) drawn once
        if np.linalg.norm(p - keep[-1]) > 1e-9:
            keep.append(p)
    return np.array(keep)


def draw_base(ax, g_base: np.ndarray, color="0.55", alpha=0.35, radius=parameters.BASE_RADIUS,
              height=parameters.BASE_HEIGHT) -> None:
    """The base as a cylinder at pose g_base (floor frame), with a heading mark on the deck."""
    th = np.linspace(0.0, 2 * np.pi, 33)
    c, s = radius * np.cos(th), radius * np.sin(th)
    R, p = g_base[:3, :3], g_base[:3, 3]
    for z in (0.0, height):
        ring = (R @ np.vstack([c, s, np.full_like(th, z)])).T + p
        ax.plot(*ring.T, color=color, lw=0.8, alpha=min(1.0, 2 * alpha))
    X = np.vstack([c, c])
    Y = np.vstack([s, s])
    Z = np.vstack([np.zeros_like(th), np.full_like(th, height)])
    P = np.einsum("ij,jkl->ikl", R, np.stack([X, Y, Z])) + p[:, None, None]
    ax.plot_surface(*P, color=color, alpha=alpha, linewidth=0, shade=True)
    head = np.array([[0.0, 0.0, height], [radius, 0.0, height]]) @ R.T + p
    ax.plot(*head.T, color="k", lw=1.2, alpha=min(1.0, 2 * alpha))


def draw_robot(ax, q, robot=None, color="tab:blue", alpha=1.0, base=True, triad_length=0.12,
               lw=4.0) -> None:
    """The whole robot at joints q: base cylinder, arm links, joints, end-effector triad."""
    robot = robot or mobile_manipulator()
    frames, ee = joint_frames(robot, q)
    if base:
        draw_base(ax, frames[2], alpha=0.3 * alpha)
    pts = arm_points(robot, q)
    ax.plot(*pts.T, color=color, lw=lw, alpha=alpha, solid_capstyle="round")
    ax.scatter(*pts[:-1].T, color="k", s=10 * alpha, alpha=alpha, depthshade=False)
    if triad_length:
        triad(ax, ee, length=triad_length, alpha=alpha)


def robot_points(robot, q) -> np.ndarray:
    """Points bounding the drawn robot (for equal_3d): arm polyline and base outline."""
    frames, _ = joint_frames(robot, q)
    p = frames[2, :3, 3]
    r, h = parameters.BASE_RADIUS, parameters.BASE_HEIGHT
    box = p + np.array([[-r, -r, 0.0], [r, r, h]])
    return np.vstack([arm_points(robot, q), box])


def _snapshot_indices(n: int, count: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, count).round().astype(int))


def _scene(ax, robot, res, structure, snapshots, view=(16, -72)) -> np.ndarray:
    """Reference EE path, base path on the floor and robot snapshots; returns the drawn points."""
    ee = res.reference[:, :3, 3]
    ax.plot(*ee.T, color=COLORS[structure], lw=2.5, label="end-effector reference path",
            zorder=10)
    base = np.column_stack([res.q[:, :2], np.zeros(len(res.q))])
    ax.plot(*base.T, color="k", lw=1.5, label="base path (floor)")
    cmap = plt.get_cmap("viridis")
    pts = [ee, base]
    for j, k in enumerate(snapshots):
        frac = j / max(len(snapshots) - 1, 1)
        draw_robot(ax, res.q[k], robot, color=cmap(0.9 * frac), alpha=0.35 + 0.65 * frac,
                   triad_length=0.15)
        pts.append(robot_points(robot, res.q[k]))
    ax.view_init(*view)
    return np.vstack(pts)


#: how the report shows the numbers of :func:`nominal_figure` (Figures 7-8)
NOMINAL_NUMBERS = {
    "max_pose_error_angle": ("largest end-effector rotation error along the path", "rad"),
    "max_pose_error_translation": ("largest end-effector position error along the path", "m"),
    "max_condition_with_objective": ("largest condition number, with the objective", ""),
    "max_condition_without_objective": ("largest condition number, without (k0 = 0)", ""),
    "mean_condition_with_objective": ("mean condition number, with the objective", ""),
    "mean_condition_without_objective": ("mean condition number, without (k0 = 0)", ""),
    "max_base_gap_between_structures": ("largest distance between the base paths of the two "
                                        "metrics", "m"),
    "base_travel": ("length of the base path", "m"),
    "damped_samples": ("samples where the IK needed damping", ""),
    "limit_violation": ("largest joint-limit violation", "rad or m"),
    "max_abs_tau": ("peak |torque| per joint (base x, y, yaw, arm 1-6)", "N, N m"),
}


def nominal_claims(stem: str, figure: str) -> list[Claim]:
    """What Figures 7 and 8 reproduce: the IK of eq. (26) tracks the curve within the limits,
    and the condition-number objective lowers the condition number."""
    return [
        Claim("the whole robot tracks the end-effector curve", f"nominal motion along the "
              f"De Casteljau curve by the IK of eq. (26) ({figure})",
              key=f"{stem}_max_pose_error_translation", at_most=1e-6),
        Claim("the condition-number objective lowers the worst condition number by 5 % or more",
              "condition number as the secondary objective of the redundancy resolution",
              key=f"{stem}_max_condition_with_objective",
              per=f"{stem}_max_condition_without_objective", at_most=0.95),
        Claim("no joint leaves its limits", "(ours: the shipped model's joint limits)",
              key=f"{stem}_limit_violation", at_most=0.0),
    ]


def nominal_figure(structure: str, out: Path, stem: str, title: str,
                   quick: bool = False) -> list[Path]:
    """Figures 7-8: the nominal motion of the whole robot along the De Casteljau curve of one
    structure (condition number as secondary objective), compared with the other structure."""
    robot = mobile_manipulator()
    other = "screw" if structure == "double_geodesic" else "double_geodesic"
    res, res_other = nominal_motion(structure, quick), nominal_motion(other, quick)
    plain = nominal_motion(structure, quick, objective=None)
    fig = plt.figure(figsize=(14.0, 8.6))
    gs = fig.add_gridspec(3, 2, width_ratios=(1.45, 1.0), hspace=0.45, wspace=0.12)
    ax = fig.add_subplot(gs[:, 0], projection="3d")
    snaps = _snapshot_indices(len(res.times), 5)
    pts = _scene(ax, robot, res, structure, snaps)
    equal_3d(ax, pts)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"(a) {LABELS[structure]}: snapshots at t = 0, T/4, ..., T (dark to light)",
                 fontsize=10)

    top = fig.add_subplot(gs[0, 1])
    for s, r, ls in ((structure, res, "-"), (other, res_other, "--")):
        top.plot(*r.q[:, :2].T, color=COLORS[s], ls=ls, lw=2.0, label=f"base, {LABELS[s]}")
        top.plot(*r.reference[:, :2, 3].T, color=COLORS[s], ls=ls, lw=0.9, alpha=0.6,
                 label=f"end effector, {LABELS[s]}")
    for k in snaps:
        frames, _ = joint_frames(robot, res.q[k])
        th = np.linspace(0, 2 * np.pi, 49)
        r0 = parameters.BASE_RADIUS
        top.plot(res.q[k, 0] + r0 * np.cos(th), res.q[k, 1] + r0 * np.sin(th), color="0.6",
                 lw=0.6)
        head = frames[2, :2, 0] * r0
        top.plot([res.q[k, 0], res.q[k, 0] + head[0]], [res.q[k, 1], res.q[k, 1] + head[1]],
                 color="0.4", lw=0.8)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    gap = float(np.linalg.norm(res.q[:, :2] - res_other.q[:, :2], axis=1).max())
    top.set_title(f"(b) top view: base and end-effector paths (largest base gap {100 * gap:.1f}"
                  " cm)", fontsize=10)
    top.legend(fontsize=7, loc="best")

    mid = fig.add_subplot(gs[1, 1])
    for s, r, ls in ((structure, res, "-"), (other, res_other, "--")):
        mid.plot(r.times, 100 * r.q[:, 1], color=COLORS[s], ls=ls, lw=2.0,
                 label=f"base y [cm], {LABELS[s]}")
        mid.plot(r.times, np.degrees(r.q[:, 2]), color=COLORS[s], ls=ls, lw=0.9, alpha=0.6,
                 label=f"base yaw [deg], {LABELS[s]}")
    mid.set_xlabel("t [s]")
    mid.set_title("(c) base y (thick, cm) and yaw (thin, deg)", fontsize=10)
    mid.legend(fontsize=7, ncol=1, loc="lower left")

    low = fig.add_subplot(gs[2, 1])
    low.plot(res.times, res.condition, color=COLORS[structure], label="with the objective")
    low.plot(plain.times, plain.condition, color=COLORS[structure], ls=":",
             label="without (k0 = 0)")
    low.set_xlabel("t [s]")
    low.set_title("(d) condition number of the normalised Jacobian", fontsize=10)
    low.legend(fontsize=8)
    fig.suptitle(title + f"\npose error along the path: {res.pose_error_angle.max():.1e} rad, "
                 f"{res.pose_error_translation.max():.1e} m (RK4, feedback K = 1, dt = "
                 f"{res.times[1] - res.times[0]:g} s)", fontsize=11)
    fig.subplots_adjust(left=0.0, right=0.98, top=0.9, bottom=0.06)
    numbers = {
        f"{stem}_max_pose_error_angle": float(res.pose_error_angle.max()),
        f"{stem}_max_pose_error_translation": float(res.pose_error_translation.max()),
        f"{stem}_max_condition_with_objective": float(res.condition.max()),
        f"{stem}_max_condition_without_objective": float(plain.condition.max()),
        f"{stem}_mean_condition_with_objective": float(res.condition.mean()),
        f"{stem}_mean_condition_without_objective": float(plain.condition.mean()),
        f"{stem}_max_base_gap_between_structures": gap,
        f"{stem}_base_travel": float(np.linalg.norm(np.diff(res.q[:, :2], axis=0),
                                                    axis=1).sum()),
        f"{stem}_damped_samples": int(res.damped.sum()),
        f"{stem}_limit_violation": res.limit_violation,
        f"{stem}_max_abs_tau": np.abs(res.tau).max(axis=0).round(2).tolist(),
    }
    json_path = out / f"{stem}.json"
    json_path.write_text(json.dumps(numbers, indent=1))
    return save(fig, out, stem) + [json_path]


def replay_nominal(structure: str, out: Path, stem: str, quick: bool = False) -> Path:
    """The nominal motion as an offline interactive 3D replay (symse3.replay): the robot, the
    end-effector reference, its end as the goal."""
    from symse3 import replay

    res = nominal_motion(structure, quick)
    return replay.replay(mobile_manipulator(), res.times, res.q, out / f"{stem}_replay.html",
                         reference=res.reference, goal=res.reference[-1],
                         title=f"Figure {7 if structure == 'double_geodesic' else 8}: nominal "
                         f"motion ({LABELS[structure]}), an interactive replay")


def animate(structure: str, out: Path, stem: str, frames: int = 40, quick: bool = False,
            dpi: int = 80) -> Path:
    """A GIF of the nominal motion, ``frames`` frames at 8 per second, each drawn once (a
    FuncAnimation saved through PillowWriter draws every frame three times: 12 s of the 15 s
    of Figure 7's step)."""
    robot = mobile_manipulator()
    res = nominal_motion(structure, quick)
    idx = _snapshot_indices(len(res.times), frames)
    fig = plt.figure(figsize=(4.8, 4.4))
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.94)
    bounds = np.vstack([_scene_bounds(robot, res, k) for k in idx])

    def draw(j):
        ax.cla()
        k = idx[j]
        ax.plot(*res.reference[:, :3, 3].T, color=COLORS[structure], lw=1.5)
        ax.plot(res.q[: k + 1, 0], res.q[: k + 1, 1], np.zeros(k + 1), color="k", lw=1.2)
        draw_robot(ax, res.q[k], robot, color="tab:blue", triad_length=0.15)
        equal_3d(ax, bounds)
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.set_zlabel("")
        ax.tick_params(labelsize=6)
        ax.view_init(16, -72)
        ax.set_title(f"Figure 7 motion ({LABELS[structure]}), t = {res.times[k]:.2f} s",
                     fontsize=9)

    fig.set_dpi(dpi)
    images = []
    for j in range(len(idx)):
        draw(j)
        fig.canvas.draw()
        images.append(Image.fromarray(np.array(fig.canvas.buffer_rgba())))  # a copy
    plt.close(fig)
    path = out / f"{stem}.gif"
    images[0].save(path, save_all=True, append_images=images[1:], duration=125, loop=0)
    return path


def _scene_bounds(robot, res, k) -> np.ndarray:
    return np.vstack([robot_points(robot, res.q[k]), res.reference[:, :3, 3]])
