"""The workspace controller of Proposition 3 (paper Section 4.1): tracking on (SE(3), M = I).

The plant is the fully actuated rigid body with unit inertia, in body twists
(docs/conventions.md)::

    gdot = g X,        Xdot = coad(X) X + f          (Euler-Poincare, M = I)

and the controller is ``f = f_FF + f_PD`` built on the right group error
``gamma_e = gamma_r^-1 gamma`` (eq. 15), whose body velocity is
``X_e = X - Ad_{gamma_e^-1} X_r`` (eq. 16), and on the error function phi of eq. (17). With
``Y_r = Ad_{gamma_e^-1} X_r`` (the reference twist seen from gamma) and the Levi-Civita
connection of M = I, ``nabla_X Y = 1/2 ([X, Y] - coad(X) Y - coad(Y) X)`` (Prop. 1)::

    f_FF = dY_r/dt + nabla_X Y_r
         = -1/2 (ad_X Y_r + coad(X) Y_r + coad(Y_r) X) + Ad_{gamma_e^-1} dX_r     (eq. 18)
    f_PD = -eta - K_D X_e,   eta = (vee(K1 R_e), R_e^T K2 p_e)                     (eq. 19)

where eta is the covector of d phi (``d/dt phi = eta . X_e``). Then
``Xdot_e + nabla_X X_e = f_PD`` and ``V = phi + 1/2 |X_e|^2`` has ``dV/dt = -X_e^T K_D X_e``.
The derivation, and the places where the printed paper differs (R_e of eq. 17, the subscripts of
eq. 18, the sign of ad* in eq. 11, the sign, factor and R_r of eq. 19), are in docs/control.md.

Every function accepts CasADi SX/MX (returns an expression) or numbers (returns numpy through a
cached ``casadi.Function``, available as ``fn.function()``). Numeric gains are checked
(:func:`check_gains`); symbolic gains (for generated C with gains as inputs) are not.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from symse3 import ik, limits, se3, so3
from symse3._dual import SYMBOLIC, check_numeric, dual, is_symbolic, to_numpy
from symse3.limits import Limits

__all__ = ["check_gains", "group_error", "transported_reference", "velocity_error",
           "error_function", "phi_gradient", "workspace_feedforward", "workspace_feedback",
           "workspace_wrench", "lyapunov_function", "WEIGHTINGS", "PULLBACKS",
           "weighted_pseudoinverse", "null_space_projector", "pullback_pseudoinverse",
           "pullback_dynamic", "null_space_term", "joint_weights", "workspace_torque_expressions",
           "workspace_controller", "workspace_torque", "joint_torque_expression",
           "joint_controller", "joint_torque", "Limits", "WORKSPACE_INPUTS", "WORKSPACE_OUTPUTS",
           "JOINT_INPUTS"]

#: Relative tolerance on the symmetry of numeric gain matrices.
SYMMETRY_TOL = 1e-12


# ---------------------------------------------------------------------------------------------
# gains
# ---------------------------------------------------------------------------------------------

def _symmetric(K: np.ndarray, name: str) -> np.ndarray:
    if np.max(np.abs(K - K.T)) > SYMMETRY_TOL * max(1.0, np.max(np.abs(K))):
        raise ValueError(f"{name}: expected a symmetric matrix, got {K.tolist()}")
    return np.linalg.eigvalsh(0.5 * (K + K.T))


def check_gains(K1=None, K2=None, KD=None) -> None:
    """Check the gain conditions of eqs. (17) and (19); raise ValueError if one fails.

    * ``K1`` (3x3): symmetric with eigenvalues ``k_i + k_j > 0`` for ``i != j`` (eq. 17). This is
      exactly the condition for ``1/2 tr(K1 (I - R))`` to be positive for every rotation R != I;
      K1 itself need not be positive definite.
    * ``K2`` (3x3) and ``KD`` (6x6): symmetric positive definite (eqs. 17 and 19).

    Symbolic (SX/MX) gains and ``None`` are skipped.

    Parameters
    ----------
    K1 : (3, 3) array_like, casadi.SX/MX or None
    K2 : (3, 3) array_like, casadi.SX/MX or None
    KD : (6, 6) array_like, casadi.SX/MX or None

    Returns
    -------
    None

    Raises
    ------
    ValueError
        A numeric gain of the wrong shape, not finite, not symmetric, or failing its condition.

    Examples
    --------
    >>> check_gains(K1=np.diag([-0.5, 1.0, 2.0]), K2=np.eye(3), KD=np.eye(6))
    >>> check_gains(K1=np.diag([-1.0, 1.0, 2.0]))
    Traceback (most recent call last):
    ...
    ValueError: K1: eigenvalues must satisfy k_i + k_j > 0 for i != j (eq. 17); got [-1.0, 1.0, 2.0]
    """
    if K1 is not None and not isinstance(K1, SYMBOLIC):
        k = _symmetric(check_numeric(K1, "mat3", "K1"), "K1")
        if not k[0] + k[1] > 0:  # k sorted ascending: the smallest pair sum decides
            raise ValueError("K1: eigenvalues must satisfy k_i + k_j > 0 for i != j (eq. 17); "
                             f"got {k.round(12).tolist()}")
    for K, kind, name, eq in ((K2, "mat3", "K2", "17"), (KD, "mat6", "KD", "19")):
        if K is not None and not isinstance(K, SYMBOLIC):
            k = _symmetric(check_numeric(K, kind, name), name)
            if not k[0] > 0:
                raise ValueError(f"{name}: expected a positive definite matrix (eq. {eq}); "
                                 f"got eigenvalues {k.round(12).tolist()}")


def _gain_checked(fn, **gain_positions):
    """Wrap a dual function so that its numeric gain arguments are checked first."""

    @functools.wraps(fn)
    def public(*args):
        check_gains(**{k: args[i] for k, i in gain_positions.items() if i < len(args)})
        return fn(*args)

    public.function = fn.function
    public.builder = fn.builder
    return public


# ---------------------------------------------------------------------------------------------
# errors (eqs. 15-17)
# ---------------------------------------------------------------------------------------------

def _error(g, gr):
    return se3.compose(se3.inv(gr), g)


def _transported(g, gr, Xr):
    return se3.Ad(se3.inv(_error(g, gr))) @ Xr


@dual("pose", "pose", name="control_group_error")
def group_error(g, gr):
    """The right group error ``gamma_e = gamma_r^-1 gamma`` (eq. 15), i.e.
    ``R_e = R_r^T R``, ``p_e = R_r^T (p - p_r)``.

    Parameters
    ----------
    g, gr : (4, 4) array_like or casadi.SX/MX
        The end effector's pose gamma and the reference pose gamma_r.

    Returns
    -------
    (4, 4) ndarray or casadi expression
        gamma_e.

    Raises
    ------
    ValueError
        Numeric poses that are not poses, or twists that are not finite 6-vectors.

    Examples
    --------
    >>> gr = se3.exp([0, 0, 0.5, 1, 0, 0])
    >>> np.allclose(group_error(gr, gr), np.eye(4))
    True
    """
    return _error(g, gr)


@dual("pose", "pose", "vec6", name="control_transported_reference")
def transported_reference(g, gr, Xr):
    """``Y_r = Ad_{gamma_e^-1} X_r``: the reference body twist as seen from gamma (eq. 16).

    ``gamma Y_r`` is the transport ``T gamma_r-dot`` of the reference velocity to gamma
    (Appendix, proof of Prop. 3).

    Parameters
    ----------
    g, gr : (4, 4) array_like or casadi.SX/MX
        The end effector's pose gamma and the reference pose gamma_r.
    Xr : (6,) array_like or casadi.SX/MX
        The reference body twist (omega, v).

    Returns
    -------
    (6,) ndarray or (6, 1) casadi expression
        Y_r, (omega, v).

    Raises
    ------
    ValueError
        Numeric poses that are not poses, or twists that are not finite 6-vectors.

    Examples
    --------
    >>> gr, Xr = se3.exp([0.1, 0.2, 0.3, 1, 2, 3]), np.arange(6.0)
    >>> bool(np.allclose(transported_reference(gr, gr, Xr), Xr))   # no error: Y_r = X_r
    True
    """
    return _transported(g, gr, Xr)


@dual("pose", "vec6", "pose", "vec6", name="control_velocity_error")
def velocity_error(g, X, gr, Xr):
    """The velocity error ``X_e = X - Ad_{gamma_e^-1} X_r`` (eq. 16): ``d/dt gamma_e =
    gamma_e X_e`` when ``gdot = g X`` and ``gr-dot = gr X_r``.

    Parameters
    ----------
    g, gr : (4, 4) array_like or casadi.SX/MX
        The end effector's pose gamma and the reference pose gamma_r.
    X, Xr : (6,) array_like or casadi.SX/MX
        Their body twists (omega, v) (rad/s, m/s).

    Returns
    -------
    (6,) ndarray or (6, 1) casadi expression
        X_e, (omega, v).

    Raises
    ------
    ValueError
        Numeric poses that are not poses, or twists that are not finite 6-vectors.

    Examples
    --------
    >>> gr = se3.exp([0.1, 0.2, 0.3, 1, 2, 3]); Xr = np.arange(6.0)
    >>> bool(np.abs(velocity_error(gr, Xr, gr, Xr)).max() < 1e-14)
    True
    """
    return X - _transported(g, gr, Xr)


@dual("pose", "pose", "mat3", "mat3", name="control_error_function")
def _error_function(g, gr, K1, K2):
    """phi of eq. (17) (see error_function)."""
    e = _error(g, gr)
    Re, pe = e[:3, :3], e[:3, 3]
    return 0.5 * ca.trace(K1 @ (ca.DM.eye(3) - Re)) + 0.5 * ca.dot(pe, K2 @ pe)


@dual("pose", "pose", "mat3", "mat3", name="control_phi_gradient")
def _phi_gradient(g, gr, K1, K2):
    """eta of the proof of Prop. 3 (see phi_gradient)."""
    e = _error(g, gr)
    Re, pe = e[:3, :3], e[:3, 3]
    # so3.vee(A) is the vee of the skew part (A - A^T)/2: with the 1/2 of phi this is the whole
    # rotational gradient, -1/2 tr(K1 Re w_e^) = vee(K1 Re) . w_e.
    return ca.vertcat(so3.vee(K1 @ Re), Re.T @ (K2 @ pe))


error_function = _gain_checked(_error_function, K1=2, K2=3)
error_function.__doc__ = """The error function of eq. (17) on the right group error (eq. 15):

    ``phi = 1/2 tr(K1 (I - R_e)) + 1/2 p_e^T K2 p_e``, ``R_e = R_r^T R``, ``p_e = R_r^T (p - p_r)``

