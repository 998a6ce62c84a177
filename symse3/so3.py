"""The rotation group SO(3): hat/vee, exponential, principal logarithm and right Jacobians.

Every function accepts CasADi SX/MX expressions (and returns an expression) or numbers (and
returns float64 numpy arrays). Values and their first and second CasADi derivatives are exact at
rotation angle 0 and accurate up to angle pi (see ``symse3._series``).

Conventions (design.md): ``hat(w) @ s = w x s``; right Jacobian
``exp(w + d) = exp(w) exp(J_r(w) d) + O(|d|^2)``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3._dual import check_numeric, dual
from symse3._series import blend, coefficients, horner

__all__ = ["hat", "vee", "exp", "log", "right_jacobian", "right_jacobian_inv", "left_jacobian",
           "left_jacobian_inv", "project", "angle"]

# Above this cos(theta), i.e. where sin(theta)^2 < 0.01 and cos(theta) > 0, the logarithm uses
# the series of asin(s)/s, which keeps it smooth at the identity (one comparison, not two).
_LOG_SMALL_COS = float(np.sqrt(0.99))
# asin(s)/s = sum_k c_k s^(2k), c_k = (2k)! / (4^k (k!)^2 (2k+1)); the first omitted term,
# c_8 s^16, is 1.2e-18 at the switch s^2 = 0.01
_ASIN_OVER_S = [1.0, 1 / 6, 3 / 40, 5 / 112, 35 / 1152, 63 / 2816, 231 / 13312, 143 / 10240]


def _skew(w):
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


@dual("vec3")
def hat(omega):
    """The skew matrix ``omega^`` with ``omega^ s = omega x s`` (paper, Section 2).

    >>> hat([1.0, 2.0, 3.0]) @ [0.0, 0.0, 1.0]
    array([ 2., -1.,  0.])
    """
    return _skew(omega)


@dual("mat3")
def vee(W):
    """The inverse of :func:`hat` (Section 2): ``vee(omega^) = omega`` (skew part of any W).

    >>> vee(hat([1.0, 2.0, 3.0]))
    array([1., 2., 3.])
    """
    return 0.5 * ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1])


@dual("vec3")
def exp(omega):
    """Rodrigues' formula ``exp(omega^) = I + A omega^ + B omega^2`` (rotation geodesics, eq. 7).

    >>> exp([0.0, 0.0, np.pi / 2]).round(12)
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    W = _skew(omega)
    t = ca.dot(omega, omega)
    A, B = coefficients(t, "AB")
    return ca.DM.eye(3) + A * W + B * (W @ W)


def _angle(s, c):
    """``atan2(s, c)`` for ``s >= 0``, ``s^2 + c^2 = 1``: theta in [0, pi].

    As an offset of 0, pi/2 or pi plus one ``atan`` of a ratio in [-1, 1] whose denominator is
    at least 1/sqrt(2): the C library's ``atan`` is several times faster than its ``atan2``.
    """
    steep = s > ca.fabs(c)  # pi/4 < theta < 3 pi/4: theta = pi/2 - atan(c/s)
    ratio = blend(steep, -c, s) / blend(steep, s, c)
    return blend(steep, np.pi / 2, (c < 0) * np.pi) + ca.atan(ratio)


def _log_parts(R):
    """The principal logarithm of R as ``omega = k u``, and what the SE(3) logarithm reuses.

    Returns ``(k, u, theta, s, c, n2, small)``: ``s = sin(theta)`` (1 where the series branch is
    taken), ``c = cos(theta)``, ``n2 = |u|^2`` and ``small`` the flag of the series branch.

    Every branch is ``omega = k u``: ``u = vee(R)`` with ``k = asin(s)/s`` (series) or
    ``theta/s``, or near pi ``u`` = a column of the symmetric part with ``k = +-theta / |u|``.
    So the three branches cost one selection per component, not three nested selections
    (CasADi's SX if_else evaluates every branch), and ``1/|u|`` is divided out while the angle
    is computed.
    """
    w = 0.5 * ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])  # sin(th) axis
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1)
    s2 = ca.dot(w, w)
    # the branches are blended, not jumped to: inputs from all over SO(3) pick them at random
    small = c > _LOG_SMALL_COS

    # s = 0 only at exactly pi, where it is not divided by
    s = ca.sqrt(blend(small, 1, s2))
    theta = _angle(s, c)

    # The symmetric part (R + R^T)/2 - c I is (1 - c) a a^T; its column k of largest diagonal
    # entry is (1 - c) a_k a with |a_k| >= 1/sqrt(3). Turned along w (positive at exactly pi)
    # and added to w it gives u = (sin(theta) + (1 - c) |a_k|) a: a positive multiple of the
    # axis that stays long at pi, where w vanishes. The series branch takes u = w.
    b = ca.vertcat(R[0, 0] - c, R[1, 1] - c, R[2, 2] - c)
    sym01, sym02, sym12 = (0.5 * (R[0, 1] + R[1, 0]), 0.5 * (R[0, 2] + R[2, 0]),
                           0.5 * (R[1, 2] + R[2, 1]))
    pick0 = (b[0] >= b[1]) * (b[0] >= b[2])
    pick1 = b[1] >= b[2]
    col = blend(pick0, ca.vertcat(b[0], sym01, sym02),
                blend(pick1, ca.vertcat(sym01, b[1], sym12), ca.vertcat(sym02, sym12, b[2])))
    turn = (1 - small) * (1 - 2 * (ca.dot(col, w) < 0))
    u = w + turn * col
    n2 = blend(small, 1, ca.dot(u, u))  # |u|^2 > 0 outside the series branch
    k = blend(small, horner(_ASIN_OVER_S, s2), theta * (ca.sqrt(n2) / n2))
    return k, u, theta, s, c, n2, small


