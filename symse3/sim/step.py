"""One step of the closed loop, controller + robot dynamics, as a casadi.Function (Sections 4-6.3).

One simulation step is ONE ``casadi.Function`` (:func:`step_function`)::

    sim_step(x, ref, p) -> (x_next, y)

* ``x`` (4n) = (q, dq, tau_act, drift): the TRUE joints and rates, the torques delivered by the
  lagging actuators, and the odometry drift (see Disturbances below);
* ``ref`` (28 + 3n) = (vec(g_r) column-major (16), X_r (6), dX_r (6), q_r, dq_r, ddq_r): the
  reference at the start of the step (the workspace part for the workspace controllers, the
  joint part from the differential IK for the joint controller; the unused part is ignored);
* ``p``: gains, weights, disturbance parameters and the step dt (:func:`parameter_layout`);
* ``y`` (3n + 12) = (tau_cmd, tau_applied, f_ff, f_pd, tau_unclipped) at the start of the step:
  the commanded torque (clipped by the controller's saturation), the torque the actuators
  deliver (lag, saturation), the wrenches of eqs. (18), (19), and the torque before clipping.

The controller is evaluated once at the start of the step and its torque held over the step
(zero-order hold, a digital controller at 1/dt); the robot's forward dynamics (ABA) is
integrated over the step by classical RK4 with that torque ("zoh"). ``hold="continuous"``
instead evaluates the controller at every RK4 stage (``sim_step_continuous(x, ref, ref_mid,
ref_next, p)``): the closed loop is then the continuous-time ODE integrated to 4th order, which
is how the end-effector error dynamics are compared with the rigid body of Prop. 3.

A whole run is :func:`run_function`, a ``mapaccum`` of the step over the reference table plus
the observation (pose error, phi) of every state, generated to C (symse3.codegen, cached by
content) and called once from Python by :func:`symse3.sim.simulate`.

Controllers (:data:`CONTROLLERS`): ``"workspace-pinv"`` (eqs. 20-21 at the acceleration level,
:func:`symse3.control.pullback_pseudoinverse`), ``"workspace-dynamic"``
(:func:`symse3.control.pullback_dynamic`) and ``"joint"`` (eq. 22 plus PD on the IK reference).

Disturbances (:class:`Disturbances`), the two the paper motivates (Section 6):

* base bandwidth: the base joints' actuators deliver the commanded generalised force through a
  first-order lag, ``T d(tau_act)/dt = tau_cmd - tau_act`` (time constant T = ``base_lag``:
  bandwidth 1/(2 pi T) Hz; the arm's actuators are ideal);
* odometry drift: the base coordinates the robot measures drift from the true ones,
  ``q_meas = q + d`` with ``d' = drift_rate + drift_scale * dq`` (base joints: a constant drift
  velocity plus a scale error on the wheel odometry). The joint controller sees only
  (q_meas, dq_meas); the workspace controllers measure the end-effector pose and twist directly
  in the workspace (a camera: the TRUE fk(q), J(q) dq) and evaluate the model (J, M, h) at the
  measured joints.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from symse3 import codegen, control, limits, so3
from symse3._checks import check_real
from symse3.codegen import CFunction
from symse3.limits import NO_PLANT_LIMITS, PlantLimits

__all__ = ["CONTROLLERS", "HOLDS", "POSTURES", "Gains", "Disturbances", "parameter_layout",
           "reference_layout", "state_layout", "pack_parameters", "packing_functions",
           "step_function", "controller_function", "observation_function", "run_function",
           "compiled_run"]

CONTROLLERS = ("workspace-pinv", "workspace-dynamic", "joint")
HOLDS = ("zoh", "continuous")
#: The workspace controllers' null-space posture: the parameter ``q_nominal`` ("fixed"), or the
#: reference's joints ``q_r, dq_r, ddq_r`` ("reference": the redundancy follows a joint
#: trajectory, e.g. that of symse3.ocp.solve_robot_motion, with its rates and accelerations).
POSTURES = ("fixed", "reference")

# ---------------------------------------------------------------------------------------------
# settings
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Gains:
    """Gains of the three controllers (defaults: the "tuned" case of the paper setting).

    Workspace (Prop. 3, unit inertia): ``K1``, ``K2`` (3x3), ``KD`` (6x6); the defaults 16 I,
    16 I, 8 I give every error axis ``s'' + 8 s' + 16 s = 0`` near the reference (rotational
    stiffness (k_j + k_k)/2 = 16): 4 rad/s, critically damped. Null space (eq. 21):
    ``k_null`` (1/s^2) pulls towards ``q_nominal`` (default: the nominal start configuration),
    default 1 on every joint but the base translations (0: the base must travel);
    ``d_null`` (1/s, default 2) damps the self-motion. ``weights``: the factors w of
    :func:`symse3.control.joint_weights` (default ones). Joint controller (eq. 22 + PD):
    ``Kp``, ``Kd`` (n) or, by default, ``Kp_i = M_ii(q0) joint_bandwidth^2``,
    ``Kd_i = 2 M_ii(q0) joint_bandwidth`` (critically damped at 4 rad/s per joint with the
    diagonal inertia of the start configuration).
    """

    K1: object = field(default_factory=lambda: 16.0 * np.eye(3))
    K2: object = field(default_factory=lambda: 16.0 * np.eye(3))
    KD: object = field(default_factory=lambda: 8.0 * np.eye(6))
    weights: object = None
    k_null: object = None
    d_null: object = 2.0
    q_nominal: object = None
    Kp: object = None
    Kd: object = None
    joint_bandwidth: float = 4.0


@dataclass(frozen=True)
class Disturbances:
    """The disturbances of Section 6 (module docstring), all off by default.

    ``base_lag`` (s): time constant of the first-order lag of the base joints' actuators
    (``T tau_act' = tau_cmd - tau_act``; 0 = ideal). ``drift_rate`` (one value per base joint,
    m/s or rad/s): constant drift velocity of the odometry; ``drift_scale``: odometry scale error
    (the measured base velocity is ``(1 + drift_scale)`` times the true one). ``base_joints``:
    indices of the base joints (default: the joints whose name starts with "base").
    """

    base_lag: float = 0.0
    drift_rate: object = 0.0
    drift_scale: float = 0.0
    base_joints: object = None

    def vectors(self, robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(lag time constants, drift rates, drift scales), one per joint; ValueError if bad."""
        n = robot.nq
        base = (np.array([i for i, name in enumerate(robot.joint_names)
                          if name.startswith("base")], dtype=int)
                if self.base_joints is None else np.asarray(self.base_joints, dtype=int))
        if base.ndim != 1 or np.any(base < 0) or np.any(base >= n):
            raise ValueError(f"base_joints: expected joint indices in [0, {n}), got "
                             f"{self.base_joints!r}")
        lag = check_real(self.base_lag, "base_lag")
        scale = check_real(self.drift_scale, "drift_scale")
        if lag < 0:
            raise ValueError(f"base_lag: expected a time constant >= 0 s, got {lag}")
        rate = np.asarray(self.drift_rate, dtype=float).reshape(-1)
        if rate.size == 1:
            rate = np.full(base.size, rate[0])
        if rate.shape != (base.size,) or not np.all(np.isfinite(rate)):
            raise ValueError(f"drift_rate: expected one finite number per base joint "
                             f"({base.size}), got {self.drift_rate!r}")
        if (lag > 0 or np.any(rate != 0) or scale != 0) and base.size == 0:
            raise ValueError("disturbances: this robot has no base joints (names 'base*'); pass "
                             "base_joints")
        out = np.zeros((3, n))
        out[0, base], out[1, base], out[2, base] = lag, rate, scale
        return out[0], out[1], out[2]



