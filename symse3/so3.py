"""The rotation group SO(3): hat/vee, exponential, principal logarithm and right Jacobians.

Every function but :func:`project` accepts CasADi SX/MX expressions (and returns an
expression) or numbers (and returns float64 numpy arrays): a vector as shape (3,) or (3, 1)
((1, 3) is a batch of one), matrices 3x3. Values and their first and second CasADi derivatives
are exact at rotation angle 0 and accurate up to angle pi (see ``symse3._series``). Numeric
input is checked: a wrong shape, a non-finite entry, complex numbers, text, or a matrix that is
not a rotation (``R^T R = I``, ``det R = 1`` within 1e-9) raises ValueError.

Conventions (docs/conventions.md): ``hat(w) @ s = w x s``; right Jacobian
``exp(w + d) = exp(w) exp(J_r(w) d) + O(|d|^2)``.

Examples
--------
>>> import casadi as ca
>>> R = exp([0.0, 0.0, np.pi / 2])           # numbers in, numpy out
>>> bool(np.allclose(log(R), [0.0, 0.0, np.pi / 2]))
True
>>> w = ca.SX.sym("w", 3)                     # symbols in, a CasADi expression out
>>> ca.Function("R", [w], [exp(w)])([0.0, 0.0, np.pi / 2]).full().round(12) + 0.0
array([[ 0., -1.,  0.],
       [ 1.,  0.,  0.],
       [ 0.,  0.,  1.]])
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3._checks import check_numeric
from symse3._dual import dual
from symse3._series import _TWO_PI_HI, _TWO_PI_LO, blend, coefficients, horner, quadrant_angle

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

    Parameters
    ----------
    omega : (3,) array_like or casadi.SX/MX
        A 3-vector.

    Returns
    -------
    (3, 3) ndarray or casadi expression
        ``[[0, -w3, w2], [w3, 0, -w1], [-w2, w1, 0]]``.

    Raises
    ------
    ValueError
        Numeric input that is not a finite 3-vector.

    Examples
    --------
    >>> hat([1.0, 2.0, 3.0]) @ [0.0, 0.0, 1.0]
    array([ 2., -1.,  0.])
    """
    return _skew(omega)


@dual("mat3")
def vee(W):
    """The inverse of :func:`hat` (Section 2): ``vee(omega^) = omega`` (skew part of any W).

    Parameters
    ----------
    W : (3, 3) array_like or casadi.SX/MX
        A 3x3 matrix; only its skew part ``(W - W^T)/2`` is used.

    Returns
    -------
    (3,) ndarray or (3, 1) casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite 3x3 matrix.

    Examples
    --------
    >>> vee(hat([1.0, 2.0, 3.0]))
    array([1., 2., 3.])
    """
    return 0.5 * ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1])


@dual("rotvec")
def exp(omega):
    """Rodrigues' formula ``exp(omega^) = I + A omega^ + B omega^2`` (rotation geodesics, eq. 7).

    Parameters
    ----------
    omega : (3,) array_like or casadi.SX/MX
        Rotation vector (rad): axis times angle, ``|omega| <= 5.3e7``.

    Returns
    -------
    (3, 3) ndarray or casadi expression
        The rotation matrix.

    Raises
    ------
    ValueError
        Numeric input that is not a finite 3-vector (or beyond the angle range).

    Examples
    --------
    >>> exp([0.0, 0.0, np.pi / 2]).round(12) + 0.0  # (+ 0.0: no -0.0)
    array([[ 0., -1.,  0.],
           [ 1.,  0.,  0.],
           [ 0.,  0.,  1.]])
    """
    W = _skew(omega)
    t = ca.dot(omega, omega)
    A, B = coefficients(t, "AB")
    return ca.DM.eye(3) + A * W + B * (W @ W)


def _angle(s, c):
    """The angle theta in [0, pi] with ``sin(theta) = s >= 0`` and ``cos(theta) = c``.

    ``theta / 2`` is the angle of the vector ``(1 + c + s, 1 - c + s)``: its tangent is the
    mediant of ``tan(theta/2) = (1 - c)/s = s/(1 + c)``, and both components are sums of
    non-negative terms, so accurate at every angle (the first is 0 at pi). The angle is taken
    by :func:`symse3._series.quadrant_angle`, polynomials without calls or jumps (glibc's
    ``atan2`` alone costs 20 ns).
    """
    # No clamp of 1 + c at 0 (it may pass 0 by rounding near pi): a clamp would cut the
    # derivative of 1 + c, whose second derivative along SO(3) is 1 at pi. quadrant_angle is
    # right for the slightly negative second argument this can give (theta then exceeds pi by
    # the rounding of R).
    return 2 * quadrant_angle(1 - c + s, 1 + c + s)


