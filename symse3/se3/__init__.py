"""The rigid-motion group SE(3): poses, twists, exp/log, Ad, ad, ad* and right Jacobians.

Conventions (docs/conventions.md): twists are ``xi = (omega, v)``, rotation first; poses are 4x4
``[[R, p], [0, 1]]``; body twist ``g^-1 gdot``; ``Ad_g = [[R, 0], [p^ R, R]]`` and
``ad_X = [[omega^, 0], [v^, omega^]]`` (eq. 3); ``coad(X) = ad_X^T`` is the matrix the paper
prints for ad*_X in eq. (11). Pinocchio orders twists (v, omega): convert with :func:`to_pin` /
:func:`from_pin` at that boundary.

Every function accepts CasADi SX/MX expressions (and returns an expression) or numbers (and
returns float64 numpy arrays; a vector as (6,) or (6, 1), while (1, 6) is a batch of one, as
(n, 6) is a batch of n); numeric input is checked, and a wrong shape, a non-finite entry,
complex numbers, text or a rotation block that is not a rotation raises ValueError.
:func:`project` and the Pinocchio conversions are numeric (or symbolic) helpers.

The right Jacobians (:mod:`symse3.se3._jacobians`) and the Pinocchio conversions
(:mod:`symse3.se3._pin`) are defined in modules of their own and re-exported here.

Examples
--------
>>> xi = np.array([0.0, 0.0, np.pi / 2, 1.0, 0.0, 0.0])  # (omega, v): a quarter turn
>>> g = exp(xi)                                          # the screw motion's end pose
>>> g[:3, 3].round(6)
array([0.63662, 0.63662, 0.     ])
>>> bool(np.allclose(log(g), xi)), bool(np.allclose(Ad(g) @ xi, xi))
(True, True)
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3 import so3
from symse3._checks import check_numeric
from symse3._dual import dual
from symse3._series import SERIES, blend, coefficients, horner
from symse3.se3._jacobians import right_jacobian, right_jacobian_inv
from symse3.se3._pin import from_pin, operator_from_pin, operator_to_pin, to_pin

__all__ = ["hat", "vee", "exp", "log", "inv", "Ad", "ad", "coad", "right_jacobian",
           "right_jacobian_inv", "compose", "pose", "rotation", "translation", "to_pin",
           "from_pin", "operator_to_pin", "operator_from_pin", "project"]


def _skew(w):
    return so3.hat(w)


def _pose(R, p):
    return ca.vertcat(ca.horzcat(R, p), ca.DM([[0, 0, 0, 1]]))


@dual("vec6")
def hat(xi):
    """The se(3) matrix ``[[omega^, v], [0, 0]]`` of the twist ``xi = (omega, v)`` (Section 2).

    Parameters
    ----------
    xi : (6,) array_like or casadi.SX/MX
        Twist ``(omega, v)``: angular part first (rad/s), then linear (m/s).

    Returns
    -------
    (4, 4) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite 6-vector.

    Examples
    --------
    >>> hat([0, 0, 1, 1, 0, 0])[:3] + 0.0
    array([[ 0., -1.,  0.,  1.],
           [ 1.,  0.,  0.,  0.],
           [ 0.,  0.,  0.,  0.]])
    """
    return ca.vertcat(ca.horzcat(_skew(xi[:3]), xi[3:]), ca.DM.zeros(1, 4))


@dual("se3mat")
def vee(X):
    """The twist ``(omega, v)`` of an se(3) matrix (inverse of :func:`hat`; Section 2).

    Parameters
    ----------
    X : (4, 4) array_like or casadi.SX/MX
        ``[[omega^, v], [0, 0]]``.

    Returns
    -------
    (6,) ndarray or (6, 1) casadi expression
        ``(omega, v)``.

    Raises
    ------
    ValueError
        Numeric input that is not finite, whose last row is not 0 or whose 3x3 block is not
        skew-symmetric (within 1e-9).

    Examples
    --------
    >>> vee(hat([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]))
    array([1., 2., 3., 4., 5., 6.])
    """
    return ca.vertcat(so3.vee(X[:3, :3]), X[:3, 3])


@dual("rot", "vec3")
def pose(R, p):
    """The homogeneous matrix ``[[R, p], [0, 1]]`` (the SE(3) element of Section 2).

    Parameters
    ----------
    R : (3, 3) array_like or casadi.SX/MX
        Rotation.
    p : (3,) array_like or casadi.SX/MX
        Translation (m).

    Returns
    -------
    (4, 4) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric R that is not a rotation within 1e-9, or p that is not a finite 3-vector.

    Examples
    --------
    >>> pose(np.eye(3), [1.0, 2.0, 3.0])[:, 3]
    array([1., 2., 3., 1.])
    """
    return _pose(R, p)


@dual("pose")
def rotation(g):
    """The rotation block R of a pose (Section 2).

    Parameters
    ----------
    g : (4, 4) array_like or casadi.SX/MX
        Pose ``[[R, p], [0, 1]]``.

    Returns
    -------
    (3, 3) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite pose (last row ``[0, 0, 0, 1]``, R a rotation within
        1e-9; :func:`project` repairs a drifted one).

    Examples
    --------
    >>> rotation(np.eye(4))[0]
    array([1., 0., 0.])
    """
    return g[:3, :3]


@dual("pose")
def translation(g):
    """The translation p of a pose (Section 2).

    Parameters
    ----------
    g : (4, 4) array_like or casadi.SX/MX
        Pose ``[[R, p], [0, 1]]``.

    Returns
    -------
    (3,) ndarray or (3, 1) casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite pose (last row ``[0, 0, 0, 1]``, R a rotation within
        1e-9; :func:`project` repairs a drifted one).

    Examples
    --------
    >>> translation(pose(np.eye(3), [1.0, 2.0, 3.0]))
    array([1., 2., 3.])
    """
    return g[:3, 3]


@dual("twist")
def exp(xi):
    """The exponential ``exp(hat(xi)) = [[exp(omega^), J_l(omega) v], [0, 1]]``: the screw motion
    of the twist xi after unit time, i.e. the Ad-invariant geodesic ``g0 exp(t X)`` (eq. 5).

    Parameters
    ----------
    xi : (6,) array_like or casadi.SX/MX
        Twist ``(omega, v)``: angular part first (rad/s), then linear (m/s).

    Returns
    -------
    (4, 4) ndarray or casadi expression
        The pose.

    Raises
    ------
    ValueError
        Numeric input that is not a finite 6-vector (or whose angle is beyond 5.3e7 rad).

    Examples
    --------
    >>> exp([0, 0, np.pi, 1, 0, 0])[:3, 3].round(12) + 0.0  # (+ 0.0: no -0.0)
    array([0.        , 0.63661977, 0.        ])
    """
    omega, v = xi[:3], xi[3:]
    W = _skew(omega)
    W2 = W @ W
    A, B, C = coefficients(ca.dot(omega, omega), "ABC")
    R = ca.DM.eye(3) + A * W + B * W2
    return _pose(R, v + B * (W @ v) + C * (W2 @ v))


@dual("pose")
def log(g):
    """The principal logarithm: the twist xi with ``exp(xi) = g`` and ``|omega| <= pi``.

    ``omega = so3.log(R)``, ``v = J_l(omega)^-1 p`` (used by eq. 24, ``V_k = log(...)``).

    Parameters
    ----------
    g : (4, 4) array_like or casadi.SX/MX
        Pose ``[[R, p], [0, 1]]``.

    Returns
    -------
    (6,) ndarray or (6, 1) casadi expression
        The twist ``(omega, v)``, ``|omega| <= pi``.

    Raises
    ------
    ValueError
        Numeric input that is not a finite pose (last row ``[0, 0, 0, 1]``, R a rotation within
        1e-9; :func:`project` repairs a drifted one).

    Examples
    --------
    >>> log(exp([0.1, 0.2, 0.3, 1.0, 2.0, 3.0])).round(12)
    array([0.1, 0.2, 0.3, 1. , 2. , 3. ])
    """
    k, u, theta, s, c, n2, small = so3._log_parts(g[:3, :3])
    # With omega = k u and theta^2 = k^2 |u|^2: v = p - (k/2) u^ p + D k^2 u^ u^ p, where
    # D = (1 - (theta/2) cot(theta/2)) / theta^2, and cot(theta/2) = (1 + c)/s = s/(1 - c) is
    # taken as their mediant num/den (sums of non-negative terms: no cancellation at any angle).
    # Then D k^2 = (2 den - theta num) / (2 den |u|^2): its division, like u^ p and u^ u^ p, does
    # not wait for theta.
    num, den = 1 + c + s, 1 - c + s
    k2 = k * k
    dk2_closed = (2 * den - theta * num) * (1 / (2 * den * n2))
    t = k2 * ca.dot(u, u)  # theta^2 (n2 is 1 where small)
    dk2 = blend(small, horner(SERIES["D"][1], t) * k2, dk2_closed)
    p = g[:3, 3]
    U = _skew(u)
    Up = U @ p
    return ca.vertcat(k * u, p - (0.5 * k) * Up + dk2 * (U @ Up))


@dual("pose")
def inv(g):
    """The inverse pose ``[[R^T, -R^T p], [0, 1]]`` (used by the group error, eq. 15).

    Parameters
    ----------
    g : (4, 4) array_like or casadi.SX/MX
        Pose ``[[R, p], [0, 1]]``.

    Returns
    -------
    (4, 4) ndarray or casadi expression

    Raises
    ------
    ValueError
        Numeric input that is not a finite pose (last row ``[0, 0, 0, 1]``, R a rotation within
        1e-9; :func:`project` repairs a drifted one).

    Examples
    --------
    >>> g = exp([0.1, 0.2, 0.3, 1.0, 2.0, 3.0])
    >>> bool(np.allclose(compose(inv(g), g), np.eye(4)))
    True
    """
    R, p = g[:3, :3], g[:3, 3]
    return _pose(R.T, -R.T @ p)


@dual("pose", "pose")
def compose(g, h):
    """The group product ``g h`` (matrix product of Section 2, kept on SE(3) for symbols).

    Parameters
    ----------
    g, h : (4, 4) array_like or casadi.SX/MX
        Poses.

    Returns
    -------
    (4, 4) ndarray or casadi expression
        ``g h`` (the bottom row exactly ``[0, 0, 0, 1]``).

    Raises
    ------
    ValueError
        Numeric input that is not a finite pose (last row ``[0, 0, 0, 1]``, R a rotation within
        1e-9; :func:`project` repairs a drifted one).

    Examples
    --------
    >>> compose(pose(np.eye(3), [1.0, 0, 0]), pose(np.eye(3), [0, 2.0, 0]))[:3, 3]
    array([1., 2., 0.])
    """
    return _pose(g[:3, :3] @ h[:3, :3], g[:3, :3] @ h[:3, 3] + g[:3, 3])


@dual("pose")
def Ad(g):
    """The adjoint ``Ad_g = [[R, 0], [p^ R, R]]`` (eq. 3): spatial twist = Ad_g body twist.

    Parameters
    ----------
    g : (4, 4) array_like or casadi.SX/MX
        Pose ``[[R, p], [0, 1]]``.

    Returns
    -------
    (6, 6) ndarray or casadi expression
        Acting on twists in (omega, v) order.

    Raises
    ------
    ValueError
        Numeric input that is not a finite pose (last row ``[0, 0, 0, 1]``, R a rotation within
        1e-9; :func:`project` repairs a drifted one).

    Examples
    --------
    >>> g, xi = exp([0.1, 0.2, 0.3, 1.0, 2.0, 3.0]), np.array([0.3, -0.1, 0.2, 0.5, 0.0, 1.0])
    >>> bool(np.allclose(hat(Ad(g) @ xi), g @ hat(xi) @ inv(g)))
    True
    """
    R, p = g[:3, :3], g[:3, 3]
    return ca.vertcat(ca.horzcat(R, ca.DM.zeros(3, 3)), ca.horzcat(_skew(p) @ R, R))


@dual("vec6")
def ad(xi):
    """The bracket matrix ``ad_X = [[omega^, 0], [v^, omega^]]`` (eq. 3): ``[X, Y] = ad_X Y``.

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
        Numeric input that is not a finite 6-vector.

    Examples
    --------
    >>> X, Y = np.array([1.0, 0, 0, 0, 1.0, 0]), np.array([0, 1.0, 0, 0, 0, 1.0])
    >>> bool(np.allclose(hat(ad(X) @ Y), hat(X) @ hat(Y) - hat(Y) @ hat(X)))
    True
    """
    W, V = _skew(xi[:3]), _skew(xi[3:])
    return ca.vertcat(ca.horzcat(W, ca.DM.zeros(3, 3)), ca.horzcat(V, W))


@dual("vec6")
def coad(xi):
    """``ad_X^T = [[-omega^, -v^], [0, -omega^]]``: the matrix of ad*_X printed in eq. (11).

    The paper labels it ``-(ad_X)^T``; the matrix printed is ``+(ad_X)^T`` and that is what the
    Euler-Poincare equations need (docs/conventions.md). It acts on wrenches (torque, force).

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
        Numeric input that is not a finite 6-vector.

    Examples
    --------
    >>> X = np.array([0.1, 0.2, 0.3, 1.0, 2.0, 3.0])
    >>> bool(np.allclose(coad(X), ad(X).T))
    True
    """
    return ad(xi).T


def project(g) -> np.ndarray:
    """The pose with the rotation block replaced by the nearest rotation (``so3.project``), so
    that a drifted matrix is again an element of SE(3) (Section 2). Numeric only.

    Parameters
    ----------
    g : (4, 4) array_like
        A finite matrix whose rotation block may have drifted from SO(3).

    Returns
    -------
    (4, 4) ndarray
        ``[[so3.project(R), p], [0, 1]]`` (the last row is reset).

    Raises
    ------
    ValueError
        Input that is not a finite 4x4 matrix, or a rank-deficient rotation block.

    Examples
    --------
    >>> bool(np.allclose(project(1.01 * np.eye(4)), np.eye(4)))
    True
    """
    a = check_numeric(g, "mat:4x4", "g")
    out = np.eye(4)
    out[:3, :3] = so3.project(a[:3, :3])
    out[:3, 3] = a[:3, 3]
    return out