(the paper prints ``R_e = R_r R``; with gamma_e = gamma_r^-1 gamma it is ``R_r^T R``). phi >= 0 with
equality only at gamma = gamma_r when the gains pass :func:`check_gains`.


Parameters
----------
g, gr : (4, 4) array_like or casadi.SX/MX
    The end effector's pose gamma and the reference pose gamma_r.
K1, K2 : (3, 3) array_like or casadi.SX/MX
    Rotation and translation gains of eq. (17) (checked by :func:`check_gains` when numeric).

Returns
-------
float or casadi expression
    phi (dimensionless for unit gains).

Raises
------
ValueError
    Numeric gains that fail :func:`check_gains`, poses that are not poses, or twists that
    are not finite 6-vectors.

Examples
--------
>>> g = se3.exp([0, 0, np.pi / 2, 0, 0, 0]); gr = np.eye(4)
>>> round(float(error_function(g, gr, np.eye(3), np.eye(3))), 12)  # 1/2 tr(I - R) = 1 - cos
1.0
"""

phi_gradient = _gain_checked(_phi_gradient, K1=2, K2=3)
phi_gradient.__doc__ = """The covector eta of d phi (proof of Prop. 3): ``d/dt phi = eta . X_e``.

``eta = (vee(K1 R_e), R_e^T K2 p_e)`` with ``vee(A) = ((A - A^T)/2)^vee``. (The paper prints
``[(skew(K1 R_e)^T)^vee ; R_r^T K2 p_e]`` with ``skew(A) = A - A^T``: opposite sign, twice the
size, and R_r for R_e; see docs/control.md.)