# ---------------------------------------------------------------------------------------------
# layouts of the packed vectors
# ---------------------------------------------------------------------------------------------

def _layout(parts) -> dict[str, tuple[slice, tuple[int, int]]]:
    out, i = {}, 0
    for name, shape in parts:
        size = shape[0] * shape[1]
        out[name] = (slice(i, i + size), shape)
        i += size
    return out


def parameter_layout(n: int) -> dict[str, tuple[slice, tuple[int, int]]]:
    """Layout of the parameter vector p of the step: name -> (slice, shape); matrices are stored
    column-major. K1, K2, KD, w, k_null, d_null, q_nominal (workspace controllers), Kp, Kd
    (joint controller), lag, drift_rate, drift_scale (per joint), dt; then the controllers'
    limit handling (symse3.control.Limits: tau_max, k_limit, limit_margin, sr_damping, sr_mu0,
    sr_length) and the plant's limits (:class:`PlantLimits`: the actuators' effort limits, the
    stiffness and damping of the hard stops; inf, 0, 0 without limits)."""
    return _layout([("K1", (3, 3)), ("K2", (3, 3)), ("KD", (6, 6)), ("w", (n, 1)),
                    ("k_null", (n, 1)), ("d_null", (n, 1)), ("q_nominal", (n, 1)),
                    ("Kp", (n, 1)), ("Kd", (n, 1)), ("lag", (n, 1)), ("drift_rate", (n, 1)),
                    ("drift_scale", (n, 1)), ("dt", (1, 1)), ("tau_max", (n, 1)),
                    ("k_limit", (n, 1)), ("limit_margin", (n, 1)), ("sr_damping", (1, 1)),
                    ("sr_mu0", (1, 1)), ("sr_length", (1, 1)), ("effort", (n, 1)),
                    ("stop_stiffness", (n, 1)), ("stop_damping", (n, 1))])


