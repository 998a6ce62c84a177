"""The pull-back of a workspace wrench to the joints (paper Section 4.2, eqs. 20-21).

J is the 6 x n body Jacobian (X = J dq), W an SPD weight on the joints, J^# the weighted
pseudoinverse, N = I - J^# J. Both pull-backs command a joint acceleration and realise it with
the model, ``tau = M(q) ddq* + h(q, dq)`` (h = C dq + g, the bias)::

    pseudoinverse (eqs. 20-21):  ddq* = J^# f + N ddq_0
    dynamic:                     ddq* = J^# (coad(X) X + f - Jdot dq) + N ddq_0

With M = I and h = 0 the first is eqs. (20)-(21) as printed; the second makes the end effector
follow the closed loop of Prop. 3 exactly, ``Xdot = coad(X) X + f`` (docs/control.md derives
both and measures what each does on the robot). The functions take CasADi expressions or numbers.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from symse3 import _spd, redundancy, se3
from symse3._checks import SYMBOLIC, is_symbolic
from symse3._dual import to_numpy
from symse3.control.workspace import SYMMETRY_TOL

__all__ = ["WEIGHTINGS", "PULLBACKS", "weighted_pseudoinverse", "null_space_projector",
           "pullback_pseudoinverse", "pullback_dynamic", "null_space_term"]


# ---------------------------------------------------------------------------------------------
# pull-back to joint space (Section 4.2, eqs. 20-21) and the joint-space controller (eq. 22)
# ---------------------------------------------------------------------------------------------
#
# Notation: J the 6 x n body Jacobian (X = J dq), W an SPD weight on the joints, J^# the weighted
# pseudoinverse, N = I - J^# J. Both pull-backs command a joint acceleration and realise it with
# the model, tau = M(q) ddq* + h(q, dq) (h = C dq + g, the bias):
#
#   pseudoinverse (eqs. 20-21):  ddq* = J^# f + N ddq_0
#   dynamic:                     ddq* = J^# (coad(X) X + f - Jdot dq) + N ddq_0
#
# With M = I and h = 0 the first is eq. (20)-(21) as printed. The second makes the end effector
# follow the closed loop of Prop. 3 exactly, Xdot = coad(X) X + f (docs/control.md derives both
# and measures what each does on the robot).

#: The weightings of the pseudoinverse: "constant" W = diag(w); "inertia_diagonal"
#: W = diag(w * diag(M(q))); "inertia" W = diag(sqrt w) M(q) diag(sqrt w) (w = 1: the
#: dynamically consistent inverse).
WEIGHTINGS = ("constant", "inertia_diagonal", "inertia")
#: The pull-backs of the workspace wrench (:func:`workspace_controller`).
PULLBACKS = ("pinv", "dynamic")


def _spd_solve(A, B):
    if isinstance(A, ca.MX) or isinstance(B, ca.MX):
        return ca.solve(ca.MX(A), ca.MX(B))
    return _spd.solve(ca.SX(A), ca.SX(B))


def _weighted_inverse_times(W, B):
    """W^-1 B for W None (identity), an n-vector (diagonal) or an n x n SPD matrix."""
    if W is None:
        return B
    if W.shape[1] == 1:
        return ca.diag(1 / W) @ B
    return _spd_solve(W, B)


def _pinv(J, W):
    """J^#_W = W^-1 J^T (J W^-1 J^T)^-1: the minimiser of dq^T W dq subject to J dq = X."""
    Y = _weighted_inverse_times(W, J.T)
    return _spd_solve(J @ Y, Y.T).T


def _damped_pinv(J, W, damping, mu0, length):
    """(J^#, mu, lambda^2): ``W^-1 J^T (J W^-1 J^T + lambda^2 C)^-1`` with the IK's damping rule
    (:func:`symse3.redundancy.singularity_damping`), measured on ``J J^T`` (independent of the
    weights, so of the robot's mass distribution); exactly :func:`_pinv` where ``mu >= mu0``."""
    Y = _weighted_inverse_times(W, J.T)
    A = J @ Y
    mu, lam2, C = redundancy.singularity_damping(A, length, damping, mu0, measured=J @ J.T)
    return _spd_solve(A + lam2 * C, Y.T).T, mu, lam2


def _pullback_pinv(J, f, M, h, null, W, Jp=None):
    Jp = _pinv(J, W) if Jp is None else Jp
    ddq = Jp @ f
    if null is not None:
        ddq = ddq + null - Jp @ (J @ null)
    return ddq if M is None else M @ ddq + h


def _pullback_dynamic(J, Jdot_dq, X, f, M, h, null, W, Jp=None):
    Jp = _pinv(J, W) if Jp is None else Jp
    ddq = Jp @ (se3.coad(X) @ X + f - Jdot_dq)
    if null is not None:
        ddq = ddq + null - Jp @ (J @ null)
    return M @ ddq + h