@dual("rot")
def log(R):
    """The principal logarithm: omega with ``exp(omega) = R`` and ``|omega| <= pi`` (the
    rotation part of the logarithmic map of Sections 3.2 and 6.2.1).

    Three branches, each accurate where it is used: a series in ``sin(theta)^2`` near the
    identity (smooth, so exact derivatives at rest), ``theta / sin(theta) * vee(R)`` in between,
    and the axis from the symmetric part ``(R + R^T)/2 - cos(theta) I = (1 - cos theta) a a^T``
    near pi, with the sign of the axis fixed by the skew part (positive at exactly pi). The
    logarithm is not differentiable at exactly pi (|omega| has a kink there).

    >>> log(exp([0.3, -0.2, 0.1])).round(12)
    array([ 0.3, -0.2,  0.1])
    """
    k, u, *_ = _log_parts(R)
    return k * u


@dual("vec3")
def right_jacobian(omega):
    """``J_r(omega) = I - B omega^ + C omega^2``: ``exp(omega + d) = exp(omega) exp(J_r d)``.

    >>> right_jacobian([0.0, 0.0, 0.0])
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    W = _skew(omega)
    t = ca.dot(omega, omega)
    B, C = coefficients(t, "BC")
    return ca.DM.eye(3) - B * W + C * (W @ W)


@dual("vec3")
def right_jacobian_inv(omega):
    """``J_r(omega)^-1 = I + omega^/2 + D omega^2``, D = 1/theta^2 - cot(theta/2)/(2 theta).

    Finite for |omega| < 2 pi (in particular at pi).

    >>> np.allclose(right_jacobian_inv([0.1, 2.0, -1.0]) @ right_jacobian([0.1, 2.0, -1.0]),
    ...             np.eye(3))
    True
    """
    W = _skew(omega)
    t = ca.dot(omega, omega)
    (D,) = coefficients(t, "D")
    return ca.DM.eye(3) + 0.5 * W + D * (W @ W)


@dual("vec3")
def left_jacobian(omega):
    """``J_l(omega) = J_r(-omega) = I + B omega^ + C omega^2``.

    ``exp(omega + d) = exp(J_l d) exp(omega) + O(|d|^2)``.

    It is also the matrix V of the SE(3) exponential, ``p = J_l(omega) v``.
    """
    W = _skew(omega)
    t = ca.dot(omega, omega)
    B, C = coefficients(t, "BC")
    return ca.DM.eye(3) + B * W + C * (W @ W)


@dual("vec3")
def left_jacobian_inv(omega):
    """``J_l(omega)^-1 = I - omega^/2 + D omega^2``."""
    W = _skew(omega)
    t = ca.dot(omega, omega)
    (D,) = coefficients(t, "D")
    return ca.DM.eye(3) - 0.5 * W + D * (W @ W)


@dual("rot")
def angle(R):
    """The rotation angle theta in [0, pi] of R (accurate also near 0 and pi)."""
    w = vee(R)
    return _angle(ca.sqrt(ca.dot(w, w)), 0.5 * (ca.trace(R) - 1))


def project(R) -> np.ndarray:
    """The rotation nearest to a drifted matrix R in the Frobenius norm (SVD, det fixed to +1).

    Numeric only: for users whose integrated or measured rotation has left SO(3).

    >>> np.allclose(project(1.01 * np.eye(3)), np.eye(3))
    True
    """
    A = check_numeric(R, "mat3", "R")
    U, _, Vt = np.linalg.svd(A)
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ S @ Vt