def reference_layout(n: int) -> dict[str, tuple[slice, tuple[int, int]]]:
    """Layout of one reference column: g_r (4x4, column-major), X_r, dX_r, q_r, dq_r, ddq_r."""
    return _layout([("g_r", (4, 4)), ("X_r", (6, 1)), ("dX_r", (6, 1)), ("q_r", (n, 1)),
                    ("dq_r", (n, 1)), ("ddq_r", (n, 1))])


def state_layout(n: int) -> dict[str, tuple[slice, tuple[int, int]]]:
    """Layout of the state: q, dq (true), tau_act (actuator lag states), drift (odometry)."""
    return _layout([("q", (n, 1)), ("dq", (n, 1)), ("tau_act", (n, 1)), ("drift", (n, 1))])


@functools.cache
def packing_functions(robot) -> dict[str, ca.Function]:
    """Functions that assemble the packed vectors from named parts (for C users, generated with
    the step by ``symse3 codegen``): ``<robot>_sim_parameters(K1, K2, KD, w, k_null, d_null,
    q_nominal, Kp, Kd, lag, drift_rate, drift_scale, dt, tau_max, k_limit, limit_margin,
    sr_damping, sr_mu0, sr_length, effort, stop_stiffness, stop_damping) -> p``, its limit
    parts with their defaults ``<robot>_sim_limits(q0) -> (tau_max, ..., stop_damping)``,
    ``<robot>_sim_reference(g_r, X_r, dX_r, q_r, dq_r, ddq_r) -> ref`` and
    ``<robot>_sim_state(q, dq, tau_act, drift) -> x``."""
    n = robot.nq
    out = {"limits": _limits_function(robot)}
    for key, layout, result in (("parameters", parameter_layout(n), "p"),
                                ("reference", reference_layout(n), "ref"),
                                ("state", state_layout(n), "x")):
        syms = [ca.SX.sym(name, *shape) for name, (_, shape) in layout.items()]
        out[key] = ca.Function(f"{robot.name}_sim_{key}", syms,
                               [ca.vertcat(*[ca.vec(s) for s in syms])], list(layout), [result])
    return out