# --- numeric front door for the joint-space functions (sizes depend on n) --------------------

@functools.cache
def _numeric_function(name: str, shapes: tuple, present: tuple) -> ca.Function:
    builder = _JOINT_BUILDERS[name]
    syms = [ca.SX.sym(f"a{i}", *s) if p else None
            for i, (s, p) in enumerate(zip(shapes, present, strict=True))]
    out = builder(*syms)
    return ca.Function(f"control_{name}", [s for s in syms if s is not None], [out])


def _as_column(x, name):
    a = np.asarray(x.full() if isinstance(x, ca.DM) else x, dtype=float)
    if a.ndim == 1:
        a = a.reshape(-1, 1)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite numbers, got {a.ravel().tolist()}")
    return a


def _joint_call(name, args, specs):
    """Evaluate a joint-space builder with checked numbers (or return its expression).

    ``specs`` are (argument name, expected shape with "n" for the joint count, optional?). A
    weight W may be an n-vector (diagonal) or an n x n matrix.
    """
    if is_symbolic(*[a for a in args if a is not None]):
        fixed = []
        for a, (arg, _, _) in zip(args, specs, strict=True):
            if a is not None and not isinstance(a, SYMBOLIC):
                a = ca.DM(_as_column(a, arg))
            elif a is not None and arg not in ("J", "M") and a.shape[0] == 1 < a.shape[1]:
                a = a.T  # a row vector given for a column
            fixed.append(a)
        return _JOINT_BUILDERS[name](*fixed)
    J = _as_column(args[0], specs[0][0])
    if J.shape[0] != 6 or J.shape[1] < 6:
        raise ValueError(f"J: expected a 6 x n Jacobian with n >= 6, got shape {J.shape}")
    n = J.shape[1]
    values = []
    for a, (arg, shape, optional) in zip(args, specs, strict=True):
        if a is None:
            if not optional:
                raise ValueError(f"{arg}: required")
            values.append(None)
            continue
        v = _as_column(a, arg)
        if arg == "W" and v.shape == (n, n):
            expected = (n, n)
            if np.max(np.abs(v - v.T)) > SYMMETRY_TOL * max(1.0, np.abs(v).max()) or \
                    np.linalg.eigvalsh(v)[0] <= 0:
                raise ValueError("W: expected a symmetric positive definite n x n matrix")
        else:
            expected = tuple(n if s == "n" else s for s in shape)
            if arg == "W" and v.shape == (n, 1) and np.any(v <= 0):
                raise ValueError(f"W: expected positive weights, got {v.ravel().tolist()}")
        if v.shape != expected:
            raise ValueError(f"{arg}: expected shape {expected}{' or (n, n)' if arg == 'W' else ''}"
                             f", got {v.shape}")
        values.append(v)
    f = _numeric_function(name, tuple(v.shape if v is not None else (0, 0) for v in values),
                          tuple(v is not None for v in values))
    out = to_numpy(f(*[v for v in values if v is not None]))
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name}: the result is not finite (J singular?)")
    return out


_JOINT_BUILDERS = {
    "pinv": _pinv,
    "projector": lambda J, W: ca.DM.eye(J.shape[1]) - _pinv(J, W) @ J,
    "pullback_pinv": _pullback_pinv,
    "pullback_dynamic": _pullback_dynamic,
}


def weighted_pseudoinverse(J, W=None):
    """The weighted pseudoinverse ``J^# = W^-1 J^T (J W^-1 J^T)^-1`` of eqs. (20), (21) and
    (26): ``dq = J^# X`` minimises ``dq^T W dq`` subject to ``J dq = X``, and ``J J^# = I``.

    ``W``: None (identity: Moore-Penrose), n positive weights (diagonal) or an n x n SPD matrix
    (``W = M(q)``: the dynamically consistent inverse). J is 6 x n with full row rank (no
    damping: near a singularity the result grows without bound).

    Parameters
    ----------
    J : (6, n) array_like or casadi.SX/MX
        Body Jacobian (rows (omega, v)), n >= 6, full row rank.
    W : None, (n,) or (n, n) array_like, or casadi.SX/MX
        Joint weights: None (identity), n positive weights, or an SPD matrix.

    Returns
    -------
    (n, 6) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input of the wrong shape or not finite, weights that are not positive (definite),
        or a non-finite result (J singular).

    Examples
    --------
    >>> J = np.hstack([np.eye(6), np.eye(6)[:, :1]])       # joint 7 duplicates joint 1
    >>> weighted_pseudoinverse(J, np.r_[1.0, np.ones(5), 3.0])[[0, 6], 0].round(6)  # 3 : 1 split
    array([0.75, 0.25])
    """
    return _joint_call("pinv", (J, W), (("J", (6, "n"), False), ("W", ("n", 1), True)))


