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

from symse3 import se3, so3
from symse3._checks import SYMBOLIC, check_numeric
from symse3._dual import dual

__all__ = ["check_gains", "group_error", "transported_reference", "velocity_error",
           "error_function", "phi_gradient", "workspace_feedforward",
           "workspace_feedback", "workspace_wrench", "lyapunov_function"]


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