def _limits_function(robot) -> ca.Function:
    """``<robot>_sim_limits(q0) -> (tau_max, k_limit, limit_margin, sr_damping, sr_mu0,
    sr_length, effort, stop_stiffness, stop_damping)``: the default limit handling
    (control.Limits()) and plant limits (PlantLimits() at q0), the limit parts of p."""
    q = ca.SX.sym("q0", robot.nq)
    handling = control.Limits().vectors(robot)
    effort = limits.effort_limits(robot)
    k, d = limits.stop_parameters(robot, q)
    values = {**{key: ca.DM(v) for key, v in handling.items()}, "effort": ca.DM(effort),
              "stop_stiffness": k, "stop_damping": d}
    names = list(parameter_layout(robot.nq))[13:]
    return ca.Function(f"{robot.name}_sim_limits", [q], [ca.densify(ca.SX(values[k]))
                                                         for k in names], ["q0"], names)


def _size(layout) -> int:
    return max(s.stop for s, _ in layout.values())


def _unpack(vec, layout) -> dict:
    return {k: ca.reshape(vec[s], *shape) for k, (s, shape) in layout.items()}


def pack_parameters(robot, gains: Gains, disturbances: Disturbances, dt: float, q0,
                    q_nominal, handling: control.Limits | None = None,
                    plant_limits: PlantLimits | None = None) -> np.ndarray:
    """The parameter vector p (:func:`parameter_layout`) from checked settings; ``handling``:
    the controllers' limit handling (default ``control.Limits()``: on), ``plant_limits`` the
    plant's (default None: no hard stops, no actuator saturation)."""
    n = robot.nq
    control.check_gains(gains.K1, gains.K2, gains.KD)
    vec = control._vector
    k_null = vec(gains.k_null, n, "k_null", default=_default_k_null(robot))
    bandwidth = check_real(gains.joint_bandwidth, "joint_bandwidth")
    Mdiag = np.diag(robot.mass_matrix(q0))
    Kp = vec(gains.Kp, n, "Kp", default=Mdiag * bandwidth ** 2)
    Kd = vec(gains.Kd, n, "Kd", default=2 * Mdiag * bandwidth)
    d_null = vec(gains.d_null, n, "d_null")
    for name, v in (("k_null", k_null), ("d_null", d_null), ("Kp", Kp), ("Kd", Kd)):
        if np.any(v < 0):
            raise ValueError(f"{name}: expected non-negative gains, got {v.tolist()}")
    lag, rate, scale = disturbances.vectors(robot)
    values = {"K1": gains.K1, "K2": gains.K2, "KD": gains.KD,
              "w": vec(gains.weights, n, "weights", True, 1.0), "k_null": k_null,
              "d_null": d_null, "q_nominal": vec(q_nominal, n, "q_nominal"), "Kp": Kp,
              "Kd": Kd, "lag": lag, "drift_rate": rate, "drift_scale": scale, "dt": dt}
    values.update((handling or control.Limits()).vectors(robot))
    values.update((plant_limits or NO_PLANT_LIMITS).vectors(robot, q0))
    layout = parameter_layout(n)
    p = np.zeros(_size(layout))
    for k, (s, shape) in layout.items():
        p[s] = np.asarray(values[k], dtype=float).reshape(shape).ravel(order="F")
    return p


def _default_k_null(robot) -> np.ndarray:
    """1/s^2 on every joint except the base's prismatic joints (the base must be free to
    travel with the end effector)."""
    return np.array([0.0 if (j.kind == "prismatic" and j.name.startswith("base")) else 1.0
                     for j in robot.chain.joints])


# ---------------------------------------------------------------------------------------------
# the step
# ---------------------------------------------------------------------------------------------