def _log_parts(R):
    """The principal logarithm of R as ``omega = k u``, and what the SE(3) logarithm reuses.

    Returns ``(k, u, theta, s, c, n2, small)``: ``s = sin(theta)`` (1 where the series branch is
    taken), ``c = cos(theta)``, ``n2 = |u|^2`` (1 where small) and ``small`` the flag of the
    series branch.

    ``u`` is the skew part ``w = sin(theta) a`` plus a multiple of the axis taken from the
    symmetric part, which stays long at pi where ``w`` vanishes; ``k = theta/|u|``, or near the
    identity ``u = w`` and ``k = asin(s)/s`` as a series in ``s^2`` (smooth there, so exact
    derivatives at rest). The cases are blended, not branched to, and the only comparison is
    that for the series (rarely true in a random batch, so predicted well): the generated C has
    no jump that random rotations mispredict. ``1/|u|`` is divided out while the angle is
    computed.
    """
    w = 0.5 * ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])  # sin(th) axis
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1)
    s2 = ca.dot(w, w)
    small = c > _LOG_SMALL_COS

    # The symmetric part (R + R^T)/2 - c I = (1 - c) a a^T has columns (1 - c) a_k a. Summed
    # with signs that align each with the sum so far they give (1 - c)(|a_0| + |a_1| + |a_2|) a
    # up to one sign: never shorter than (1 - c) |a| = 1 - c, without picking a column.
    sym = ca.vertcat(
        ca.horzcat(R[0, 0] - c, 0.5 * (R[0, 1] + R[1, 0]), 0.5 * (R[0, 2] + R[2, 0])),
        ca.horzcat(0.5 * (R[0, 1] + R[1, 0]), R[1, 1] - c, 0.5 * (R[1, 2] + R[2, 1])),
        ca.horzcat(0.5 * (R[0, 2] + R[2, 0]), 0.5 * (R[1, 2] + R[2, 1]), R[2, 2] - c))
    axis = sym[:, 0]
    for j in (1, 2):
        axis = axis + _sign(ca.dot(axis, sym[:, j])) * sym[:, j]
    # turned along w, and added to it: u = (sin(theta) + (1 - c) sum |a_k|) a
    u = w + (1 - small) * _sign(ca.dot(axis, w)) * axis
    n2 = blend(small, 1, ca.dot(u, u))  # |u|^2 >= (1 - c)^2 > 0 outside the series branch
    inv_norm = ca.sqrt(n2) / n2  # 1 / |u|
    # sin(theta) as the component of w = sin(theta) a along the unit axis u/|u|, not |w|: the
    # same value, but near pi, where w is rounding noise, only this has exact derivatives
    s = blend(small, 1, ca.dot(w, u) * inv_norm)
    theta = _angle(s, c)
    k = blend(small, horner(_ASIN_OVER_S, s2), theta * inv_norm)
    return k, u, theta, s, c, n2, small


def _sign(x):
    """+1 or -1 as the sign of x, +1 for |x| < 1e-300 (in particular for +-0): copysign, which
    compiles to bit operations, not to a jump."""
    return ca.copysign(1, x + 1e-300)


@dual("rot")
def log(R):
    """The principal logarithm: omega with ``exp(omega) = R`` and ``|omega| <= pi`` (the
    rotation part of the logarithmic map of Sections 3.2 and 6.2.1).

    Near the identity a series in ``sin(theta)^2`` times ``vee(R)`` (smooth, so exact
    derivatives at rest); elsewhere ``theta`` times the unit axis, taken from the skew part
    ``vee(R) = sin(theta) a`` plus the axis read off the symmetric part
    ``(R + R^T)/2 - cos(theta) I = (1 - cos theta) a a^T``, which stays accurate at pi where the
    skew part vanishes; the skew part fixes the sign. At an exact half-turn (skew part exactly
    zero) the first axis component is made positive (see docs/conventions.md). The logarithm
    is not differentiable at exactly pi (|omega| has a kink there).

    Parameters
    ----------
    R : (3, 3) array_like or casadi.SX/MX
        A rotation matrix.

    Returns
    -------
    (3,) ndarray or (3, 1) casadi expression
        The rotation vector omega, ``|omega| <= pi``.

    Raises
    ------
    ValueError
        Numeric input that is not a finite 3x3 rotation (``R^T R = I``, ``det R = 1`` within
        1e-9; :func:`project` repairs a drifted one).

    Examples
    --------
    >>> log(exp([0.3, -0.2, 0.1])).round(12)
    array([ 0.3, -0.2,  0.1])
    """
    k, u, *_ = _log_parts(R)
    return k * u


