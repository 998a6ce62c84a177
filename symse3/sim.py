"""The closed-loop simulator of the paper's controllers on a robot (Sections 4-6.3):
:func:`simulate`.

Each step of the loop is one ``casadi.Function`` of :mod:`symse3.sim_step` (the controller at
the start of the step, the robot's forward dynamics integrated over it by RK4, the paper's
disturbances and the plant's limits), and a whole run one ``mapaccum`` of it generated to C
and called once from Python. This module gives the front door: the paper's setting
(:func:`paper_reference`, :data:`PAPER_Q0`), the reference tables the run reads
(:func:`reference_table`), the simulation itself and its :class:`SimResult`. The names of
:mod:`symse3.sim_step` (``Gains``, ``Disturbances``, ``step_function``, ``compiled_run``...) are
importable from here too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from symse3 import casteljau, control, ik, limits, se3, sim_run, so3
from symse3._dual import check_real
from symse3.casteljau import Curve, SampledCurve
from symse3.codegen import CFunction
from symse3.limits import NO_PLANT_LIMITS, PlantLimits
from symse3.sim_step import (
    CONTROLLERS,
    HOLDS,
    POSTURES,
    Disturbances,
    Gains,
    _check_structure,
    _size,
    compiled_run,
    controller_function,
    observation_function,
    pack_parameters,
    packing_functions,
    parameter_layout,
    reference_layout,
    run_function,
    state_layout,
    step_function,
)

__all__ = ["CONTROLLERS", "POSTURES", "PLANTS", "PlantLimits", "NO_PLANT_LIMITS",
           "controller_function", "HOLDS", "REFERENCE_MODES", "PAPER_Q0", "PAPER_INITIAL_ERROR",
           "Gains", "Disturbances", "SimResult", "CFunction", "paper_reference",
           "parameter_layout", "reference_layout", "state_layout", "pack_parameters",
           "packing_functions", "step_function", "observation_function", "run_function",
           "compiled_run", "reference_table", "simulate"]

#: The plants :func:`simulate` can close the loop around.
PLANTS = ("symse3", "mujoco")
#: "exact": g_r, X_r, dX_r of the curve at the step times (exact AD); "sampled": the paper's
#: sample and hold (eqs. 24-25): g_r(t_k), the held twist V_k and dX_r = (V_k - V_{k-1}) / dt.
REFERENCE_MODES = ("exact", "sampled")

#: The initial configuration of Figure 6 (symse3 figures): base at the origin, arm bent, clear of
#: singularities and joint limits.
PAPER_Q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.6, -3.0, 0.3, 1.0, 0.2])
#: The default initial error of the paper setting, on the arm joints (rad): the end effector
#: starts 17.2 deg and 5.7 cm away from the reference.
PAPER_INITIAL_ERROR = np.array([0.0, 0.0, 0.0, 0.05, -0.1, 0.1, 0.15, -0.15, 0.15])
# Boundary data of the paper setting (as Figures 7-8, "a similar example to Figure 2"): 1.2 m
# along world x with both translational boundary velocities along x, 150 deg about
# (1, -1, 1)/sqrt 3, T = 6 s, double-geodesic structure (the spline of Figures 7 and 10).
_PAPER_TRANSLATION = np.array([1.2, 0.0, 0.0])
_PAPER_ROTATION = np.radians(150.0) * np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)
_PAPER_PDOT = (np.array([0.25, 0.0, 0.0]), np.array([0.2, 0.0, 0.0]))
_PAPER_OMEGA = (np.array([0.0, 0.0, 0.15]), np.array([0.15, 0.0, 0.0]))
_PAPER_T = 6.0


def paper_reference(robot, structure: str = "double_geodesic", q0=PAPER_Q0) -> Curve:
    """The reference of the paper setting: a De Casteljau cubic "like that of Figure 2" from
    fk(q0) (1.2 m along x, 150 deg rotation, T = 6 s; the boundary data of Figures 7-8)."""
    g0 = robot.fk(q0)
    Rf = so3.exp(_PAPER_ROTATION) @ g0[:3, :3]
    gf = se3.pose(Rf, g0[:3, 3] + _PAPER_TRANSLATION)
    X0 = np.concatenate([_PAPER_OMEGA[0], g0[:3, :3].T @ _PAPER_PDOT[0]])
    Xf = np.concatenate([_PAPER_OMEGA[1], Rf.T @ _PAPER_PDOT[1]])
    return casteljau.cubic(g0, X0, gf, Xf, structure, _PAPER_T)


# ---------------------------------------------------------------------------------------------
# reference tables
# ---------------------------------------------------------------------------------------------

def _curve_values(curve: Curve, times: np.ndarray):
    """(poses, twists, accelerations) at times; beyond the curve's end the final pose is held
    (allowed only when the curve ends at rest)."""
    end = curve.t0 + curve.T
    inside = np.minimum(times, end)
    poses, twists, accs = curve.evaluate(inside)  # one evaluation gives all three
    beyond = times > end + 1e-12
    if np.any(beyond):
        if np.abs(curve.twist(end)).max() > 1e-9:
            raise ValueError(f"duration: the reference ends at t = {end} with a nonzero twist; "
                             "it can only be extended (held) if it ends at rest")
        twists[beyond], accs[beyond] = 0.0, 0.0
    return poses, twists, accs


def reference_table(robot, curve, times, mode: str = "exact", joint=None) -> np.ndarray:
    """The reference columns (:func:`reference_layout`) at ``times`` (1-D, uniform for
    "sampled").

    ``mode="exact"``: g_r, X_r, dX_r of the curve (exact, CasADi AD). ``"sampled"``: the
    paper's discretisation (Sections 6.2.2, 6.3): g_r(t_k), the held twist
    ``V_k = log(g_k^-1 g_{k+1}) / dt`` of eq. (24), and the "naive discretisation"
    ``dX_r = (V_k - V_{k-1}) / dt`` (a central difference at t_k, as V_k is the mean twist over
    [t_k, t_k+1]; forward at k = 0; the last column repeats V_{K-1}). ``joint``: optional
    (q_r, dq_r, ddq_r) arrays (len(times), n) for the joint controller.

    Parameters
    ----------
    robot : symse3.robot.Robot
    curve
        The reference curve (a casteljau Curve, or a SampledCurve for "sampled").
    times : (K,) array
        The sample times (uniform for "sampled").
    mode : {"exact", "sampled"}
    joint : tuple of three (K, n) arrays, optional
        The joint reference (q_r, dq_r, ddq_r).

    Returns
    -------
    (16 + 12 + 3 n, K) array
        One column per time: g_r (column-major), X_r, dX_r, then q_r, dq_r, ddq_r (zeros
        without ``joint``).

    Raises
    ------
    ValueError
        An unknown mode, or times that are not uniform for "sampled".

    Examples
    --------
    >>> import numpy as np
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> ref = paper_reference(robot)
    >>> table = reference_table(robot, ref, np.linspace(0.0, ref.T, 7))
    >>> table.shape, bool(np.allclose(table[:16, 0].reshape(4, 4, order="F"), ref.pose(0.0)))
    ((55, 7), True)
    """
    if mode not in REFERENCE_MODES:
        raise ValueError(f"reference_mode: expected one of {REFERENCE_MODES}, got {mode!r}")
    times = np.asarray(times, dtype=float)
    n = robot.nq
    if isinstance(curve, SampledCurve):
        if mode != "sampled":
            raise ValueError("reference: a SampledCurve has no exact derivatives; use "
                             "reference_mode='sampled' (or pass the Curve)")
        m = len(times)
        i0 = int(np.searchsorted(curve.times, times[0] - 1e-9))  # a window of a long run
        if len(curve.times) < i0 + m or not np.allclose(curve.times[i0:i0 + m], times):
            raise ValueError("reference: the SampledCurve's times must start with the "
                             "simulation's step times (same dt, long enough)")
        poses = curve.poses[i0:i0 + m]
        V = np.vstack([curve.twists, curve.twists[-1:]])[i0:i0 + m]
    elif mode == "exact":
        poses, V, A = _curve_values(curve, times)
    else:
        poses, _, _ = _curve_values(curve, times)
        # V_k = log(g_k^-1 g_(k+1)) / dt (eq. 24), one batch for all steps
        V = se3.log(se3.compose(se3.inv(poses[:-1]), poses[1:])) / np.diff(times)[:, None]
        V = np.vstack([V, V[-1:]])
    if isinstance(curve, SampledCurve) or mode == "sampled":
        A = np.zeros_like(V)
        if len(V) > 2:
            A[1:-1] = (V[1:-1] - V[:-2]) / np.diff(times)[:-1, None]
            A[0], A[-1] = A[1], A[-2]
    table = np.zeros((_size(reference_layout(n)), len(times)))
    lay = reference_layout(n)
    table[lay["g_r"][0]] = poses.transpose(0, 2, 1).reshape(len(times), 16).T
    table[lay["X_r"][0]], table[lay["dX_r"][0]] = V.T, A.T
    if joint is not None:
        for key, arr in zip(("q_r", "dq_r", "ddq_r"), joint, strict=True):
            table[lay[key][0]] = np.asarray(arr).T
    return table


# ---------------------------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------------------------

@dataclass
class SimResult:
    """The result of :func:`simulate` on ``times`` (K+1,) = k dt.

    ``q, dq`` (K+1, n): the true joints and rates; ``q_measured`` (K+1, n) what the robot's
    sensors report (drift included); ``tau`` (K, n): the commanded torque, held on
    [t_k, t_k+1) (clipped by the controller's saturation); ``tau_unclipped`` (K, n) the
    controller's torque before clipping; ``tau_applied`` (K, n) the actuators' torque at t_k
    (lag, and saturation when the plant has limits); ``limit_time`` (n): seconds each joint
    spent beyond one of its limits, ``limit_excursion`` (n) its largest excursion beyond it
    (rad or m, 0 if none);
    ``f_ff, f_pd`` (K, 6): the workspace wrenches of eqs. (18), (19) (zero for the joint
    controller); ``pose_error_angle`` (rad), ``pose_error_translation`` (m) and ``phi``
    (K+1,): of gamma_r^-1 gamma (eq. 15) and eq. (17); ``ee``, ``reference`` (K+1, 4, 4): true
    end-effector and reference poses; ``drift`` (K+1, n); with ``record_every`` = k these hold
    every k-th state (and the last) and the steps that start there; ``wall_time``: seconds of
    the calls of the generated run (without building/compiling; with MuJoCo: of the whole loop);
    ``plant`` "symse3" or "mujoco", ``limits`` the plant's :class:`PlantLimits` (or None);
    ``ik``: the IKResult of the joint controller's reference (or None).
    """

    times: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_measured: np.ndarray
    tau: np.ndarray
    tau_applied: np.ndarray
    f_ff: np.ndarray
    f_pd: np.ndarray
    pose_error_angle: np.ndarray
    pose_error_translation: np.ndarray
    phi: np.ndarray
    ee: np.ndarray
    reference: np.ndarray
    drift: np.ndarray
    wall_time: float
    controller: str
    dt: float
    params: np.ndarray
    tau_unclipped: np.ndarray = None
    limit_time: np.ndarray = None
    limit_excursion: np.ndarray = None
    plant: str = "symse3"
    limits: object = None
    ik: object = None

    def replay(self, path, robot=None, **options):
        """This run as an offline interactive 3D replay (:func:`symse3.replay.replay`): the
        robot (by default the one simulated), the reference and executed end-effector paths,
        the reference's end as the goal. ``options``: those of :func:`symse3.replay.replay`.
        Returns the path."""
        from symse3.replay import replay

        robot = getattr(self, "_robot", None) if robot is None else robot
        if robot is None:
            raise ValueError("robot: this result does not know its robot; pass robot=")
        options = {"reference": self.reference, "executed": self.ee, "goal": self.reference[-1],
                   "title": f"{robot.name}: {self.controller} controller, {self.plant} plant",
                   **options}
        return replay(robot, self.times, self.q, path, **options)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return (self.times[-1] - self.times[0]) / self.wall_time

    def summary(self) -> dict[str, float]:
        """Key numbers of the run: final, RMS and max pose error (rad, m; RMS over the sample
        times), peak |tau| over all joints and steps (commanded and before clipping), the largest
        joint-limit excursion (rad or m) and the longest time beyond a limit (s), and the wall
        time (s)."""
        a, t = self.pose_error_angle, self.pose_error_translation
        return {"final_angle": float(a[-1]), "final_translation": float(t[-1]),
                "rms_angle": float(np.sqrt(np.mean(a ** 2))),
                "rms_translation": float(np.sqrt(np.mean(t ** 2))),
                "max_angle": float(a.max()), "max_translation": float(t.max()),
                "peak_torque": float(np.abs(self.tau).max()),
                "peak_unclipped_torque": float(np.abs(self.tau_unclipped).max()),
                "max_limit_excursion": float(self.limit_excursion.max()),
                "max_limit_time": float(self.limit_time.max()), "wall_time": self.wall_time}


def _is_curve(reference) -> bool:
    """A casteljau Curve or SampledCurve, or any curve with ``t0``, ``T``, ``evaluate(t)`` and
    ``twist(t)`` (e.g. the end-effector curve of an optimal joint trajectory, ocp.robot)."""
    return isinstance(reference, (Curve, SampledCurve)) or all(
        hasattr(reference, a) for a in ("t0", "T", "evaluate", "twist"))


def _joint_reference(robot, curve, q_ref0, times, dt, ik_options):
    """(q_r, dq_r, ddq_r) at times from the differential IK (eq. 26) along the curve, the final
    values held (at rest) beyond the curve's end; and the IKResult. A reference that carries its
    own joint trajectory (a ``joints(t) -> (q, dq, ddq)`` method) gives it directly (no IK)."""
    if hasattr(curve, "joints"):
        inside = np.minimum(times, curve.t0 + curve.T)
        q, dq, ddq = curve.joints(inside)
        beyond = times > curve.t0 + curve.T + 1e-12
        dq[beyond], ddq[beyond] = 0.0, 0.0
        return (q, dq, ddq), None
    if isinstance(curve, SampledCurve):
        res = ik.track(robot, curve, q_ref0, None, **(ik_options or {}))
    else:
        res = ik.track(robot, curve, q_ref0, dt, **(ik_options or {}))
    m = len(res.times)
    k = min(m, len(times))
    if not np.allclose(res.times[:k], times[:k], rtol=0, atol=1e-9):
        raise ValueError("dt: the reference's duration must be a multiple of dt for the joint "
                         "controller (the IK samples the curve at its own step times)")
    if m >= len(times):
        return (res.q[:len(times)], res.dq[:len(times)], res.ddq[:len(times)]), res
    pad = len(times) - m
    q = np.vstack([res.q, np.repeat(res.q[-1:], pad, axis=0)])
    zeros = np.zeros((pad, robot.nq))
    return (q, np.vstack([res.dq, zeros]), np.vstack([res.ddq, zeros])), res


def simulate(robot=None, reference=None, controller: str = "workspace-dynamic", q0=None, dq0=None,
             duration=None, dt: float = 1e-3, *, gains: Gains | None = None,
             disturbances: Disturbances | None = None, weighting: str = "inertia_diagonal",
             hold: str = "zoh", reference_mode: str = "exact", q_reference0=None,
             ik_options=None, compiled: bool = True, limits=True,
             limit_handling: control.Limits | None = None, plant: str = "symse3",
             posture: str = "fixed", record_every: int = 1) -> SimResult:
    """Simulate the robot in closed loop with one of the controllers (Sections 4.2, 5, 6.3).

    All parameters default to the paper setting: ``simulate()`` runs it.

    Parameters
    ----------
    robot
        A symse3.robot.Robot; default the mobile manipulator.
    reference
        A casteljau Curve (or a SampledCurve with reference_mode="sampled"), or any
        curve with ``t0``, ``T``, ``evaluate`` and ``twist`` (e.g. ``ocp.RobotMotion.curve``,
        whose ``joints`` then also give the joint controller's reference); default
        :func:`paper_reference` (a De Casteljau cubic like Figure 2's, T = 6 s, from fk of
        :data:`PAPER_Q0`).
    controller
        "workspace-pinv", "workspace-dynamic" or "joint".
    q0, dq0
        Initial true joints and rates. Defaults: ``q_reference0 + PAPER_INITIAL_ERROR``
        for the default reference (an initial error of 17.2 deg and 5.7 cm), and
        ``dq0 = J^#(q0) X_r(0)`` (W = diag(M(q0))): the end effector starts with the reference
        twist (joint controller: dq0 = dq_r(0) of the IK, the same end-effector twist plus the
        IK's self-motion).
    duration
        Seconds (default: the reference's duration; longer only if it ends at rest).
    dt
        The step (controller period and RK4 step), default 1 ms.
    gains, disturbances
        :class:`Gains`, :class:`Disturbances` (defaults: tuned gains, none).
    weighting
        The pseudoinverse weight (symse3.control.WEIGHTINGS), default W = diag(M(q)).
    hold
        "zoh" (controller held over each step) or "continuous" (at every RK4 stage).
    reference_mode
        "exact" or "sampled" (:func:`reference_table`); "continuous" needs "exact".
    q_reference0
        The configuration at the reference's start (the IK's start for the joint
        controller, the default posture); default PAPER_Q0 for the default reference, else q0.
    ik_options
        Options of symse3.ik.track for the joint controller's reference (its
        ``compiled`` defaults to this call's).
    compiled
        Run the generated C (default) or CasADi's virtual machine.
    limits
        The plant's physical limits: True (default; :class:`PlantLimits`: hard stops at the
        joint limits, actuators saturating at the effort limits), False (none: the paper's ideal
        plant), or a :class:`PlantLimits`.
    limit_handling
        The controllers' (symse3.control.Limits: torque saturation, joint-limit
        term in the null space, damped pseudoinverse; default all on; ``Limits.off()``: none).
    posture
        The workspace controllers' null-space posture: "fixed" (``gains.q_nominal``,
        default) or "reference" (the reference's own joints, e.g. those of
        ``ocp.RobotMotion.curve``: the redundancy follows them, with their rates and
        accelerations fed forward in the null space, and dq0 defaults to their rates; the
        default limit handling then has no joint-limit term, which would push the robot off
        a trajectory that rides a limit).
    plant
        "symse3" (the generated RK4 plant) or "mujoco" (the same generated controller at
        the same rate driving MuJoCo's RK4 on :func:`symse3.robot.to_mjcf`'s model, with
        MuJoCo's own joint limits and actuator ranges when ``limits`` is on;
        symse3.sim_mujoco).
    record_every
        Keep every k-th state (and the last) in the result, default 1 (all). The
        generated plant runs in chunks (symse3.sim_run): its memory is that of the kept result
        plus a constant, so an hour at 1 kHz with ``record_every=10`` needs a few hundred MB
        (the peaks and statistics of the result are then those of the kept steps; the joint
        controller's IK reference, and MuJoCo's whole reference table, are held for all steps).


    Returns
    -------
    SimResult

    Raises
    ------
    ValueError
        Bad input or a non-finite simulation.

    Examples
    --------
    >>> res = simulate(controller="workspace-dynamic", duration=0.5, compiled=False)
    >>> bool(res.pose_error_translation[-1] < 0.5 * res.pose_error_translation[0])
    True
    """
    from symse3.robot import Robot, mobile_manipulator

    robot = mobile_manipulator() if robot is None else robot
    if not isinstance(robot, Robot):
        raise ValueError(f"robot: expected a symse3.robot.Robot (e.g. mobile_manipulator()), got "
                         f"{type(robot).__name__} {robot!r:.40}")
    _check_structure(controller, weighting, hold, posture)
    if plant not in PLANTS:
        raise ValueError(f"plant: expected one of {PLANTS}, got {plant!r}")
    if plant == "mujoco" and hold != "zoh":
        raise ValueError("plant='mujoco': MuJoCo holds its control over each step; use "
                         "hold='zoh'")
    plant_limits = _plant_limits(limits)
    if limit_handling is not None and not isinstance(limit_handling, control.Limits):
        raise ValueError(f"limit_handling: expected symse3.control.Limits, got "
                         f"{type(limit_handling).__name__}")
    n = robot.nq
    gains = gains or Gains()
    disturbances = disturbances or Disturbances()
    if not isinstance(gains, Gains) or not isinstance(disturbances, Disturbances):
        raise ValueError("gains, disturbances: expected symse3.sim.Gains and Disturbances")
    dt = check_real(dt, "dt")
    if dt <= 0:
        raise ValueError(f"dt: expected a positive step, got {dt}")
    paper = reference is None
    if paper:
        q_reference0 = PAPER_Q0 if q_reference0 is None else q_reference0
        reference = paper_reference(robot, q0=robot._check_numeric(q_reference0, "q_reference0"))
    if not _is_curve(reference):
        raise ValueError(f"reference: expected a casteljau Curve or SampledCurve, got "
                         f"{type(reference).__name__}")
    if q0 is None:
        if not paper:
            raise ValueError("q0: the initial joints are required with a user reference")
        q0 = robot._check_numeric(q_reference0, "q_reference0") + PAPER_INITIAL_ERROR
    q0 = robot._check_numeric(q0, "q0")
    q_ref0 = q0 if q_reference0 is None else robot._check_numeric(q_reference0, "q_reference0")
    if hold == "continuous" and reference_mode != "exact":
        raise ValueError("hold='continuous' evaluates the reference inside the step: use "
                         "reference_mode='exact'")
    if isinstance(reference, SampledCurve):
        t_start, t_end = reference.times[0], reference.times[-1]
    else:
        t_start, t_end = reference.t0, reference.t0 + reference.T
    duration = t_end - t_start if duration is None else check_real(duration, "duration")
    if duration <= 0:
        raise ValueError(f"duration: expected a positive time, got {duration}")
    steps = int(round(duration / dt))
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration: expected a positive multiple of dt = {dt}, got {duration}")
    if not isinstance(record_every, int | np.integer) or record_every < 1:
        raise ValueError(f"record_every: expected a positive int, got {record_every!r}")
    times = t_start + dt * np.arange(steps + 1)
    table_times = times if hold == "zoh" else t_start + dt / 2 * np.arange(2 * steps + 1)

    joint, ik_result = None, None
    if controller == "joint":
        if hold == "continuous":
            raise ValueError("hold='continuous' is for the workspace controllers (the joint "
                             "reference is a sampled IK solution)")
        joint, ik_result = _joint_reference(robot, reference, q_ref0, times, dt,
                                            {"compiled": compiled, **(ik_options or {})})
    elif posture == "reference":
        if not hasattr(reference, "joints"):
            raise ValueError("posture='reference' needs a reference that carries its joints "
                             "(e.g. ocp.RobotMotion.curve)")
        joint, _ = _joint_reference(robot, reference, q_ref0, table_times, dt, None)

    def columns(k0, k1):
        """The reference table for the states k0..k1 (the "sampled" differences with one
        neighbouring column on each side, so that each column is that of one whole table)."""
        if hold == "continuous":
            lo, hi, cut = 2 * k0, 2 * k1, slice(None)
        else:
            lo, hi = max(k0 - 1, 0), min(k1 + 1, steps)
            cut = slice(k0 - lo, k1 - lo + 1)
        part = None if joint is None else [a[lo:hi + 1] for a in joint]
        return reference_table(robot, reference, table_times[lo:hi + 1], reference_mode,
                               part)[:, cut]

    ref0 = columns(0, 0)[:, 0]

    Winit = np.diag(robot.mass_matrix(q0))
    J0 = robot.jacobian(q0)
    if dq0 is None:  # the reference twist (workspace), the reference joint rates (joint)
        dq0 = (joint[1][0] if joint is not None
               else control.weighted_pseudoinverse(J0, Winit) @ ref0[16:22])
    dq0 = robot._check_numeric(dq0, "dq0")
    q_nominal = q_ref0 if gains.q_nominal is None else gains.q_nominal
    if limit_handling is None and posture == "reference":
        limit_handling = control.Limits(limit_gain=0.0)
    p = pack_parameters(robot, gains, disturbances, dt, q_ref0, q_nominal, limit_handling,
                        plant_limits)
    x0 = np.concatenate([q0, dq0, np.zeros(n), np.zeros(n)])
    # the lagging actuators start in equilibrium with the first command
    y0 = np.array(controller_function(robot, controller, weighting, posture)(x0, ref0,
                                                                           p)).ravel()
    x0[2 * n:3 * n] = y0[:n]

    if plant == "mujoco":
        from symse3 import sim_mujoco

        refs = columns(0, steps)
        X, Y, E, wall = sim_mujoco.run(robot, controller, weighting, x0, refs, p, steps,
                                       plant_limits, compiled, posture)
        sim_run.check_finite(X, Y, E)
        kept = sim_run.recorded(steps, record_every)
        X, Y, E, at_states = X[:, kept], Y[:, kept[kept < steps]], E[:, kept], refs[:, kept]
    else:
        X, Y, E, at_states, wall = sim_run.run(robot, controller, weighting, hold, posture,
                                               compiled, x0, p, columns, steps, record_every)
        kept = sim_run.recorded(steps, record_every)
    lay = state_layout(n)
    q, dqs = X[lay["q"][0]].T, X[lay["dq"][0]].T
    drift = X[lay["drift"][0]].T
    ee = robot.fk(q)  # one map of fk over the kept states (cached per batch size)
    limit_time, excursion = _limit_statistics(robot, q, dt * record_every)
    result = SimResult(
        times=times[kept], q=q, dq=dqs, q_measured=q + drift, tau=Y[:n].T, tau_applied=Y[n:2 * n].T,
        f_ff=Y[2 * n:2 * n + 6].T, f_pd=Y[2 * n + 6:2 * n + 12].T, pose_error_angle=E[0],
        pose_error_translation=E[1], phi=E[2], ee=ee,
        reference=at_states[:16].T.reshape(-1, 4, 4).transpose(0, 2, 1), drift=drift,
        wall_time=wall, controller=controller, dt=dt, params=p, tau_unclipped=Y[2 * n + 12:].T,
        limit_time=limit_time, limit_excursion=excursion, plant=plant, limits=plant_limits,
        ik=ik_result)
    result._robot = robot       # for replay(); not a field: asdict and == see the numbers only
    return result


def _plant_limits(limits_option) -> PlantLimits | None:
    if limits_option is True:
        return PlantLimits()
    if limits_option is False or limits_option is None:
        return None
    if isinstance(limits_option, PlantLimits):
        return limits_option
    raise ValueError(f"limits: expected True, False or a symse3.sim.PlantLimits, got "
                     f"{limits_option!r}")


def _limit_statistics(robot, q, dt):
    return limits.excursions(q, robot.lower, robot.upper, dt)