def _controller(robot, controller: str, weighting: str, x, ref, p, posture: str = "fixed"):
    """(tau_cmd, f_ff, f_pd, tau_unclipped) of the controller at state x (the measured
    quantities inside); tau_cmd is clipped to the controller's tau_max. ``posture``: the
    workspace controllers' null-space posture (:data:`POSTURES`)."""
    n = robot.nq
    s, r, P = _unpack(x, state_layout(n)), _unpack(ref, reference_layout(n)), \
        _unpack(p, parameter_layout(n))
    drift_velocity = P["drift_rate"] + P["drift_scale"] * s["dq"]
    q_m, dq_m = s["q"] + s["drift"], s["dq"] + drift_velocity  # what the encoders/odometry say
    if controller == "joint":
        tau = control.joint_torque_expression(robot, q_m, dq_m, r["q_r"], r["dq_r"], r["ddq_r"],
                                              P["Kp"], P["Kd"]) + _compensation(robot, dq_m)
        return limits.saturate(tau, P["tau_max"]), ca.SX.zeros(6), ca.SX.zeros(6), tau
    # the end effector measured in the workspace: the true pose and twist
    g, X = robot.fk(s["q"]), robot.jacobian(s["q"]) @ s["dq"]
    pullback = "pinv" if controller == "workspace-pinv" else "dynamic"
    moving = {"dq_nominal": r["dq_r"], "ddq_nominal": r["ddq_r"]} if posture == "reference" \
        else {}
    out = control.workspace_torque_expressions(
        robot, q_m, dq_m, g, X, r["g_r"], r["X_r"], r["dX_r"], P["K1"], P["K2"], P["KD"],
        P["w"], P["k_null"], P["d_null"], r["q_r"] if moving else P["q_nominal"], pullback,
        weighting, **{k: P[k] for k in ("tau_max", "k_limit", "limit_margin", "sr_damping",
                                        "sr_mu0", "sr_length")}, **moving)
    if getattr(robot, "friction_compensated", False) and robot.has_friction:
        tau = out["tau_unclipped"] + _compensation(robot, dq_m)
        return limits.saturate(tau, P["tau_max"]), out["f_ff"], out["f_pd"], tau
    return out["tau"], out["f_ff"], out["f_pd"], out["tau_unclipped"]


def _compensation(robot, dq_m):
    """``-friction_torque(dq_m)`` when the robot's controllers compensate its friction
    (``Robot.with_friction(compensated=True)``), else nothing (0, the expression unchanged)."""
    if getattr(robot, "friction_compensated", False) and robot.has_friction:
        return -robot.function("friction_torque")(dq_m)
    return 0


def _lagged(x, tau_cmd, p, n):
    """(applied torque, d tau_act/dt): first-order lag where lag > 0, ideal elsewhere; the
    applied torque saturates at the actuators' effort limits (inf: none)."""
    s, P = _unpack(x, state_layout(n)), _unpack(p, parameter_layout(n))
    has_lag = P["lag"] > 0
    applied = limits.saturate(ca.if_else(has_lag, s["tau_act"], tau_cmd), P["effort"])
    rate = ca.if_else(has_lag, (tau_cmd - s["tau_act"]) / ca.fmax(P["lag"], 1e-300), 0)
    return applied, rate


def _rhs(robot, x, tau_cmd, p):
    n = robot.nq
    s, P = _unpack(x, state_layout(n)), _unpack(p, parameter_layout(n))
    applied, dact = _lagged(x, tau_cmd, p, n)
    stops = limits.stop_torque(s["q"], s["dq"], robot.lower, robot.upper, P["stop_stiffness"],
                               P["stop_damping"])
    if getattr(robot, "has_friction", False):   # frictionless: the same expression as ever
        stops = stops + robot.function("friction_torque")(s["dq"])
    ddq = robot.function("forward_dynamics")(s["q"], s["dq"], applied + stops)
    ddrift = P["drift_rate"] + P["drift_scale"] * s["dq"]
    return ca.vertcat(s["dq"], ddq, dact, ddrift)


def _finish(x_next, tau_cmd, p, n):
    """Ideal actuators' 'lag state' records the commanded torque (continuity of the record)."""
    s, P = _unpack(x_next, state_layout(n)), _unpack(p, parameter_layout(n))
    act = ca.if_else(P["lag"] > 0, s["tau_act"], tau_cmd)
    return ca.vertcat(s["q"], s["dq"], act, s["drift"])


def _posture_suffix(posture: str) -> str:
    return "_posture" if posture == "reference" else ""


