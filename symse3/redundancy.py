"""Redundancy resolution (eqs. 21, 26): the weighted, damped pseudoinverse of the Jacobian and the
secondary objectives that act in its null space, as SX expressions.

* ``J^# = W^-1 J^T (J W^-1 J^T + lambda^2 C)^-1``: the weighted pseudoinverse (the minimum of
  ``qdot^T W qdot`` subject to ``J qdot = V``), damped near singularities. ``W = I`` gives the
  Moore-Penrose pseudoinverse of eq. (26); the default ``W = diag(M(q))`` (the diagonal of the
  joint-space inertia, evaluated along the path) makes the 150 kg base cost more than the arm,
  "reflecting the different inertia of the two parts of the system" (Section 6.2.3).
* Damping (Nakamura & Hanafusa 1986): with ``A = S J W^-1 J^T S`` (``S = diag(I, I/l)``, l a
  characteristic length, so every row is a rate in 1/s) and the normalised manipulability
  ``mu = sqrt(det A) / (tr A / 6)^3`` in [0, 1] (1 iff A is isotropic),
  ``lambda^2 = damping^2 (1 - (mu / mu0)^2) tr(A) / 6`` when ``mu < mu0``, else 0, and
  ``C = diag(I, l^2 I)``: the damping is relative to the mean eigenvalue of A, in the same
  normalised units, so ``damping`` and ``mu0`` are dimensionless and independent of the scale of
  W. Away from singularities (``mu >= mu0``) J^# is exact and ``J J^# = I``.
* Null space (eq. 21): ``(I - J^# J)`` projects ``z`` onto the self-motions (``J (I - J^# J) = 0``
  when undamped), so the secondary objective psi does not move the end effector. ``z`` is the
  steepest descent of psi in the metric W, scaled by ``c`` = the mean diagonal of
  ``D W D`` (``D = diag(l, l, 1, ...)`` scales prismatic joints to radians-like units), so that
  ``k0`` is a rate in 1/s independent of the scale of W. The gradient is CasADi AD.
* Objectives psi (all minimised, of the normalised Jacobian ``Jn = S J D``, ``B = Jn Jn^T``):
  ``"condition"``: the Frobenius condition number ``sqrt(tr B tr B^-1) / 6`` (>= 1, = 1 iff
  isotropic) -- a smooth stand-in for the paper's ratio of extreme singular values, which is not
  differentiable where singular values cross; ``"manipulability"``: ``-sqrt(det B)``
  (Yoshikawa); ``"joint_limits"``: ``sum_i ((q_i - mid_i) / range_i)^2 / (2 n)`` (Liegeois).

Used by the IK (:mod:`symse3.ik`) and by the pull-backs of the workspace controllers
(:mod:`symse3.control.pullback`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3 import _spd

__all__ = ["OBJECTIVES", "WEIGHTINGS", "objective", "weighted_pseudoinverse",
           "singularity_damping"]

OBJECTIVES = ("condition", "manipulability", "joint_limits")
#: "inertia": W = diag(factors) diag(M(q)); "constant": W = diag(factors).
WEIGHTINGS = ("inertia", "constant")

# Regularisation of the Cholesky factorisations, relative to the mean eigenvalue: keeps them
# finite at an exact singularity (mu then reads about 1e-6 instead of 0).
_EPS = 1e-12


def _regularised(A):
    """A + eps (tr A / n) I: SPD even at an exact singularity."""
    n = A.shape[0]
    return A + _EPS * (ca.trace(A) / n) * ca.SX.eye(n)


def _scalings(robot, length):
    """(S, D): task rows (omega, v / l) and joint columns (prismatic * l) to common units."""
    S = ca.diag(ca.vertcat(ca.SX.ones(3), ca.SX.ones(3) / length))
    D = ca.diag(ca.vertcat(*[length if j.kind == "prismatic" else ca.SX(1)
                             for j in robot.chain.joints]))
    return S, D


def _normalised_jacobian(robot, q, length):
    S, D = _scalings(robot, length)
    return S @ robot.jacobian(q) @ D


def objective(robot, q, kind: str, length=0.5):
    """The secondary objective psi(q) of eq. (21) (minimised), as an SX expression.

    Of the normalised Jacobian ``Jn = diag(I, I/l) J diag(D)`` (module docstring),
    ``B = Jn Jn^T``: ``"condition"`` ``sqrt(tr B tr B^-1) / 6``; ``"manipulability"``
    ``-sqrt(det B)``; ``"joint_limits"`` ``sum ((q - mid) / range)^2 / (2 n)`` over the joints
    with finite limits.

    Parameters
    ----------
    robot : symse3.robot.Robot
        The robot (``symse3.robot.mobile_manipulator()`` or ``Robot.from_urdf``).
    q : casadi.SX
        Joint symbols (nq,).
    kind : {"condition", "manipulability", "joint_limits"}
    length : float
        Characteristic length l (m).

    Returns
    -------
    casadi.SX
        Scalar expression of q.

    Raises
    ------
    ValueError
        An unknown kind.

    Examples
    --------
    >>> import casadi as ca
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> q = ca.SX.sym("q", robot.nq)
    >>> psi = ca.Function("psi", [q], [objective(robot, q, "condition")])
    >>> float(psi([0, 0, 0, 0, 0.5, -2.2, 0.3, 0.8, 0.2])) >= 1.0
    True
    """
    if kind == "joint_limits":
        finite = np.isfinite(robot.lower) & np.isfinite(robot.upper)
        mid = 0.5 * (robot.lower + robot.upper)
        span = robot.upper - robot.lower
        terms = [((q[i] - mid[i]) / span[i]) ** 2 for i in np.flatnonzero(finite)]
        return sum(terms, ca.SX(0)) / (2 * robot.nq)
    Jn = _normalised_jacobian(robot, q, length)
    B = _regularised(Jn @ Jn.T)
    Binv, det = _spd.inverse_det(B)
    if kind == "condition":
        return ca.sqrt(ca.trace(B) * ca.trace(Binv)) / 6
    if kind == "manipulability":
        return -ca.sqrt(det)
    raise ValueError(f"objective: expected one of {OBJECTIVES}, got {kind!r}")


def _weights(robot, q, weighting: str, factors):
    if weighting == "inertia":
        return factors * ca.diag(robot.mass_matrix(q))
    return factors


def weighted_pseudoinverse(J, w, length, damping, mu0):
    """The damped weighted pseudoinverse of eq. (26) and its damping measure, SX expressions.

    ``J^# = W^-1 J^T (J W^-1 J^T + lambda^2 C)^-1`` with ``W = diag(w)``,
    ``C = diag(I, l^2 I)`` and ``lambda^2 = damping^2 (1 - (mu/mu0)^2) tr(A)/6`` for
    ``mu < mu0`` (Nakamura-Hanafusa), ``A = S J W^-1 J^T S``, ``mu = sqrt(det A)/(tr A/6)^3``.
    Returns ``(J^#, mu, lambda^2)``.

    Parameters
    ----------
    J : (6, n) casadi.SX
        Body Jacobian, rows (omega, v).
    w : (n,) casadi.SX or array_like
        Positive joint weights (the diagonal of W).
    length : float or casadi.SX
        Characteristic length l (m).
    damping, mu0 : float or casadi.SX
        lambda0 and the threshold of the damping rule.

    Returns
    -------
    tuple of casadi.SX
        ``J^#`` (n, 6), the measure mu (1,) in [0, 1] and lambda^2 (1,).

    Examples
    --------
    >>> import casadi as ca
    >>> J = ca.SX(np.hstack([np.eye(6), np.eye(6)[:, :1]]))       # 7 joints, the 7th = the 1st
    >>> Jp, mu, lam2 = weighted_pseudoinverse(J, np.ones(7), 0.5, 0.1, 0.02)
    >>> bool(np.allclose(np.array(ca.evalf(J @ Jp)), np.eye(6)))
    True
    """
    Winv = ca.diag(1 / w)
    A0 = J @ Winv @ J.T
    mu, lam2, C = singularity_damping(A0, length, damping, mu0)
    Ainv, _ = _spd.inverse_det(A0 + lam2 * C)
    return Winv @ J.T @ Ainv, mu, lam2


def singularity_damping(A0, length, damping, mu0, measured=None):
    """The damping rule of eq. (26)'s pseudoinverse (Nakamura-Hanafusa), SX expressions.

    ``A0 = J W^-1 J^T`` (6 x 6); returns ``(mu, lambda^2, C)``: the normalised manipulability
    ``mu = sqrt(det A) / (tr A / 6)^3`` of ``A = S A0 S``, ``S = diag(I, I/l)``, the damping
    ``lambda^2 = damping^2 (1 - (mu/mu0)^2) tr(A)/6`` for ``mu < mu0`` (else exactly 0), and
    ``C = diag(I, l^2 I)``, so that the damped inverse is ``W^-1 J^T (A0 + lambda^2 C)^-1``.
    ``measured``: the 6 x 6 matrix whose normalised manipulability decides (default A0), e.g.
    ``J J^T``, which unlike ``J W^-1 J^T`` does not depend on the weights (an inertia weighting
    of a heavy base and a light wrist makes A0 anisotropic far from any singularity).
    Shared by the IK and the workspace controllers (symse3.control).
    """
    S = ca.diag(ca.vertcat(ca.SX.ones(3), ca.SX.ones(3) / length))
    An = _regularised(S @ A0 @ S)
    mean = ca.trace(An) / 6
    Am = An if measured is None else _regularised(S @ measured @ S)
    _, det = _spd.inverse_det(Am)
    mu = ca.sqrt(det) / (ca.trace(Am) / 6) ** 3
    lam2 = damping ** 2 * ca.fmax(0, 1 - (mu / mu0) ** 2) * mean
    C = ca.diag(ca.vertcat(ca.SX.ones(3), length ** 2 * ca.SX.ones(3)))
    return mu, lam2, C