def null_space_projector(J, W=None):
    """``N = I - J^# J`` (eq. 21): ``J N = 0``, so ``N z`` moves the joints without moving the
    end effector (a self-motion); ``N`` is the W-orthogonal projector onto the null space of J.

    Parameters
    ----------
    J : (6, n) array_like or casadi.SX/MX
        Body Jacobian (rows (omega, v)), n >= 6, full row rank.
    W : None, (n,) or (n, n) array_like, or casadi.SX/MX
        Joint weights: None (identity), n positive weights, or an SPD matrix.

    Returns
    -------
    (n, n) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input of the wrong shape or not finite, weights that are not positive (definite),
        or a non-finite result (J singular).

    Examples
    --------
    >>> J = np.hstack([np.eye(6), np.eye(6)[:, :1]])
    >>> bool(np.abs(J @ null_space_projector(J)).max() < 1e-15)
    True
    """
    return _joint_call("projector", (J, W), (("J", (6, "n"), False), ("W", ("n", 1), True)))


def pullback_pseudoinverse(J, f, M=None, h=None, null=None, W=None):
    """The pull-back of the workspace wrench by the pseudoinverse, eqs. (20)-(21) (Section 4.2):

    ``tau = M (J^# f + (I - J^# J) null) + h``.

    With ``M = None`` (identity) and ``h = None`` (zero) this is the formula as printed,
    ``tau = J^# f + (I - J^# J) tau'``, which the paper writes "since M_dg = I": f, a covector of
    the unit-inertia body, is identified with the end-effector acceleration, J^# maps it to a
    joint acceleration, and that is a torque only for a unit joint-space inertia. On a robot,
    pass its ``M(q)`` and bias ``h = C(q, dq) dq + g(q)``: the joint acceleration ``J^# f`` is
    then realised exactly and the end effector accelerates as ``Xdot = f + Jdot dq`` (not the
    ``coad(X) X + f`` of Prop. 3; see :func:`pullback_dynamic`, docs/control.md). ``null`` is the
    null-space term ``tau' = ddq_0`` (e.g. :func:`null_space_term`), projected by
    ``I - J^# J``. ``W`` as in :func:`weighted_pseudoinverse`.

    Parameters
    ----------
    J : (6, n) array_like or casadi.SX/MX
        Body Jacobian.
    f : (6,) array_like or casadi.SX/MX
        Workspace wrench (torque, force) per unit inertia.
    M : (n, n) array_like or casadi.SX/MX, optional
        Joint-space inertia (with h).
    h : (n,) array_like or casadi.SX/MX, optional
        Bias ``C(q, dq) dq + g(q)`` (with M).
    null : (n,) array_like or casadi.SX/MX, optional
        Null-space joint acceleration ``ddq_0``.
    W : None, (n,) or (n, n) array_like, or casadi.SX/MX
        As :func:`weighted_pseudoinverse`.

    Returns
    -------
    (n,) ndarray or (n, 1) casadi expression
        Joint torques (N, N m), or accelerations when M and h are None.

    Raises
    ------
    ValueError
        M without h (or h without M), or as :func:`weighted_pseudoinverse`.

    Examples
    --------
    >>> J = np.hstack([np.eye(6), np.zeros((6, 3))]); f = np.arange(6.0)
    >>> pullback_pseudoinverse(J, f, null=np.ones(9)).round(12)   # the null space: joints 7-9
    array([0., 1., 2., 3., 4., 5., 1., 1., 1.])
    """
    if (M is None) != (h is None):
        raise ValueError("M, h: give both (the robot's model) or neither (eq. 20 as printed)")
    return _joint_call("pullback_pinv", (J, f, M, h, null, W), (
        ("J", (6, "n"), False), ("f", (6, 1), False), ("M", ("n", "n"), True),
        ("h", ("n", 1), True), ("null", ("n", 1), True), ("W", ("n", 1), True)))