def _check_structure(controller, weighting, hold, posture="fixed"):
    if controller not in CONTROLLERS:
        raise ValueError(f"controller: expected one of {CONTROLLERS}, got {controller!r}")
    if posture not in POSTURES:
        raise ValueError(f"posture: expected one of {POSTURES}, got {posture!r}")
    if posture == "reference" and controller == "joint":
        raise ValueError("posture='reference' is for the workspace controllers (the joint "
                         "controller tracks the reference's joints anyway)")
    if weighting not in control.WEIGHTINGS:
        raise ValueError(f"weighting: expected one of {control.WEIGHTINGS}, got {weighting!r}")
    if hold not in HOLDS:
        raise ValueError(f"hold: expected one of {HOLDS}, got {hold!r}")


@functools.cache
def step_function(robot, controller: str = "workspace-dynamic",
                  weighting: str = "inertia_diagonal", hold: str = "zoh",
                  posture: str = "fixed") -> ca.Function:
    """One simulation step as ONE casadi.Function (module docstring): the controller and an RK4
    step of the forward dynamics (ABA) with the actuator lag and the odometry drift.

    zoh: ``(x, ref, p) -> (x_next, y)``; continuous: ``(x, ref, ref_mid, ref_next, p) ->
    (x_next, y)`` with the references at t, t + dt/2, t + dt. ``posture``: :data:`POSTURES`.
    Named ``<robot>_sim_<controller>_<weighting>_<hold>`` (``_posture`` appended for
    "reference").
    """
    _check_structure(controller, weighting, hold, posture)
    n = robot.nq
    nx, nr, npar = _size(state_layout(n)), _size(reference_layout(n)), \
        _size(parameter_layout(n))
    x, p = ca.SX.sym("x", nx), ca.SX.sym("p", npar)
    ref_names = ("ref",) if hold == "zoh" else ("ref", "ref_mid", "ref_next")
    refs = [ca.SX.sym(name, nr) for name in ref_names]
    dt = p[parameter_layout(n)["dt"][0]]
    tau0, f_ff, f_pd, raw0 = _controller(robot, controller, weighting, x, refs[0], p, posture)
    applied0, _ = _lagged(x, tau0, p, n)

    def torque(xs, stage):
        if hold == "zoh":
            return tau0
        return _controller(robot, controller, weighting, xs, refs[stage], p, posture)[0]

    k1 = _rhs(robot, x, tau0, p)
    x2 = x + dt / 2 * k1
    k2 = _rhs(robot, x2, torque(x2, 1), p)
    x3 = x + dt / 2 * k2
    k3 = _rhs(robot, x3, torque(x3, 1), p)
    x4 = x + dt * k3
    tau4 = torque(x4, 2)
    k4 = _rhs(robot, x4, tau4, p)
    x_next = _finish(x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), tau4, p, n)
    y = ca.vertcat(tau0, applied0, f_ff, f_pd, raw0)
    name = f"{robot.name}_sim_{controller.replace('-', '_')}_{weighting}_{hold}" + \
        _posture_suffix(posture)
    outs = ca.cse([ca.densify(x_next), ca.densify(y)])  # jointly: y shares the controller
    return ca.Function(name, [x, *refs, p], outs,
                       ["x", *ref_names, "p"], ["x_next", "y"])


@functools.cache
def controller_function(robot, controller: str = "workspace-dynamic",
                        weighting: str = "inertia_diagonal", posture: str = "fixed") -> ca.Function:
    """The controller part of the step alone, ``(x, ref, p) -> y`` (y as in
    :func:`step_function`: tau_cmd, tau_applied, f_ff, f_pd, tau_unclipped at x), for driving
    another plant (``simulate(..., plant="mujoco")``) with the same controller, measurement model
    and parameters. Named ``<robot>_ctrl_<controller>_<weighting>`` (``_posture``: the posture of
    :data:`POSTURES` is "reference")."""
    _check_structure(controller, weighting, "zoh", posture)
    n = robot.nq
    x = ca.SX.sym("x", _size(state_layout(n)))
    ref = ca.SX.sym("ref", _size(reference_layout(n)))
    p = ca.SX.sym("p", _size(parameter_layout(n)))
    tau, f_ff, f_pd, raw = _controller(robot, controller, weighting, x, ref, p, posture)
    applied, _ = _lagged(x, tau, p, n)
    return ca.Function(f"{robot.name}_ctrl_{controller.replace('-', '_')}_{weighting}"
                       + _posture_suffix(posture),
                       [x, ref, p], [ca.densify(ca.cse(ca.vertcat(tau, applied, f_ff, f_pd,
                                                                  raw)))],
                       ["x", "ref", "p"], ["y"])