Parameters
----------
g, gr : (4, 4) array_like or casadi.SX/MX
    The end effector's pose gamma and the reference pose gamma_r.
K1, K2 : (3, 3) array_like or casadi.SX/MX
    Rotation and translation gains of eq. (17) (checked by :func:`check_gains` when numeric).

Returns
-------
(6,) ndarray or (6, 1) casadi expression
    eta, a covector (torque, force) on X_e.

Raises
------
ValueError
    Numeric gains that fail :func:`check_gains`, poses that are not poses, or twists that
    are not finite 6-vectors.

Examples
--------
>>> g = se3.exp([0, 0, 0.3, 0, 0, 0]); gr = np.eye(4)
>>> phi_gradient(g, gr, np.eye(3), np.eye(3)).round(8)[:3]  # (sin 0.3) e_z
array([0.        , 0.        , 0.29552021])
"""


# ---------------------------------------------------------------------------------------------
# the controller (eqs. 18-19)
# ---------------------------------------------------------------------------------------------

def _feedforward(g, X, gr, Xr, dXr):
    Yr = _transported(g, gr, Xr)
    return (-0.5 * (se3.ad(X) @ Yr + se3.coad(X) @ Yr + se3.coad(Yr) @ X)
            + se3.Ad(se3.inv(_error(g, gr))) @ dXr)


def _feedback(g, X, gr, Xr, K1, K2, KD):
    return -_phi_gradient.builder(g, gr, K1, K2) - KD @ (X - _transported(g, gr, Xr))


@dual("pose", "vec6", "pose", "vec6", "vec6", name="control_workspace_feedforward")
def workspace_feedforward(g, X, gr, Xr, dXr):
    """The feedforward wrench f_FF of eq. (18), the covariant derivative (13) of the transported
    reference velocity for (SE(3), M = I):

    ``f_FF = -1/2 (ad_X Y_r + coad(X) Y_r + coad(Y_r) X) + Ad_{gamma_e^-1} dX_r``,
    ``Y_r = Ad_{gamma_e^-1} X_r``, ``coad = ad^T`` (docs/conventions.md).

    It equals ``dY_r/dt + nabla_X Y_r``; at zero error (g = gr, X = Xr) it reduces to
    ``dXr - coad(Xr) Xr``, the wrench that makes the reference a solution of
    ``Xdot = coad(X) X + f``.

    Parameters
    ----------
    g, gr : (4, 4) array_like or casadi.SX/MX
        The end effector's pose gamma and the reference pose gamma_r.
    X, Xr : (6,) array_like or casadi.SX/MX
        Their body twists (omega, v) (rad/s, m/s).
    dXr : (6,) array_like or casadi.SX/MX
        The reference twist's time derivative (rad/s^2, m/s^2).

    Returns
    -------
    (6,) ndarray or (6, 1) casadi expression
        Body wrench (torque, force) per unit inertia (rad/s^2, m/s^2).

    Raises
    ------
    ValueError
        Numeric poses that are not poses, or twists that are not finite 6-vectors.

    Examples
    --------
    >>> Xr = np.array([0.1, 0.2, 0.3, 1, 2, 3]); gr = se3.exp(Xr); dXr = np.ones(6)
    >>> np.allclose(workspace_feedforward(gr, Xr, gr, Xr, dXr), dXr - se3.coad(Xr) @ Xr)
    True
    """
    return _feedforward(g, X, gr, Xr, dXr)


@dual("pose", "vec6", "pose", "vec6", "mat3", "mat3", "mat6",
      name="control_workspace_feedback")
def _workspace_feedback(g, X, gr, Xr, K1, K2, KD):
    """f_PD of eq. (19) (see workspace_feedback)."""
    return _feedback(g, X, gr, Xr, K1, K2, KD)


@dual("pose", "vec6", "pose", "vec6", "vec6", "mat3", "mat3", "mat6",
      name="control_workspace_wrench")
def _workspace_wrench(g, X, gr, Xr, dXr, K1, K2, KD):
    """f_FF + f_PD (see workspace_wrench)."""
    return _feedforward(g, X, gr, Xr, dXr) + _feedback(g, X, gr, Xr, K1, K2, KD)


@dual("pose", "vec6", "pose", "vec6", "mat3", "mat3", name="control_lyapunov_function")
def _lyapunov_function(g, X, gr, Xr, K1, K2):
    """V = phi + 1/2 |X_e|^2 (see lyapunov_function)."""
    Xe = X - _transported(g, gr, Xr)
    return _error_function.builder(g, gr, K1, K2) + 0.5 * ca.dot(Xe, Xe)


workspace_feedback = _gain_checked(_workspace_feedback, K1=4, K2=5, KD=6)
workspace_feedback.__doc__ = """The feedback wrench f_PD of eq. (19) (eq. 14 for SE(3), M = I):