@dual("rotvec")
def right_jacobian(omega):
    """``J_r(omega) = I - B omega^ + C omega^2``: ``exp(omega + d) = exp(omega) exp(J_r d)``.

    The right Jacobian of the rotation exponential (to first order in d; paper Section 2).

    Parameters
    ----------
    omega : (3,) array_like or casadi.SX/MX
        Rotation vector (rad): axis times angle, ``|omega| <= 5.3e7``.

    Returns
    -------
    (3, 3) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite 3-vector (or beyond the angle range).

    Examples
    --------
    >>> right_jacobian([0.0, 0.0, 0.0])
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    W = _skew(omega)
    t = ca.dot(omega, omega)
    B, C = coefficients(t, "BC")
    return ca.DM.eye(3) - B * W + C * (W @ W)


#: Relative distance of |omega| to 2 pi k (k >= 1) within which the inverse Jacobians are
#: refused: their entries grow like 2 pi k / |theta - 2 pi k|, and rounding of theta costs
#: eps theta / |theta - 2 pi k| of relative accuracy (below 1e-8 outside this band).
SINGULAR_BAND = 1e-7
_SINGULAR_REASON = (f"|omega| is within {SINGULAR_BAND:g} |omega| of 2 pi k (k >= 1), where the "
                    "inverse Jacobian is singular (J_r has rank 1 there)")


def _near_singular_angle(omega):
    """1 where |omega| is within SINGULAR_BAND |omega| of 2 pi k, k >= 1 (the singularities of
    J_r^-1 and J_l^-1); the distance is taken with the two-part 2 pi of the exponentials."""
    th = ca.norm_2(omega[:3])
    k = ca.floor(th * (1 / (2 * np.pi)) + 0.5)
    distance = ca.fabs((th - k * _TWO_PI_HI) - k * _TWO_PI_LO)
    return ca.logic_and(k >= 1, distance <= SINGULAR_BAND * th)


#: ``singular=`` of the inverse Jacobians (symse3._dual.dual).
SINGULAR_INVERSE = (_near_singular_angle, _SINGULAR_REASON)


@dual("rotvec", singular=SINGULAR_INVERSE)
def right_jacobian_inv(omega):
    """``J_r(omega)^-1 = I + omega^/2 + D omega^2``, D = 1/theta^2 - cot(theta/2)/(2 theta).

    Finite for |omega| < 2 pi (in particular at pi); the inverse of :func:`right_jacobian`.
    Singular at |omega| = 2 pi k (k >= 1): numbers within ``SINGULAR_BAND`` (1e-7) relative of
    it give ValueError.

    Parameters
    ----------
    omega : (3,) array_like or casadi.SX/MX
        Rotation vector (rad): axis times angle, ``|omega| <= 5.3e7``.

    Returns
    -------
    (3, 3) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite 3-vector (or beyond the angle range).

    Examples
    --------
    >>> np.allclose(right_jacobian_inv([0.1, 2.0, -1.0]) @ right_jacobian([0.1, 2.0, -1.0]),
    ...             np.eye(3))
    True
    """
    W = _skew(omega)
    t = ca.dot(omega, omega)
    (D,) = coefficients(t, "D")
    return ca.DM.eye(3) + 0.5 * W + D * (W @ W)


@dual("rotvec")
def left_jacobian(omega):
    """``J_l(omega) = J_r(-omega) = I + B omega^ + C omega^2``.

    ``exp(omega + d) = exp(J_l d) exp(omega) + O(|d|^2)``.

    It is also the matrix V of the SE(3) exponential, ``p = J_l(omega) v`` (Section 2).

    Parameters
    ----------
    omega : (3,) array_like or casadi.SX/MX
        Rotation vector (rad): axis times angle, ``|omega| <= 5.3e7``.

    Returns
    -------
    (3, 3) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite 3-vector (or beyond the angle range).

    Examples
    --------
    >>> bool(np.allclose(left_jacobian([0.3, 0.1, -0.2]), right_jacobian([-0.3, -0.1, 0.2])))
    True
    """
    W = _skew(omega)
    t = ca.dot(omega, omega)
    B, C = coefficients(t, "BC")
    return ca.DM.eye(3) + B * W + C * (W @ W)


@dual("rotvec", singular=SINGULAR_INVERSE)
def left_jacobian_inv(omega):
    """``J_l(omega)^-1 = I - omega^/2 + D omega^2``, the inverse of :func:`left_jacobian`
    (singular where :func:`right_jacobian_inv` is).

    Parameters
    ----------
    omega : (3,) array_like or casadi.SX/MX
        Rotation vector (rad): axis times angle, ``|omega| <= 5.3e7``.

    Returns
    -------
    (3, 3) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite 3-vector (or beyond the angle range), or within
        ``SINGULAR_BAND`` of |omega| = 2 pi k (k >= 1).

    Examples
    --------
    >>> w = [0.3, 0.1, -0.2]
    >>> bool(np.allclose(left_jacobian_inv(w) @ left_jacobian(w), np.eye(3)))
    True
    """
    W = _skew(omega)
    t = ca.dot(omega, omega)
    (D,) = coefficients(t, "D")
    return ca.DM.eye(3) - 0.5 * W + D * (W @ W)


@dual("rot")
def angle(R):
    """The rotation angle theta in [0, pi] of R (accurate also near 0 and pi, derivatives
    exact up to pi: see :func:`log`), ``|log(R)|``.

    Parameters
    ----------
    R : (3, 3) array_like or casadi.SX/MX
        A rotation matrix.

    Returns
    -------
    float or (1, 1) casadi expression
        The angle in rad.

    Raises
    ------
    ValueError
        Numeric input that is not a finite 3x3 rotation (``R^T R = I``, ``det R = 1`` within
        1e-9; :func:`project` repairs a drifted one).

    Examples
    --------
    >>> round(angle(exp([0.0, 0.5, 0.0])), 12)
    0.5
    """
    _, u, theta, _, _, _, small = _log_parts(R)
    # near the identity asin |w| by the logarithm's series (u = w there); elsewhere the series
    # is fed a safe sin^2 so that neither branch of the blend has an infinite derivative
    s2 = blend(small, ca.dot(u, u), 0.01)
    return blend(small, horner(_ASIN_OVER_S, s2) * ca.sqrt(s2), theta)


def project(R) -> np.ndarray:
    """The rotation nearest to a drifted matrix R in the Frobenius norm (SVD, det fixed to +1).

    Numeric only: for users whose integrated or measured rotation has left SO(3).

    Parameters
    ----------
    R : (3, 3) array_like
        A finite matrix (any, typically a rotation that drifted).

    Returns
    -------
    (3, 3) ndarray
        The rotation ``U diag(1, 1, det(U V^T)) V^T`` from the SVD ``R = U S V^T``.

    Raises
    ------
    ValueError
        Input that is not a finite 3x3 matrix, or a rank-deficient one (smallest singular value
        below ``RANK_TOL`` times the largest): its columns no longer span a frame, and the
        rotation returned would be an arbitrary one (the identity for zeros).

    Examples
    --------
    >>> np.allclose(project(1.01 * np.eye(3)), np.eye(3))
    True
    >>> project(np.diag([1.0, 1.0, 0.0]))
    Traceback (most recent call last):
    ...
    ValueError: R: rank-deficient matrix (singular values [1, 1, 0]): no unique nearest rotation
    """
    A = check_numeric(R, "mat3", "R")
    U, s, Vt = np.linalg.svd(A)
    if s[2] <= RANK_TOL * s[0] or s[0] == 0.0:
        raise ValueError(f"R: rank-deficient matrix (singular values "
                         f"[{', '.join(f'{v:.3g}' for v in s)}]): no unique nearest rotation")
    S = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ S @ Vt


#: :func:`project` refuses a matrix whose smallest singular value is below this times the largest
RANK_TOL = 1e-9