def pullback_dynamic(J, Jdot_dq, X, f, M, h, null=None, W=None):
    """The dynamically consistent pull-back of the workspace wrench f = f_FF + f_PD (Prop. 3 on
    the robot, Sections 4.2 and 6.3):

    ``ddq* = J^# (coad(X) X + f - Jdot dq) + (I - J^# J) null``,  ``tau = M ddq* + h``.

    The commanded end-effector acceleration is ``coad(X) X + f``, the right-hand side of the
    unit-inertia plant ``Xdot = coad(X) X + f`` of Prop. 3; with a perfect model (M, h = bias,
    Jdot dq of the robot) and J of full row rank, ``Xdot = J ddq + Jdot dq`` equals it exactly, so
    the end effector's error dynamics are those of the rigid body, ``Xdot_e + nabla_X X_e =
    f_PD``, and the null-space term does not change them (``J (I - J^# J) = 0``).

    Parameters
    ----------
    J : (6, n) array_like or casadi.SX/MX
        Body Jacobian.
    Jdot_dq : (6,) array_like or casadi.SX/MX
        ``Jdot(q, dq) dq``.
    X : (6,) array_like or casadi.SX/MX
        End-effector body twist (omega, v).
    f : (6,) array_like or casadi.SX/MX
        Workspace wrench f_FF + f_PD (torque, force) per unit inertia.
    M : (n, n) array_like or casadi.SX/MX
        Joint-space inertia.
    h : (n,) array_like or casadi.SX/MX
        Bias ``C(q, dq) dq + g(q)``.
    null : (n,) array_like or casadi.SX/MX, optional
        Null-space joint acceleration.
    W : None, (n,) or (n, n) array_like, or casadi.SX/MX
        As :func:`weighted_pseudoinverse`.

    Returns
    -------
    (n,) ndarray or (n, 1) casadi expression
        Joint torques (N, N m).

    Raises
    ------
    ValueError
        Numeric input of the wrong shape or not finite, weights that are not positive (definite),
        or a non-finite result (J singular).

    Examples
    --------
    >>> J = np.hstack([np.eye(6), np.zeros((6, 3))]); Z = np.zeros(6)
    >>> tau = pullback_dynamic(J, Z, Z, np.ones(6), 2 * np.eye(9), np.ones(9))
    >>> tau.round(12)                       # M J^# f + h
    array([3., 3., 3., 3., 3., 3., 1., 1., 1.])
    """
    return _joint_call("pullback_dynamic", (J, Jdot_dq, X, f, M, h, null, W), (
        ("J", (6, "n"), False), ("Jdot_dq", (6, 1), False), ("X", (6, 1), False),
        ("f", (6, 1), False), ("M", ("n", "n"), False), ("h", ("n", 1), False),
        ("null", ("n", 1), True), ("W", ("n", 1), True)))


def null_space_term(q, dq, q_nominal, stiffness, damping, dq_ref=None):
    """The null-space term of eq. (21): ``tau' = -d psi - K_d (dq - dq_ref)``.

    ``psi = 1/2 sum_i k_i (q_i - q_nominal_i)^2`` is the auxiliary function (a posture; with
    q_nominal the middle of the joint ranges, a distance to the joint limits), minimised, so
    ``tau'`` is minus its differential; the damping on the joint velocity error (the paper: "an
    extra damping term ... function of the error of the joint space velocities with respect to a
    reference joint velocity profile") stabilises the zero dynamics. ``stiffness`` (1/s^2) and
    ``damping`` (1/s) are scalars or n-vectors; ``dq_ref`` defaults to 0. In the workspace
    controllers dq_ref = J^# J dq, so that the damped velocity is the self-motion ``N dq``.

    Parameters
    ----------
    q, dq, q_nominal : (n,) array_like or casadi.SX/MX
        Joints, their rates, and the posture (rad or m).
    stiffness, damping : float or (n,) array_like
        k_i (1/s^2) and K_d (1/s).
    dq_ref : (n,) array_like, optional
        Reference joint rate (default 0).

    Returns
    -------
    (n,) ndarray or casadi expression
        ``tau'``, a joint acceleration.

    Raises
    ------
    ValueError
        Numeric input of inconsistent length or not finite.

    Examples
    --------
    >>> null_space_term(np.ones(3), np.ones(3), np.zeros(3), 2.0, [1.0, 0.0, 0.0])
    array([-3., -2., -2.])
    """
    args = (q, dq, q_nominal, stiffness, damping, dq_ref)
    if is_symbolic(*[a for a in args if a is not None]):
        ref = 0 if dq_ref is None else dq_ref
        return -stiffness * (q - q_nominal) - damping * (dq - ref)
    vals = [None if a is None else np.asarray(a, dtype=float) for a in args]
    n = np.size(vals[0])
    for v, name in zip(vals, ("q", "dq", "q_nominal", "stiffness", "damping", "dq_ref"),
                       strict=True):
        if v is None:
            continue
        if v.size not in ((1, n) if name in ("stiffness", "damping") else (n,)) \
                or not np.all(np.isfinite(v)):
            raise ValueError(f"{name}: expected {n} finite numbers, got {v.tolist()}")
    ref = 0.0 if vals[5] is None else vals[5].ravel()
    s, d = vals[3].ravel(), vals[4].ravel()
    return -s * (vals[0].ravel() - vals[2].ravel()) - d * (vals[1].ravel() - ref)