``f_PD = -eta - K_D X_e``, eta the covector of d phi (:func:`phi_gradient`), X_e of eq. (16).


Parameters
----------
g, gr : (4, 4) array_like or casadi.SX/MX
    The end effector's pose gamma and the reference pose gamma_r.
X, Xr : (6,) array_like or casadi.SX/MX
    Their body twists (omega, v) (rad/s, m/s).
K1, K2 : (3, 3) array_like or casadi.SX/MX
    Rotation and translation gains of eq. (17) (checked by :func:`check_gains` when numeric).
KD : (6, 6) array_like or casadi.SX/MX
    Damping gain of eq. (19), symmetric positive definite.

Returns
-------
(6,) ndarray or (6, 1) casadi expression
    Body wrench (torque, force) per unit inertia (rad/s^2, m/s^2).

Raises
------
ValueError
    Numeric gains that fail :func:`check_gains`, poses that are not poses, or twists that
    are not finite 6-vectors.

Examples
--------
>>> gr = np.eye(4); g = se3.exp([0, 0, 0.3, 0.5, 0, 0]); Z = np.zeros(6)
>>> f = workspace_feedback(g, Z, gr, Z, np.eye(3), np.eye(3), np.eye(6))
>>> bool(f[2] < 0 and f[3] < 0)   # pulls back towards gamma_r
True
"""

workspace_wrench = _gain_checked(_workspace_wrench, K1=5, K2=6, KD=7)
workspace_wrench.__doc__ = """The workspace controller of Prop. 3, ``f = f_FF + f_PD`` (eqs. 18 +
19), as one expression: the body wrench (torque, force) commanded to the unit-inertia body
``Xdot = coad(X) X + f``. Then ``V = phi + 1/2 |X_e|^2`` decreases as ``dV/dt = -X_e^T K_D X_e``
(:func:`lyapunov_function`).


