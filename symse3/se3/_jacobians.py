"""The right Jacobians of the SE(3) exponential and their inverses (Section 3.2, Prop. 2).

``exp(xi + d) = exp(xi) exp(J_r(xi) d) + O(|d|^2)`` and ``log(g exp(d)) = log(g) + J_r(log g)^-1 d
+ O(|d|^2)``: the derivatives of the exponentials of the De Casteljau construction, of the
logarithm of eq. (24) and of the Lie-group integrators. Built on the SO(3) Jacobians
(``symse3.so3``) and the block Q of the SE(3) left Jacobian. Twists are ``(omega, v)``, rotation
first (docs/conventions.md). Re-exported by :mod:`symse3.se3`, whose names the Functions keep
(``se3_right_jacobian``, ``se3_right_jacobian_inv``).
"""

from __future__ import annotations

import casadi as ca

from symse3 import so3
from symse3._dual import dual
from symse3._series import coefficients

__all__ = ["right_jacobian", "right_jacobian_inv"]


def _q_matrix(omega, v):
    """The block Q of the SE(3) left Jacobian ``[[J_l, 0], [Q, J_l]]`` (Barfoot's Q(v, omega))."""
    W, V = so3.hat(omega), so3.hat(v)
    t = ca.dot(omega, omega)
    WV, VW, WVW = W @ V, V @ W, W @ V @ W
    C, E, F = coefficients(t, "CEF")
    return 0.5 * V + C * (WV + VW + WVW) + E * (W @ WV + VW @ W - 3 * WVW) + F * (WVW @ W + W @ WVW)


@dual("twist", name="se3_right_jacobian")
def right_jacobian(xi):
    """The right Jacobian: ``exp(xi + d) = exp(xi) exp(J_r(xi) d) + O(|d|^2)``.

    Used to differentiate the exponentials of the De Casteljau construction (Section 3.2) and
    the Lie-group integrators of the Euler-Poincare equations (Prop. 2).

    ``J_r(xi) = J_l(-xi) = [[J_r(omega), 0], [Q(-omega, -v), J_r(omega)]]``; it equals the series
    ``sum_k (-ad_xi)^k / (k+1)!`` and is finite and smooth at omega = 0 for any v.

    Parameters
    ----------
    xi : (6,) array_like or casadi.SX/MX
        Twist ``(omega, v)``: angular part first (rad/s), then linear (m/s).

    Returns
    -------
    (6, 6) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite 6-vector (or whose angle is beyond 5.3e7 rad).

    Examples
    --------
    >>> import numpy as np
    >>> float(right_jacobian(np.zeros(6)).trace())
    6.0
    """
    omega, v = xi[:3], xi[3:]
    Jr = so3.right_jacobian(omega)
    return ca.vertcat(ca.horzcat(Jr, ca.DM.zeros(3, 3)), ca.horzcat(_q_matrix(-omega, -v), Jr))


@dual("twist", name="se3_right_jacobian_inv", singular=so3.SINGULAR_INVERSE)
def right_jacobian_inv(xi):
    """``J_r(xi)^-1 = [[Ji, 0], [-Ji Q Ji, Ji]]`` with ``Ji = so3.right_jacobian_inv(omega)``
    (singular at |omega| = 2 pi k, k >= 1: ValueError within ``so3.SINGULAR_BAND`` of it).

    The derivative of the logarithm of eq. (24) and of the De Casteljau legs (Section 3.2).

    It is the derivative of the logarithm: ``log(g exp(d)) = log(g) + J_r(log g)^-1 d + O(|d|^2)``.

    Parameters
    ----------
    xi : (6,) array_like or casadi.SX/MX
        Twist ``(omega, v)``: angular part first (rad/s), then linear (m/s).

    Returns
    -------
    (6, 6) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite 6-vector (or whose angle is beyond 5.3e7 rad).

    Examples
    --------
    >>> import numpy as np
    >>> xi = np.array([0.3, -0.2, 0.5, 1.0, 0.5, -1.0])
    >>> bool(np.allclose(right_jacobian_inv(xi) @ right_jacobian(xi), np.eye(6)))
    True
    """
    omega, v = xi[:3], xi[3:]
    Ji = so3.right_jacobian_inv(omega)
    Q = _q_matrix(-omega, -v)
    return ca.vertcat(ca.horzcat(Ji, ca.DM.zeros(3, 3)), ca.horzcat(-Ji @ Q @ Ji, Ji))
