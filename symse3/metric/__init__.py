"""Left-invariant metric geometry on SE(3): connection, Euler-Poincare equations, curvature,
geodesics (paper Section 2, eqs. 4-10, Propositions 1 and 2).

A constant symmetric nondegenerate 6x6 matrix M defines the left-invariant (pseudo-)metric
``<X, Y> = X^T M Y`` on body twists (eq. 4). Everything is expressed on the Lie algebra, in the
basis A_1..A_6 of twists ``(omega, v)`` (rotation first, docs/conventions.md):

* Levi-Civita connection (Prop. 1, eq. 10, valid for any constant M, not only M_dg):
  ``nabla_X Y = 1/2 ([X, Y] - M^-1 (coad(X) M Y + coad(Y) M X))`` with ``coad(X) = ad_X^T``
  (the matrix printed in eq. 11; its label ``-(ad_X)^T`` is a sign slip, docs/conventions.md);
* Euler-Poincare equations (Prop. 2): ``M Xdot = coad(X) M X + f``; geodesics have f = 0;
* curvature ``R(X, Y) Z = nabla_X nabla_Y Z - nabla_Y nabla_X Z - nabla_[X,Y] Z``;
* geodesics: closed forms for M_dg (eq. 6) and M_Ad (eq. 5), a Lie-group Runge-Kutta
  (Munthe-Kaas) integrator of order 4 otherwise.

Theory and conventions: docs/metric.md. Every method accepts CasADi SX/MX (returns an
expression) or numbers (returns float64 numpy) through ``symse3._dual``.

This package makes metrics (:func:`double_geodesic`, :func:`ad_invariant`, :func:`rigid_body`).
:class:`Metric` is in ``symse3.metric._class``, the expressions of its methods and
:func:`structure_constants` in ``symse3.metric._expr``, its geodesics in
``symse3.metric._geodesic``; every name of ``__all__`` is importable from here.

Examples
--------
>>> m = double_geodesic()                       # M_dg = I
>>> X = [0.0, 0.0, 1.0, 1.0, 0.0, 0.0]          # spinning about z while moving along body x
>>> m.euler_poincare(X) + 0.0                   # the body velocity turns: Xdot = coad(X) X
array([ 0.,  0.,  0.,  0., -1.,  0.])
>>> m.geodesic(np.eye(4), X, 2.0)[:3, 3]        # the spatial path is a straight line
array([2., 0., 0.])
"""

from __future__ import annotations

import numpy as np

from symse3 import so3
from symse3._checks import check_numeric
from symse3.metric._class import DEGENERACY_TOL as DEGENERACY_TOL  # re-exported
from symse3.metric._class import Metric
from symse3.metric._expr import SYMMETRY_TOL, structure_constants

__all__ = ["Metric", "structure_constants", "double_geodesic", "ad_invariant", "rigid_body"]


def double_geodesic(alpha=1.0, beta=1.0) -> Metric:
    """The double-geodesic metric ``M_dg = diag(alpha I, beta I)`` (eq. 6), alpha, beta > 0: the
    product metric of SO(3) (bi-invariant) and R^3 (Euclidean).

    Parameters
    ----------
    alpha, beta : float
        Positive weights of rotation and translation.

    Returns
    -------
    Metric
        With ``structure == "double_geodesic"``.

    Raises
    ------
    ValueError
        alpha or beta not a positive finite number.

    Examples
    --------
    >>> double_geodesic(2.0, 1.0).M.diagonal()
    array([2., 2., 2., 1., 1., 1.])
    """
    alpha, beta = _positive(alpha, "alpha"), _positive(beta, "beta")
    return Metric(np.diag([alpha] * 3 + [beta] * 3))


def ad_invariant(alpha=1.0, beta=1.0) -> Metric:
    """The Ad-invariant pseudo-metric ``M_Ad = [[alpha I, beta I], [beta I, 0]]`` (eq. 5), beta
    != 0 (Killing + Klein forms). Indefinite; its geodesics are the screw motions g0 exp(t X).

    Parameters
    ----------
    alpha, beta : float
        Weights of the Killing and Klein forms; beta nonzero.

    Returns
    -------
    Metric
        With ``structure == "ad_invariant"``, ``is_positive_definite`` False.

    Raises
    ------
    ValueError
        alpha or beta not finite, or beta = 0.

    Examples
    --------
    >>> m = ad_invariant()
    >>> m.structure, m.is_positive_definite
    ('ad_invariant', False)
    """
    alpha, beta = (float(check_numeric(a, "scalar", n)[0, 0])
                   for a, n in ((alpha, "alpha"), (beta, "beta")))
    if beta == 0:
        raise ValueError("beta: M_Ad is degenerate for beta = 0")
    I3 = np.eye(3)
    return Metric(np.block([[alpha * I3, beta * I3], [beta * I3, np.zeros((3, 3))]]))


def rigid_body(mass, inertia, com) -> Metric:
    """The spatial inertia of a rigid body as a metric in (omega, v) order (eq. 4 with M the
    inertia tensor): body frame at the origin, centre of mass at ``com`` (body coordinates),
    ``inertia`` the 3x3 rotational inertia about the centre of mass (or its 3 principal moments).

    ``M = [[I_c - m c^ c^, m c^], [-m c^, m I]]``, i.e. ``1/2 X^T M X = 1/2 m |v + omega x c|^2
    + 1/2 omega^T I_c omega``. Non-diagonal for ``com != 0``; positive definite.

    Parameters
    ----------
    mass : float
        Positive mass (kg).
    inertia : (3, 3) or (3,) array_like
        Rotational inertia about the centre of mass (kg m^2), symmetric positive definite, or its
        principal moments.
    com : (3,) array_like
        Centre of mass in body coordinates (m).

    Returns
    -------
    Metric
        The 6x6 spatial inertia in (omega, v) order.

    Raises
    ------
    ValueError
        A non-positive mass, an inertia that is not symmetric positive definite, or com not a
        finite 3-vector.

    Examples
    --------
    >>> rigid_body(2.0, [0.1, 0.2, 0.3], [0.0, 0.0, 0.0]).M.diagonal()
    array([0.1, 0.2, 0.3, 2. , 2. , 2. ])
    """
    m = _positive(mass, "mass")
    Ic = np.asarray(inertia, dtype=float)
    if Ic.shape == (3,):
        Ic = np.diag(Ic)
    Ic = check_numeric(Ic, "mat3", "inertia")
    if np.max(np.abs(Ic - Ic.T)) > SYMMETRY_TOL * np.max(np.abs(Ic)) or \
            np.linalg.eigvalsh(0.5 * (Ic + Ic.T))[0] <= 0:
        raise ValueError("inertia: expected a symmetric positive definite 3x3 matrix")
    C = so3.hat(check_numeric(com, "vec3", "com")[:, 0])
    return Metric(np.block([[Ic - m * C @ C, m * C], [-m * C, m * np.eye(3)]]))


def _positive(x, name) -> float:
    x = float(check_numeric(x, "scalar", name)[0, 0])
    if x <= 0:
        raise ValueError(f"{name}: expected a positive number, got {x}")
    return x