Parameters
----------
g, gr : (4, 4) array_like or casadi.SX/MX
    The end effector's pose gamma and the reference pose gamma_r.
X, Xr : (6,) array_like or casadi.SX/MX
    Their body twists (omega, v) (rad/s, m/s).
dXr : (6,) array_like or casadi.SX/MX
    The reference twist's time derivative (rad/s^2, m/s^2).
K1, K2 : (3, 3) array_like or casadi.SX/MX
    Rotation and translation gains of eq. (17) (checked by :func:`check_gains` when numeric).
KD : (6, 6) array_like or casadi.SX/MX
    Damping gain of eq. (19), symmetric positive definite.

Returns
-------
(6,) ndarray or (6, 1) casadi expression
    Body wrench (torque, force) per unit inertia (rad/s^2, m/s^2).

Raises
------
ValueError
    Numeric gains that fail :func:`check_gains`, poses that are not poses, or twists that
    are not finite 6-vectors.

Examples
--------
>>> gr = se3.exp([0.1, 0.2, 0.3, 1, 2, 3]); Xr = np.ones(6); dXr = np.zeros(6)
>>> f = workspace_wrench(gr, Xr, gr, Xr, dXr, np.eye(3), np.eye(3), np.eye(6))
>>> np.allclose(f, -se3.coad(Xr) @ Xr)   # on the reference: feedforward only
True
"""

lyapunov_function = _gain_checked(_lyapunov_function, K1=4, K2=5)
lyapunov_function.__doc__ = """The Lyapunov function ``V = phi + 1/2 |X_e|^2`` of Prop. 3 (eq. 17
plus the kinetic energy of the velocity error in the unit metric M = I).


