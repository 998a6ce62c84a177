"""The Lie-algebra side of the metric geometry on SE(3), shared by every constant metric.

The structure constants of se(3) (Section 2.2), the recognition of the two structures of eqs.
5-6 in a matrix M, and the expression builders of the metric's methods (eqs. 4, 10, 11, Prop. 2,
the curvature), with M and its inverse as arguments, made dual once for every
:class:`~symse3.metric.Metric` (``_DUALS``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3 import se3
from symse3._dual import dual

#: Relative tolerance for the symmetry of M and for recognising the two structures (eqs. 5, 6).
SYMMETRY_TOL = 1e-12


def structure_constants() -> np.ndarray:
    """The structure constants ``c[i, j, k] = c_ij^k`` of se(3): ``[A_i, A_j] = c_ij^k A_k``.

    Computed from the matrix commutator ``hat(A_i) hat(A_j) - hat(A_j) hat(A_i)`` of the basis
    twists (unit vectors in (omega, v) order), independently of ``se3.ad`` (Section 2.2).

    Returns
    -------
    (6, 6, 6) ndarray
        ``c[i, j, k]``, indices in (omega, v) order.

    Examples
    --------
    >>> c = structure_constants()
    >>> float(c[0, 1, 2]), float(c[0, 4, 5]), bool(c[3, 4].any())  # [w1,w2]=w3, [w1,v2]=v3
    (1.0, 1.0, False)
    """
    basis = [se3.hat(e) for e in np.eye(6)]
    c = np.zeros((6, 6, 6))
    for i in range(6):
        for j in range(6):
            c[i, j] = se3.vee(basis[i] @ basis[j] - basis[j] @ basis[i])
    return c


def _structure_of(M: np.ndarray) -> str | None:
    """'double_geodesic' if M = diag(a I, b I) (eq. 6), 'ad_invariant' if M = [[a I, b I],
    [b I, 0]] (eq. 5), else None. Recognised within SYMMETRY_TOL relative to max |M|."""
    tol = SYMMETRY_TOL * np.max(np.abs(M))
    a, b, c = M[0, 0], M[0, 3], M[3, 3]
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    if np.max(np.abs(M - np.block([[a * I3, Z3], [Z3, c * I3]]))) <= tol:
        return "double_geodesic"
    if np.max(np.abs(M - np.block([[a * I3, b * I3], [b * I3, Z3]]))) <= tol:
        return "ad_invariant"
    return None


# -- expression builders: M and its inverse are arguments, so that the numeric front door of
# every metric is one compiled function (symbolic calls fold the numbers in as constants)

def _inner(M, Minv, X, Y):
    return ca.dot(X, M @ Y)


def _energy(M, Minv, X):
    return 0.5 * ca.dot(X, M @ X)


def _connection(M, Minv, X, Y):
    return 0.5 * (se3.ad(X) @ Y - Minv @ (se3.coad(X) @ (M @ Y) + se3.coad(Y) @ (M @ X)))


def _euler_poincare(M, Minv, X, f):
    return Minv @ (se3.coad(X) @ (M @ X) + f)


def _covariant_acceleration(M, Minv, X, Xdot):
    return Xdot + _connection(M, Minv, X, X)


def _covariant_derivative(M, Minv, X, Y, Ydot):
    return Ydot + _connection(M, Minv, X, Y)


def _curvature(M, Minv, X, Y, Z):
    def nabla(A, B):
        return _connection(M, Minv, A, B)

    return nabla(X, nabla(Y, Z)) - nabla(Y, nabla(X, Z)) - nabla(se3.ad(X) @ Y, Z)


def _momentum(M, Minv, g, X):
    # Ad_g^-T M X = Ad*_{g^-1} M X (eq. 11): the spatial momentum (Noether).
    return se3.Ad(se3.inv(g)).T @ (M @ X)


_MM = ("mat6", "mat6")
_KINDS = {"inner": (*_MM, "vec6", "vec6"), "energy": (*_MM, "vec6"),
          "connection": (*_MM, "vec6", "vec6"), "euler_poincare": (*_MM, "vec6", "vec6"),
          "covariant_acceleration": (*_MM, "vec6", "vec6"),
          "covariant_derivative": (*_MM, "vec6", "vec6", "vec6"),
          "curvature": (*_MM, "vec6", "vec6", "vec6"), "momentum": (*_MM, "pose", "vec6")}
_DUALS = {name: dual(*kinds, name=f"metric_{name}")(globals()[f"_{name}"])
          for name, kinds in _KINDS.items()}
