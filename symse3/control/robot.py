"""The controllers on a robot, one ``casadi.Function`` each (paper Sections 4.2, 5 and 6.3).

:func:`workspace_controller` is the workspace controller of Prop. 3 (symse3.control.workspace)
pulled back to the joints (symse3.control.pullback) with the limit handling of symse3.limits;
:func:`joint_controller` the joint-space controller of eq. (22) plus PD on the IK reference.
Both generate to C (``symse3 codegen``); :func:`workspace_torque` and :func:`joint_torque` are
their checked numeric front doors.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from symse3 import limits
from symse3._checks import check_numeric
from symse3._dual import to_numpy
from symse3.control.pullback import (
    PULLBACKS,
    WEIGHTINGS,
    _damped_pinv,
    _pinv,
    _pullback_dynamic,
    _pullback_pinv,
)
from symse3.control.workspace import _error_function, _feedback, _feedforward, check_gains
from symse3.limits import Limits

__all__ = ["joint_weights", "workspace_torque_expressions", "workspace_controller",
           "workspace_torque", "joint_torque_expression", "joint_controller",
           "joint_torque", "WORKSPACE_INPUTS", "WORKSPACE_OUTPUTS", "JOINT_INPUTS"]


# --- the controllers on a robot: one casadi.Function each --------------------------------------

def joint_weights(M, w, weighting: str):
    """The weight W of the pseudoinverse from run-time factors w (n) and the inertia M(q):
    ``"constant"`` diag(w) (returned as the vector w), ``"inertia_diagonal"`` diag(w diag(M))
    (the default of symse3.ik: the heavy base costs more than the arm, Section 6.2.3),
    ``"inertia"`` diag(sqrt w) M diag(sqrt w) (w = 1: the dynamically consistent inverse).

    Parameters
    ----------
    M : (n, n) casadi.SX
        Joint-space inertia.
    w : (n,) casadi.SX
        Weight factors.
    weighting : {"constant", "inertia_diagonal", "inertia"}

    Returns
    -------
    casadi.SX
        (n, 1) weights (diagonal W) or the (n, n) matrix W.

    Raises
    ------
    ValueError
        An unknown weighting.

    Examples
    --------
    >>> import casadi as ca
    >>> M, w = ca.SX(2 * np.eye(3)), ca.SX(np.ones((3, 1)))
    >>> np.array(ca.evalf(joint_weights(M, w, "inertia_diagonal"))).ravel()
    array([2., 2., 2.])
    """
    if weighting == "constant":
        return w
    if weighting == "inertia_diagonal":
        return w * ca.diag(M)
    if weighting == "inertia":
        s = ca.sqrt(w)
        return (s @ s.T) * M
    raise ValueError(f"weighting: expected one of {WEIGHTINGS}, got {weighting!r}")


def workspace_torque_expressions(robot, q, dq, g, X, gr, Xr, dXr, K1, K2, KD, w, k_null,
                                 d_null, q_nominal, pullback: str = "dynamic",
                                 weighting: str = "inertia_diagonal", tau_max=None,
                                 k_limit=None, limit_margin=None, sr_damping=None, sr_mu0=0.005,
                                 sr_length=0.5, dq_nominal=None, ddq_nominal=None) -> dict:
    """The workspace controller of Prop. 3 pulled back to the joints (eqs. 18-21), as SX.

    ``q, dq``: the joints as the robot measures them (encoders, odometry), used for the model
    J, Jdot dq, M, h; ``g, X``: the end-effector pose and body twist as measured in the
    workspace (equal to fk(q), J(q) dq without measurement errors). f = f_FF + f_PD (eqs. 18,
    19) is pulled back by :func:`pullback_pseudoinverse` (``"pinv"``) or
    :func:`pullback_dynamic` (``"dynamic"``) with the null-space term
    ``ddq_0 = -k_null (q - q_nominal) - d_null N dq + joint-limit term`` (:func:`null_space_term`
    with ``dq_ref = J^# J dq``: the damped velocity is the self-motion;
    :func:`symse3.limits.joint_limit_term` with ``k_limit``, ``limit_margin``, if given) and W
    from :func:`joint_weights`. A posture that moves (``dq_nominal``, ``ddq_nominal``: e.g. the
    joints of an optimised motion, :func:`symse3.ocp.solve_robot_motion`) adds its acceleration
    and damps the self-motion relative to its own, ``ddq_0 = ddq_nominal - k_null (q -
    q_nominal) - d_null N (dq - dq_nominal)``, so the redundancy follows it.
    ``sr_damping`` (with ``sr_mu0``, ``sr_length``): the damped
    pseudoinverse of :func:`symse3.redundancy.singularity_damping` (None: undamped).
    ``tau_max``: the torque is clipped to it (:func:`symse3.limits.saturate`; None: not
    clipped). Returns {"tau", "tau_unclipped", "f_ff", "f_pd", "phi", "mu"} (mu: the normalised
    manipulability of the damping rule, or None without damping).

    Parameters
    ----------
    robot : symse3.robot.Robot
    q, dq : (n,) casadi.SX
        Measured joints and rates.
    g, X : casadi.SX
        Measured end-effector pose (4, 4) and body twist (6,) (omega, v).
    gr, Xr, dXr : casadi.SX
        Reference pose (4, 4), body twist and its derivative (6,).
    K1, K2, KD : casadi.SX or array_like
        Gains (3, 3), (3, 3), (6, 6).
    w, k_null, d_null, q_nominal : (n,) casadi.SX
        Weight factors, null-space stiffness (1/s^2) and damping (1/s), posture.
    pullback : {"dynamic", "pinv"}
    weighting : {"inertia_diagonal", "constant", "inertia"}
    tau_max : (n,) casadi.SX or array_like, optional
        Effort limits the torque is clipped to (None: not clipped).
    k_limit, limit_margin : (n,) casadi.SX or array_like, optional
        Gain (1/s^2) and margin (rad or m) of the joint-limit term (None: no term).
    sr_damping, sr_mu0, sr_length : optional
        The singularity-robust damping of :func:`symse3.redundancy.singularity_damping` (None:
        undamped).
    dq_nominal, ddq_nominal : (n,) casadi.SX, optional
        The rate and acceleration of a moving posture q_nominal (None: a fixed posture).

    Returns
    -------
    dict of str to casadi.SX
        ``tau`` (n,) joint torques (N, N m), clipped; ``tau_unclipped`` (n,); ``f_ff``, ``f_pd``
        (6,) the wrenches of eqs. (18), (19); ``phi`` (1,) the error function; ``mu`` the
        normalised manipulability of the damping rule (None without damping).

    Raises
    ------
    ValueError
        An unknown pullback or weighting.

    Examples
    --------
    >>> import casadi as ca
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> q, dq = ca.SX.sym("q", 9), ca.SX.sym("dq", 9)
    >>> gr, Xr, dXr = ca.SX.sym("gr", 4, 4), ca.SX.sym("Xr", 6), ca.SX.sym("dXr", 6)
    >>> out = workspace_torque_expressions(robot, q, dq, robot.fk(q), robot.jacobian(q) @ dq, gr,
    ...                                    Xr, dXr, np.eye(3), np.eye(3), np.eye(6), ca.SX.ones(9),
    ...                                    ca.SX.zeros(9), ca.SX.zeros(9), q)
    >>> sorted(out), out["tau"].shape
    (['f_ff', 'f_pd', 'mu', 'phi', 'tau', 'tau_unclipped'], (9, 1))
    """
    if pullback not in PULLBACKS:
        raise ValueError(f"pullback: expected one of {PULLBACKS}, got {pullback!r}")
    J = robot.jacobian(q)
    M = robot.mass_matrix(q)
    h = robot.bias(q, dq)
    W = joint_weights(M, w, weighting)
    mu = None
    if sr_damping is None:
        Jp = _pinv(J, W)
    else:
        Jp, mu, _ = _damped_pinv(J, W, sr_damping, sr_mu0, sr_length)
    self_motion = dq - Jp @ (J @ dq)
    null = -k_null * (q - q_nominal) - d_null * self_motion
    if dq_nominal is not None:  # a posture trajectory: its self-motion rate, its acceleration
        null = null + d_null * (dq_nominal - Jp @ (J @ dq_nominal)) + ddq_nominal
    if k_limit is not None:
        null = null + limits.joint_limit_term(q, robot.lower, robot.upper, k_limit, limit_margin)
    f_ff = _feedforward(g, X, gr, Xr, dXr)
    f_pd = _feedback(g, X, gr, Xr, K1, K2, KD)
    f = f_ff + f_pd
    if pullback == "pinv":
        tau = _pullback_pinv(J, f, M, h, null, W, Jp)
    else:
        tau = _pullback_dynamic(J, robot.jacobian_dot_times_qdot(q, dq), X, f, M, h, null, W,
                                Jp)
    return {"tau": tau if tau_max is None else limits.saturate(tau, tau_max),
            "tau_unclipped": tau, "f_ff": f_ff, "f_pd": f_pd,
            "phi": _error_function.builder(g, gr, K1, K2), "mu": mu}


#: Inputs of :func:`workspace_controller`, in order: the state, the reference, the gains of
#: Prop. 3 and eq. (21), then the limit handling (:class:`Limits`).
WORKSPACE_INPUTS = ("q", "dq", "g_r", "X_r", "dX_r", "K1", "K2", "KD", "w", "k_null", "d_null",
                    "q_nominal", "tau_max", "k_limit", "limit_margin", "sr_damping", "sr_mu0",
                    "sr_length")
#: Outputs of :func:`workspace_controller`, in order.
WORKSPACE_OUTPUTS = ("tau", "f_ff", "f_pd", "phi", "tau_unclipped", "mu")


@functools.cache
def workspace_controller(robot, pullback: str = "dynamic",
                         weighting: str = "inertia_diagonal") -> ca.Function:
    """The complete workspace controller step as ONE casadi.Function (Prop. 3, eqs. 18-21):

    ``(q, dq, g_r, X_r, dX_r, K1, K2, KD, w, k_null, d_null, q_nominal, tau_max, k_limit,
    limit_margin, sr_damping, sr_mu0, sr_length) -> (tau, f_ff, f_pd, phi, tau_unclipped, mu)``.
    g = fk(q) and X = J(q) dq; g_r (4x4), X_r, dX_r the reference pose, body twist and its
    derivative; K1, K2 (3x3), KD (6x6) the gains of eqs. (17), (19) (not checked here: use
    :func:`check_gains`); w (n) the weight factors (:func:`joint_weights`), k_null, d_null (n)
    the null-space stiffness (1/s^2) and damping (1/s), q_nominal (n) the posture; then the limit
    handling of :class:`Limits` (``Limits().vectors(robot)``): tau (n) is clipped to tau_max
    (inf: not clipped), the joint-limit term of eq. (21) acts in the null space, the
    pseudoinverse is damped near singularities (sr_damping = 0: undamped). Generates to C with
    symse3.codegen (``symse3 codegen``). Named ``<robot>_ws_<pullback>_<weighting>``.

    Parameters
    ----------
    robot : symse3.robot.Robot
    pullback : {"dynamic", "pinv"}
        :func:`pullback_dynamic` or :func:`pullback_pseudoinverse`.
    weighting : {"inertia_diagonal", "constant", "inertia"}
        :func:`joint_weights`.

    Returns
    -------
    casadi.Function
        Inputs :data:`WORKSPACE_INPUTS`; outputs :data:`WORKSPACE_OUTPUTS`: ``tau`` (n,),
        ``f_ff``, ``f_pd`` (6,), ``phi``, ``tau_unclipped`` (n,), ``mu``.

    Raises
    ------
    ValueError
        An unknown pullback or weighting.

    Examples
    --------
    >>> from symse3.robot import mobile_manipulator
    >>> f = workspace_controller(mobile_manipulator())
    >>> f.name(), f.name_out()
    ('mobile_manipulator_ws_dynamic_inertia_diagonal', ['tau', 'f_ff', 'f_pd', 'phi', \
'tau_unclipped', 'mu'])
    """
    n = robot.nq
    sizes = {"g_r": (4, 4), "X_r": (6, 1), "dX_r": (6, 1), "K1": (3, 3), "K2": (3, 3),
             "KD": (6, 6), "sr_damping": (1, 1), "sr_mu0": (1, 1), "sr_length": (1, 1)}
    syms = {name: ca.SX.sym(name, *sizes.get(name, (n, 1))) for name in WORKSPACE_INPUTS}
    q, dq = syms["q"], syms["dq"]
    out = workspace_torque_expressions(
        robot, q, dq, robot.fk(q), robot.jacobian(q) @ dq,
        *[syms[k] for k in WORKSPACE_INPUTS[2:12]], pullback, weighting,
        **{k: syms[k] for k in WORKSPACE_INPUTS[12:]})
    return ca.Function(f"{robot.name}_ws_{pullback}_{weighting}",
                       [syms[k] for k in WORKSPACE_INPUTS],
                       ca.cse([ca.SX(out[k]) for k in WORKSPACE_OUTPUTS]), list(WORKSPACE_INPUTS),
                       list(WORKSPACE_OUTPUTS))


def joint_torque_expression(robot, q, dq, q_r, dq_r, ddq_r, Kp, Kd):
    """The joint-space controller of Section 5 (eq. 22) with a PD term, as an expression:

    ``tau = M(q) ddq_r + C(q, dq_r) dq_r + g(q) + Kp (q_r - q) + Kd (dq_r - dq)``.

    The feedforward is eq. (22), ``M nabla_{dq_r} dq_r = M ddq_r + Gamma(dq_r, dq_r)``, at the
    measured q with the Christoffel term at the REFERENCE velocity (``bias(q, dq_r)`` = RNEA at
    zero acceleration); Kp, Kd are n-vectors (diagonal gains, N/m or N m/rad and per second).

    Parameters
    ----------
    robot : symse3.robot.Robot
    q, dq : (n,) casadi.SX
        Measured joints and rates.
    q_r, dq_r, ddq_r : (n,) casadi.SX
        The joint reference and its derivatives.
    Kp, Kd : (n,) casadi.SX
        Diagonal PD gains.

    Returns
    -------
    (n, 1) casadi.SX
        Joint torques (N, N m).

    Examples
    --------
    >>> import casadi as ca
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> syms = [ca.SX.sym(s, 9) for s in JOINT_INPUTS[:7]]  # without tau_max
    >>> joint_torque_expression(robot, *syms).shape
    (9, 1)
    """
    return (robot.mass_matrix(q) @ ddq_r + robot.bias(q, dq_r) + Kp * (q_r - q)
            + Kd * (dq_r - dq))


#: Inputs of :func:`joint_controller`, in order.
JOINT_INPUTS = ("q", "dq", "q_r", "dq_r", "ddq_r", "Kp", "Kd", "tau_max")


@functools.cache
def joint_controller(robot) -> ca.Function:
    """The joint-space controller (Section 5, eq. 22 plus PD) as one casadi.Function:
    ``(q, dq, q_r, dq_r, ddq_r, Kp, Kd, tau_max) -> (tau, tau_unclipped)``
    (:func:`joint_torque_expression`, clipped to tau_max: inf for no clipping); the reference
    (q_r, dq_r, ddq_r) comes from the differential IK (symse3.ik, eq. 26).

    Parameters
    ----------
    robot : symse3.robot.Robot

    Returns
    -------
    casadi.Function
        Inputs :data:`JOINT_INPUTS` (each (n,)); outputs ``tau`` (n,), clipped, and
        ``tau_unclipped`` (n,).

    Examples
    --------
    >>> from symse3.robot import mobile_manipulator
    >>> joint_controller(mobile_manipulator()).name_in()
    ['q', 'dq', 'q_r', 'dq_r', 'ddq_r', 'Kp', 'Kd', 'tau_max']
    """
    syms = [ca.SX.sym(s, robot.nq) for s in JOINT_INPUTS]
    tau = ca.SX(joint_torque_expression(robot, *syms[:-1]))
    return ca.Function(f"{robot.name}_joint_ctrl", syms,
                       ca.cse([limits.saturate(tau, syms[-1]), tau]),
                       list(JOINT_INPUTS), ["tau", "tau_unclipped"])


def _vector(x, n, name, positive=False, default=None):
    if x is None:
        x = default
    a = np.asarray(x, dtype=float)
    a = np.full(n, float(a)) if a.ndim == 0 else a.reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)) or (positive and np.any(a <= 0)):
        raise ValueError(f"{name}: expected {n} finite{' positive' if positive else ''} numbers "
                         f"(or one), got {np.asarray(x).tolist()}")
    return a


def workspace_torque(robot, q, dq, gr, Xr, dXr, K1, K2, KD, w=None, k_null=0.0, d_null=0.0,
                     q_nominal=None, pullback: str = "dynamic",
                     weighting: str = "inertia_diagonal", limits: Limits | None = None,
                     unclipped: bool = False) -> np.ndarray:
    """Numeric front door of :func:`workspace_controller`: the joint torque (n,) of the
    workspace controller (Prop. 3 pulled back by eqs. 20-21), gains checked
    (:func:`check_gains`). ``w`` defaults to ones, ``q_nominal`` to q; k_null, d_null scalars
    or n-vectors; ``limits``: the limit handling (:class:`Limits`, default on;
    ``Limits.off()``: the ideal controller); ``unclipped=True`` returns the torque before
    saturation.

    Parameters
    ----------
    robot : symse3.robot.Robot
    q, dq : (n,) array_like
        Measured joints and rates.
    gr : (4, 4) array_like
        Reference pose.
    Xr, dXr : (6,) array_like
        Reference body twist (omega, v) and its derivative.
    K1, K2, KD : array_like
        Gains (3, 3), (3, 3), (6, 6).
    w : float or (n,) array_like, optional
        Positive weight factors (default 1).
    k_null, d_null : float or (n,) array_like
        Null-space stiffness (1/s^2) and damping (1/s).
    q_nominal : (n,) array_like, optional
        Posture (default q).
    pullback, weighting : str
        As :func:`workspace_controller`.

    Returns
    -------
    (n,) ndarray
        Joint torques (N, N m).

    Raises
    ------
    ValueError
        Gains failing :func:`check_gains`, inputs of the wrong size or not finite, an unknown
        pullback or weighting, or a non-finite result.

    Examples
    --------
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator(); q = np.array([0, 0, 0, 0, 0.6, -3, 0.3, 1, 0.2])
    >>> tau = workspace_torque(robot, q, np.zeros(9), robot.fk(q), np.zeros(6), np.zeros(6),
    ...                        np.eye(3), np.eye(3), np.eye(6))
    >>> bool(np.allclose(tau, robot.gravity(q)))   # at rest on the reference: gravity only
    True
    """
    check_gains(K1, K2, KD)
    n = robot.nq
    q, dq = robot._check_numeric(q, "q"), robot._check_numeric(dq, "dq")
    if pullback not in PULLBACKS or weighting not in WEIGHTINGS:
        raise ValueError(f"pullback, weighting: expected one of {PULLBACKS}, {WEIGHTINGS}, got "
                         f"{pullback!r}, {weighting!r}")
    lim = (Limits() if limits is None else limits).vectors(robot)
    args = [q, dq, check_numeric(gr, "pose", "gr"), check_numeric(Xr, "vec6", "Xr"),
            check_numeric(dXr, "vec6", "dXr"), np.asarray(K1, float), np.asarray(K2, float),
            np.asarray(KD, float), _vector(w, n, "w", True, 1.0),
            _vector(k_null, n, "k_null"), _vector(d_null, n, "d_null"),
            _vector(q_nominal, n, "q_nominal", default=q) if q_nominal is not None else q]
    out = workspace_controller(robot, pullback, weighting)(*args, *lim.values())
    tau = to_numpy(out[4 if unclipped else 0])
    if not np.all(np.isfinite(tau)):
        raise ValueError("workspace_torque: the result is not finite (J singular?)")
    return tau


def joint_torque(robot, q, dq, q_r, dq_r, ddq_r, Kp, Kd, tau_max=None) -> np.ndarray:
    """Numeric front door of :func:`joint_controller` (eq. 22 plus PD): the torque (n,), clipped
    to ``tau_max`` (default: the robot's effort limits; ``np.inf``: not clipped).
    Kp, Kd: scalars or n-vectors of non-negative gains.

    Parameters
    ----------
    robot : symse3.robot.Robot
    q, dq, q_r, dq_r, ddq_r : (n,) array_like
        Measured joints and rates; the reference and its derivatives.
    Kp, Kd : float or (n,) array_like
        Non-negative PD gains.
    tau_max : (n,) array_like, optional
        Effort limits (default: ``robot.effort_limit``; ``np.inf``: not clipped).

    Returns
    -------
    (n,) ndarray
        Joint torques (N, N m).

    Raises
    ------
    ValueError
        Inputs of the wrong size or not finite, or negative gains.

    Examples
    --------
    >>> from symse3.robot import mobile_manipulator
    >>> robot, z = mobile_manipulator(), np.zeros(9)
    >>> q = np.array([0, 0, 0, 0, 0.6, -3, 0.3, 1, 0.2])
    >>> bool(np.allclose(joint_torque(robot, q, z, q, z, z, 1.0, 1.0), robot.gravity(q)))
    True
    """
    n = robot.nq
    vals = [robot._check_numeric(x, name) for x, name in
            ((q, "q"), (dq, "dq"), (q_r, "q_r"), (dq_r, "dq_r"), (ddq_r, "ddq_r"))]
    gains = [_vector(K, n, name) for K, name in ((Kp, "Kp"), (Kd, "Kd"))]
    if any(np.any(k < 0) for k in gains):
        raise ValueError("Kp, Kd: expected non-negative gains")
    tmax = Limits(tau_max=tau_max).vectors(robot)["tau_max"]
    return to_numpy(joint_controller(robot)(*vals, *gains, tmax)[0])