Parameters
----------
g, gr : (4, 4) array_like or casadi.SX/MX
    The end effector's pose gamma and the reference pose gamma_r.
X, Xr : (6,) array_like or casadi.SX/MX
    Their body twists (omega, v) (rad/s, m/s).
K1, K2 : (3, 3) array_like or casadi.SX/MX
    Rotation and translation gains of eq. (17) (checked by :func:`check_gains` when numeric).

Returns
-------
float or casadi expression
    V >= 0.

Raises
------
ValueError
    Numeric gains that fail :func:`check_gains`, poses that are not poses, or twists that
    are not finite 6-vectors.

Examples
--------
>>> gr = se3.exp([0.1, 0.2, 0.3, 1, 2, 3]); Xr = np.ones(6)
>>> abs(float(lyapunov_function(gr, Xr, gr, Xr, np.eye(3), np.eye(3)))) < 1e-14
True
"""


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


def _cholesky_solve(A, B):
    """``A^-1 B`` for a small SPD SX matrix: unrolled Cholesky, straight-line (branch-free) code."""
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    inv_diag = [None] * n
    for j in range(n):
        d = A[j, j] - sum((L[j][k] ** 2 for k in range(j)), ca.SX(0))
        L[j][j] = ca.sqrt(d)
        inv_diag[j] = 1 / L[j][j]
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) \
                * inv_diag[j]
    Y = [None] * n
    for i in range(n):  # L Y = B
        Y[i] = (B[i, :] - sum((L[i][k] * Y[k] for k in range(i)), ca.SX.zeros(1, B.shape[1]))) \
            * inv_diag[i]
    Z = [None] * n
    for i in reversed(range(n)):  # L^T Z = Y
        Z[i] = (Y[i] - sum((L[k][i] * Z[k] for k in range(i + 1, n)),
                           ca.SX.zeros(1, B.shape[1]))) * inv_diag[i]
    return ca.vertcat(*Z)


def _spd_solve(A, B):
    if isinstance(A, ca.MX) or isinstance(B, ca.MX):
        return ca.solve(ca.MX(A), ca.MX(B))
    return _cholesky_solve(ca.SX(A), ca.SX(B))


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
    (:func:`symse3.ik.singularity_damping`), measured on ``J J^T`` (independent of the weights,
    so of the robot's mass distribution); exactly :func:`_pinv` where ``mu >= mu0``."""
    Y = _weighted_inverse_times(W, J.T)
    A = J @ Y
    mu, lam2, C = ik.singularity_damping(A, length, damping, mu0, measured=J @ J.T)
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
                                 sr_length=0.5) -> dict:
    """The workspace controller of Prop. 3 pulled back to the joints (eqs. 18-21), as SX.

    ``q, dq``: the joints as the robot measures them (encoders, odometry), used for the model
    J, Jdot dq, M, h; ``g, X``: the end-effector pose and body twist as measured in the
    workspace (equal to fk(q), J(q) dq without measurement errors). f = f_FF + f_PD (eqs. 18,
    19) is pulled back by :func:`pullback_pseudoinverse` (``"pinv"``) or
    :func:`pullback_dynamic` (``"dynamic"``) with the null-space term
    ``ddq_0 = -k_null (q - q_nominal) - d_null N dq + joint-limit term`` (:func:`null_space_term`
    with ``dq_ref = J^# J dq``: the damped velocity is the self-motion;
    :func:`symse3.limits.joint_limit_term` with ``k_limit``, ``limit_margin``, if given) and W
    from :func:`joint_weights`. ``sr_damping`` (with ``sr_mu0``, ``sr_length``): the damped
    pseudoinverse of :func:`symse3.ik.singularity_damping` (None: undamped). ``tau_max``: the
    torque is clipped to it (:func:`symse3.limits.saturate`; None: not clipped). Returns
    {"tau", "tau_unclipped", "f_ff", "f_pd", "phi", "mu"} (mu: the normalised manipulability of
    the damping rule, or None without damping).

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
        The singularity-robust damping of :func:`symse3.ik.singularity_damping` (None:
        undamped).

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
