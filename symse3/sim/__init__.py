"""The closed-loop simulator of the paper's controllers on a robot (Sections 4-6.3):
:func:`simulate`.

Each step of the loop is one ``casadi.Function`` of :mod:`symse3.sim.step` (the controller at
the start of the step, the robot's forward dynamics integrated over it by RK4, the paper's
disturbances and the plant's limits), and a whole run one ``mapaccum`` of it generated to C
and called once from Python. This package gives the front door, :func:`simulate`; the names of
its modules are importable from here too:

* :mod:`symse3.sim.step`: the step and run Functions, their layouts, ``Gains`` and
  ``Disturbances``;
* :mod:`symse3.sim.run`: a run on our plant, in chunks of generated C;
* :mod:`symse3.sim.mujoco_plant`: the same controller closing the loop around MuJoCo;
* :mod:`symse3.sim.reference`: the paper's setting (:func:`paper_reference`, :data:`PAPER_Q0`)
  and the reference tables a run reads (:func:`reference_table`);
* :mod:`symse3.sim.result`: :class:`SimResult`.
"""

from __future__ import annotations

import numpy as np

from symse3 import control, ik, limits
from symse3._checks import check_real
from symse3.casteljau import Curve, SampledCurve
from symse3.codegen import CFunction
from symse3.limits import NO_PLANT_LIMITS, PlantLimits
from symse3.sim import mujoco_plant
from symse3.sim import run as sim_run
from symse3.sim.reference import (
    PAPER_INITIAL_ERROR,
    PAPER_Q0,
    REFERENCE_MODES,
    paper_reference,
    reference_table,
)
from symse3.sim.result import SimResult
from symse3.sim.step import (
    CONTROLLERS,
    HOLDS,
    POSTURES,
    Disturbances,
    Gains,
    _check_structure,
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
        symse3.sim.mujoco_plant).
    record_every
        Keep every k-th state (and the last) in the result, default 1 (all). The
        generated plant runs in chunks (symse3.sim.run): its memory is that of the kept result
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
        refs = columns(0, steps)
        X, Y, E, wall = mujoco_plant.run(robot, controller, weighting, x0, refs, p, steps,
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
