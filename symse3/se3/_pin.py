"""Twists, wrenches and operators between our order (omega, v) and Pinocchio's (v, omega).

symse3 orders twists rotation first, as the paper does (Section 2, docs/conventions.md);
Pinocchio orders them ``(v, omega)``. These conversions permute the rows of vectors and
Jacobians, and conjugate 6x6 operators (Ad, ad, Jacobians of exp/log) by the permutation, at the
boundary where the two meet. Numeric or symbolic; re-exported by :mod:`symse3.se3`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3._checks import check_numeric

__all__ = ["to_pin", "from_pin", "operator_to_pin", "operator_from_pin"]

# (v, omega) <-> (omega, v): the permutation is its own inverse.
_SWAP = np.block([[np.zeros((3, 3)), np.eye(3)], [np.eye(3), np.zeros((3, 3))]])


def _permute_rows(x, what):
    if isinstance(x, (ca.SX, ca.MX)):
        if x.shape[0] != 6:
            raise ValueError(f"{what}: expected 6 rows, got shape {x.shape}")
        return ca.vertcat(x[3:6, :], x[0:3, :])
    a = np.asarray(x, dtype=float)
    if a.shape[0] != 6 or not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: expected a finite array with 6 rows, got shape {a.shape}")
    return np.concatenate([a[3:6], a[0:3]])


def to_pin(xi):
    """A twist or wrench (6,), or a Jacobian (6, n), from our (omega, v) order (the paper's,
    Section 2) to Pinocchio's (v, omega) order (rows permuted).

    Parameters
    ----------
    xi : (6,) or (6, n) array_like, or casadi.SX/MX with 6 rows
        In (omega, v) order.

    Returns
    -------
    ndarray or casadi expression, the shape of ``xi``
        In (v, omega) order.

    Raises
    ------
    ValueError
        Input without 6 rows, or with a non-finite entry.

    Examples
    --------
    >>> to_pin([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    array([4., 5., 6., 1., 2., 3.])
    """
    return _permute_rows(xi, "to_pin")


def from_pin(nu):
    """A twist or wrench (6,), or a Jacobian (6, n), from Pinocchio's (v, omega) order to ours
    (the paper's, Section 2).

    Parameters
    ----------
    nu : (6,) or (6, n) array_like, or casadi.SX/MX with 6 rows
        In (v, omega) order (``pin.Motion.vector``, rows of ``pin.computeFrameJacobian``).

    Returns
    -------
    ndarray or casadi expression, the shape of ``nu``
        In (omega, v) order.

    Raises
    ------
    ValueError
        Input without 6 rows, or with a non-finite entry.

    Examples
    --------
    >>> from_pin(to_pin([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]))
    array([1., 2., 3., 4., 5., 6.])
    """
    return _permute_rows(nu, "from_pin")


def operator_to_pin(A):
    """A 6x6 operator on twists (Ad, ad, a Jacobian of exp/log) from our order to Pinocchio's:
    ``P A P`` with P the (omega, v) <-> (v, omega) permutation.

    Parameters
    ----------
    A : (6, 6) array_like or casadi.SX/MX
        An operator on twists in (omega, v) order.

    Returns
    -------
    (6, 6) ndarray or casadi expression
        The same operator on (v, omega) twists.

    Raises
    ------
    ValueError
        Numeric input that is not a finite 6x6 matrix.

    Examples
    --------
    >>> import pinocchio as pin
    >>> from symse3.se3 import Ad, exp
    >>> g = exp([0.1, 0.2, 0.3, 1.0, 2.0, 3.0])
    >>> bool(np.allclose(operator_to_pin(Ad(g)), pin.SE3(g).action))
    True
    """
    if isinstance(A, (ca.SX, ca.MX)):
        return _SWAP @ A @ _SWAP
    return _SWAP @ check_numeric(A, "mat6", "A") @ _SWAP


def operator_from_pin(A):
    """A 6x6 operator from Pinocchio's (v, omega) order to ours (the paper's eq. 3 layout).

    Parameters
    ----------
    A : (6, 6) array_like or casadi.SX/MX
        An operator on twists in (v, omega) order.

    Returns
    -------
    (6, 6) ndarray or casadi expression
        The same operator on (omega, v) twists (the permutation is its own inverse).

    Raises
    ------
    ValueError
        Numeric input that is not a finite 6x6 matrix.

    Examples
    --------
    >>> A = np.arange(36.0).reshape(6, 6)
    >>> bool(np.array_equal(operator_from_pin(operator_to_pin(A)), A))
    True
    """
    return operator_to_pin(A)
