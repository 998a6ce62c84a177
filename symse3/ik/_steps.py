"""The IK pass as CasADi Functions: the joint rate of eqs. (21) and (26), one sample interval,
the whole pass over the samples, and the measures along it (paper Section 6.2.3, steps 4-5).

All SX/MX, built once per robot and structural choice (objective names, weighting, integrator)
and cached; the numbers (gains, objective weights, weight factors) are the parameter vector p,
laid out as ``_GAINS``, then the weights of the OBJECTIVES, then nq weight factors. The
formulas: :mod:`symse3.ik`, which re-exports these Functions; its ``track`` runs them.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from symse3 import codegen, se3
from symse3.redundancy import (
    OBJECTIVES,
    WEIGHTINGS,
    _scalings,
    _weights,
    objective,
    weighted_pseudoinverse,
)

__all__ = ["INTEGRATORS", "joint_rate", "step_function", "pass_function", "compiled_pass",
           "measures_function"]

INTEGRATORS = ("rk4", "euler")
# Layout of the parameter vector of the step and pass Functions.
_GAINS = ("feedback_gain", "k0", "damping", "mu0", "length")
_FACTORS = len(_GAINS) + len(OBJECTIVES)  # then the objective weights, then the weight factors


def joint_rate(robot, q, V, params, objective_kind, weighting: str):
    """The joint rate ``J^# V + (I - J^# J) z`` of eqs. (21) and (26), an SX expression.

    ``params`` as in :func:`step_function`; V is the commanded body twist (feedback already
    applied); ``z = -k0 c W^-1 grad psi``, psi the weighted sum of the objectives named in
    ``objective_kind`` (a :meth:`Settings.objective_key`, or None for no null-space term).

    Parameters
    ----------
    robot : symse3.robot.Robot
        The robot (``symse3.robot.mobile_manipulator()`` or ``Robot.from_urdf``).
    q : casadi.SX
        Joints (nq,).
    V : casadi.SX
        Commanded body twist (6,), (omega, v).
    params : casadi.SX
        The parameter vector p of :func:`step_function`.
    objective_kind : str or None
        :meth:`Settings.objective_key`: the objectives' names joined by ``_`` (e.g.
        ``"condition"``, ``"condition_joint_limits"``), or None for no null-space term.
    weighting : {"inertia", "constant"}
        ``W = diag(M(q)) * factors`` or ``W = diag(factors)``.

    Returns
    -------
    casadi.SX
        The joint rate (nq,).

    Examples
    --------
    >>> import casadi as ca
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> q, V, p = ca.SX.sym("q", 9), ca.SX.sym("V", 6), ca.SX.sym("p", 8 + 9)
    >>> joint_rate(robot, q, V, p, "condition", "inertia").shape
    (9, 1)
    """
    k0, damping, mu0, length = params[1], params[2], params[3], params[4]
    factors = params[_FACTORS:]
    w = _weights(robot, q, weighting, factors)
    J = robot.jacobian(q)
    Jp, _, _ = weighted_pseudoinverse(J, w, length, damping, mu0)
    rate = Jp @ V
    if objective_kind is not None:
        psi = sum((params[len(_GAINS) + i] * objective(robot, q, name, length)
                   for i, name in enumerate(OBJECTIVES) if name in objective_kind), ca.SX(0))
        _, D = _scalings(robot, length)
        c = ca.sum1(ca.diag(D) ** 2 * w) / robot.nq
        z = -k0 * c * ca.gradient(psi, q) / w
        rate = rate + z - Jp @ (J @ z)
    return rate


def _check_key(key) -> None:
    valid = {"_".join(c for c, keep in zip(OBJECTIVES, mask, strict=True) if keep)
             for mask in np.ndindex(*([2] * len(OBJECTIVES)))} - {""}
    if key is not None and key not in valid:
        raise ValueError(f"objective: expected None or one of {sorted(valid)}, got {key!r}")


@functools.cache
def step_function(robot, objective_kind, weighting: str, integrator: str) -> ca.Function:
    """One sample interval of the IK pass (eq. 26 with eq. 21's null-space term) as SX Function.

    ``ik_step(q, g, V, h, p) -> (q_next, e)``: q the joints at t_k, g = gamma_r(t_k) (4x4), V
    the held body twist V_k (eq. 24), h the interval length, p = (feedback_gain, k0, damping,
    mu0, length, the weights of the OBJECTIVES, weight factors (nq)); e = log(g^-1 fk(q)) the
    pose error at t_k and q_next the joints at t_k + h, integrating
    ``qdot = J^#(V - K e / h) + (I - J^# J) z`` with ``integrator``.

    Parameters
    ----------
    robot : symse3.robot.Robot
        The robot (``symse3.robot.mobile_manipulator()`` or ``Robot.from_urdf``).
    objective_kind : str or None
        :meth:`Settings.objective_key`: the objectives' names joined by ``_`` (e.g.
        ``"condition"``, ``"condition_joint_limits"``), or None for no null-space term.
    weighting : {"inertia", "constant"}
        ``W = diag(M(q)) * factors`` or ``W = diag(factors)``.
    integrator : {"rk4", "euler"}
        Integration over each sample interval.

    Returns
    -------
    casadi.Function
        ``(q (nq,), g (4, 4), V (6,), h (1,), p) -> (q_next (nq,), e (6,))``.

    Raises
    ------
    ValueError
        An unknown objective key, weighting or integrator.

    Examples
    --------
    >>> from symse3.robot import mobile_manipulator
    >>> step_function(mobile_manipulator(), "condition", "inertia", "rk4").name_out()
    ['q_next', 'e']
    """
    _check_key(objective_kind)
    if weighting not in WEIGHTINGS or integrator not in INTEGRATORS:
        raise ValueError(f"weighting, integrator: expected one of {WEIGHTINGS}, {INTEGRATORS}, "
                         f"got {weighting!r}, {integrator!r}")
    n = robot.nq
    q, g, V = ca.SX.sym("q", n), ca.SX.sym("g", 4, 4), ca.SX.sym("V", 6)
    h, p = ca.SX.sym("h"), ca.SX.sym("p", _FACTORS + n)
    fk = robot.fk(q)
    Rg, pg = g[:3, :3], g[:3, 3]
    rel = ca.vertcat(ca.horzcat(Rg.T @ fk[:3, :3], Rg.T @ (fk[:3, 3] - pg)), ca.DM([[0, 0, 0, 1]]))
    e = se3.log(rel)
    qs = ca.SX.sym("qs", n)
    Vcmd = V - p[0] * e / h
    rate = ca.Function("rate", [qs, V, p], [joint_rate(robot, qs, V, p, objective_kind,
                                                        weighting)])
    if integrator == "euler":
        q_next = q + h * rate(q, Vcmd, p)
    else:
        k1 = rate(q, Vcmd, p)
        k2 = rate(q + h / 2 * k1, Vcmd, p)
        k3 = rate(q + h / 2 * k2, Vcmd, p)
        k4 = rate(q + h * k3, Vcmd, p)
        q_next = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    name = f"ik_step_{robot.name}_{objective_kind}_{weighting}_{integrator}"
    return ca.Function(name, [q, g, V, h, p], [q_next, e], ["q", "g", "V", "h", "p"],
                       ["q_next", "e"])


@functools.cache
def pass_function(robot, steps: int, objective_kind, weighting: str,
                  integrator: str) -> ca.Function:
    """The whole IK pass over ``steps`` sample intervals as ONE casadi.Function (eq. 26).

    ``ik_pass(q0, poses, twists, h, p) -> (q, e)``: q0 (nq), poses (4, 4 (K+1)) the samples
    gamma_r(t_k) side by side, twists (6, K) the held V_k, h (1, K) the interval lengths, p as in
    :func:`step_function`; q (nq, K+1) the joints and e (6, K+1) the pose errors at the samples.
    A ``mapaccum`` of :func:`step_function`; code-generates to C (:func:`compiled_pass`).

    Parameters
    ----------
    robot : symse3.robot.Robot
        The robot (``symse3.robot.mobile_manipulator()`` or ``Robot.from_urdf``).
    steps : int
        Number K of sample intervals, >= 1.
    objective_kind : str or None
        :meth:`Settings.objective_key`: the objectives' names joined by ``_`` (e.g.
        ``"condition"``, ``"condition_joint_limits"``), or None for no null-space term.
    weighting : {"inertia", "constant"}
        ``W = diag(M(q)) * factors`` or ``W = diag(factors)``.
    integrator : {"rk4", "euler"}
        Integration over each sample interval.

    Returns
    -------
    casadi.Function
        ``(q0, poses, twists, h, p) -> (q (nq, K+1), e (6, K+1))``.

    Raises
    ------
    ValueError
        steps not a positive int, or as :func:`step_function`.

    Examples
    --------
    >>> from symse3.robot import mobile_manipulator
    >>> f = pass_function(mobile_manipulator(), 10, None, "constant", "euler")
    >>> f.size_in("poses"), f.size_out("q")
    ((4, 44), (9, 11))
    """
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps: expected a positive int, got {steps!r}")
    n = robot.nq
    step = step_function(robot, objective_kind, weighting, integrator)
    acc = step.mapaccum("ik_steps", steps)
    q0, poses = ca.MX.sym("q0", n), ca.MX.sym("poses", 4, 4 * (steps + 1))
    twists, h = ca.MX.sym("twists", 6, steps), ca.MX.sym("h", 1, steps)
    p = ca.MX.sym("p", _FACTORS + n)
    Q, E = acc(q0, poses[:, : 4 * steps], twists, h, ca.repmat(p, 1, steps))
    # the error at the last sample (the step only measures the error where it starts)
    _, e_last = step(Q[:, -1], poses[:, 4 * steps:], twists[:, -1], h[-1], p)
    name = f"ik_pass_{robot.name}_{objective_kind}_{weighting}_{integrator}_{steps}"
    return ca.Function(name, [q0, poses, twists, h, p],
                       [ca.horzcat(q0, Q), ca.horzcat(E, e_last)],
                       ["q0", "poses", "twists", "h", "p"], ["q", "e"])


@functools.cache
def compiled_pass(robot, steps: int, objective_kind, weighting: str, integrator: str):
    """The generated C of :func:`pass_function`, the IK pass of eq. (26) (symse3.codegen, cached
    on disk), loaded as a casadi.Function.

    Parameters
    ----------
    robot : symse3.robot.Robot
        The robot (``symse3.robot.mobile_manipulator()`` or ``Robot.from_urdf``).
    steps, objective_kind, weighting, integrator
        As :func:`pass_function`.

    Returns
    -------
    casadi.Function
        The same inputs and outputs as :func:`pass_function`, evaluated in compiled C.

    Raises
    ------
    ValueError
        As :func:`pass_function`.
    symse3.codegen.CompilerNotFound, symse3.codegen.CompileError
        No C compiler, or the compiler failed.

    Examples
    --------
    >>> from symse3.robot import mobile_manipulator
    >>> compiled_pass(mobile_manipulator(), 4, None, "constant", "euler").n_in()
    5
    """
    f = pass_function(robot, steps, objective_kind, weighting, integrator)
    return codegen.build([f], f.name())[f.name()]


@functools.cache
def measures_function(robot, length: float = 0.5) -> ca.Function:
    """``ik_measures(q) -> (condition, manipulability)`` of the normalised Jacobian: the
    Frobenius condition number and ``sqrt(det B)``, the secondary objectives of eq. (21) (see
    :func:`objective`).

    Parameters
    ----------
    robot : symse3.robot.Robot
        The robot (``symse3.robot.mobile_manipulator()`` or ``Robot.from_urdf``).
    length : float
        Characteristic length l (m).

    Returns
    -------
    casadi.Function
        ``q (nq,) -> (condition (1,), manipulability (1,))``.

    Examples
    --------
    >>> from symse3.robot import mobile_manipulator
    >>> q0 = [0, 0, 0, 0, 0.5, -2.2, 0.3, 0.8, 0.2]
    >>> cond, manip = measures_function(mobile_manipulator())(q0)
    >>> float(cond) >= 1.0, float(manip) > 0.0
    (True, True)
    """
    q = ca.SX.sym("q", robot.nq)
    return ca.Function("ik_measures", [q], [objective(robot, q, "condition", length),
                                            -objective(robot, q, "manipulability", length)],
                       ["q"], ["condition", "manipulability"])


@functools.cache
def _mu_function(robot, weighting: str) -> ca.Function:
    q, p = ca.SX.sym("q", robot.nq), ca.SX.sym("p", _FACTORS + robot.nq)
    w = _weights(robot, q, weighting, p[_FACTORS:])
    _, mu, lam2 = weighted_pseudoinverse(robot.jacobian(q), w, p[4], p[2], p[3])
    return ca.Function("ik_mu", [q, p], [mu, lam2])