@functools.cache
def observation_function(robot) -> ca.Function:
    """``(x, ref, p) -> (angle, translation, phi)``: the end-effector pose error
    gamma_e = gamma_r^-1 gamma (eq. 15) of the TRUE pose: its rotation angle (rad), the norm of
    its translation (m, = |p - p_r|), and phi of eq. (17) with the gains K1, K2 of p."""
    n = robot.nq
    x = ca.SX.sym("x", _size(state_layout(n)))
    ref = ca.SX.sym("ref", _size(reference_layout(n)))
    p = ca.SX.sym("p", _size(parameter_layout(n)))
    s, r, P = _unpack(x, state_layout(n)), _unpack(ref, reference_layout(n)), \
        _unpack(p, parameter_layout(n))
    g = robot.fk(s["q"])
    e = control.group_error(g, r["g_r"])
    angle = ca.norm_2(so3.log(e[:3, :3]))
    phi = control._error_function.builder(g, r["g_r"], P["K1"], P["K2"])
    return ca.Function(f"{robot.name}_sim_observe", [x, ref, p],
                       [ca.densify(ca.cse(ca.vertcat(angle, ca.norm_2(e[:3, 3]), phi)))],
                       ["x", "ref", "p"],
                       ["e"])


@functools.cache
def run_function(robot, controller: str, weighting: str, hold: str, steps: int,
                 posture: str = "fixed") -> ca.Function:
    """A whole run as ONE casadi.Function, the ``mapaccum`` of :func:`step_function`:

    ``(x0, refs, p) -> (x, y, e)`` with refs (28 + 3n, steps + 1) the reference at t_0..t_K
    (continuous hold: (28 + 3n, 2 steps + 1), also at the midpoints), x (4n, steps + 1) the
    states, y (3n + 12, steps) the step outputs, e (3, steps + 1) the observations
    (:func:`observation_function`) of every state."""
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps: expected a positive int, got {steps!r}")
    step = step_function(robot, controller, weighting, hold, posture)
    nx, nr, npar = step.size1_in(0), step.size1_in(1), step.size1_in(step.n_in() - 1)
    x0, p = ca.MX.sym("x0", nx), ca.MX.sym("p", npar)
    width = steps + 1 if hold == "zoh" else 2 * steps + 1
    refs = ca.MX.sym("refs", nr, width)
    acc = step.mapaccum("steps", steps)  # p (one column) is repeated over the steps
    if hold == "zoh":
        X, Y = acc(x0, refs[:, :steps], p)
        at_states = refs
    else:
        X, Y = acc(x0, refs[:, 0:2 * steps:2], refs[:, 1:2 * steps:2],
                   refs[:, 2:2 * steps + 1:2], p)
        at_states = refs[:, 0:2 * steps + 1:2]
    Xall = ca.horzcat(x0, X)
    E = observation_function(robot).map(steps + 1)(Xall, at_states, p)
    return ca.Function(f"{step.name()}_run{steps}", [x0, refs, p], [Xall, Y, E],
                       ["x0", "refs", "p"], ["x", "y", "e"])


@functools.cache
def compiled_run(robot, controller: str, weighting: str, hold: str, steps: int,
                 posture: str = "fixed") -> CFunction:
    """The generated C of :func:`run_function` (symse3.codegen; cached on disk by content),
    called through ctypes (:class:`symse3.codegen.CFunction`; safe from several threads)."""
    f = run_function(robot, controller, weighting, hold, steps, posture)
    lib = codegen.build([f], f.name())
    return CFunction(lib.library, f)
