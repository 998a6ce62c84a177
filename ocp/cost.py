"""The acceleration cost J of paper Section 3.1 for any curve, by Gauss-Legendre quadrature."""

from __future__ import annotations

import functools

import numpy as np

from symse3 import metric as _metric

__all__ = ["acceleration_cost"]


@functools.cache
def _rule(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1) / 2, w / 2


def acceleration_cost(curve, metric=None, T=None, n: int = 16, panels: int = 4,
                      knots=None) -> float:
    """``J = int <nabla_gammadot gammadot, nabla_gammadot gammadot>_M dt`` (Section 3.1) of a curve.

    ``curve`` is any object with vectorised ``twist(t)`` and ``acceleration(t)`` (body twist and
    its exact time derivative, e.g. a ``symse3.casteljau.Curve``) and attributes ``t0``, ``T``.
    The body representative of ``nabla_gammadot gammadot`` is
    ``metric.covariant_acceleration(X, Xdot)`` (Prop. 1); J is integrated over
    ``[t0, t0 + T]`` (T defaults to ``curve.T``) by an n-point Gauss-Legendre rule on each of
    ``panels`` equal panels, or on the panels between ``knots`` (e.g. the knot times of a
    spline, whose acceleration jumps there). ``metric`` defaults to ``double_geodesic(1, 1)``.

    Parameters
    ----------
    curve : symse3.casteljau.Curve or similar
        With ``twist(t)``, ``acceleration(t)`` ((n, 6) for n times, (omega, v)) and ``t0``, ``T``.
    metric : symse3.metric.Metric or (6, 6) array_like, optional
        The metric M (default M_dg(1, 1)).
    T : float, optional
        Duration (s) to integrate over (default ``curve.T``).
    n : int
        Gauss-Legendre points per panel.
    panels : int
        Equal panels on ``[t0, t0 + T]`` (ignored with ``knots``).
    knots : array_like, optional
        Panel boundaries inside the interval.

    Returns
    -------
    float
        J, in (rad/s^2)^2 s (rotation) and (m/s^2)^2 s (translation) weighted by M.

    Raises
    ------
    ValueError
        An invalid metric, n, panels or T.

    Examples
    --------
    >>> import numpy as np
    >>> from symse3 import casteljau, se3
    >>> c = casteljau.cubic(np.eye(4), np.zeros(6), se3.exp([0, 0, 1.0, 0, 0, 0]), np.zeros(6),
    ...                     "double_geodesic")
    >>> round(acceleration_cost(c), 10)   # rest-to-rest 1 rad about z: int (6 - 12 t)^2 dt
    12.0
    """
    if metric is None:
        metric = _metric.double_geodesic(1.0, 1.0)
    elif not isinstance(metric, _metric.Metric):
        metric = _metric.Metric(metric)
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected a positive number of Gauss points, got {n!r}")
    t0 = float(getattr(curve, "t0", 0.0))
    T = float(curve.T if T is None else T)
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"T: expected a positive finite duration, got {T!r}")
    if knots is None:
        if not isinstance(panels, (int, np.integer)) or panels < 1:
            raise ValueError(f"panels: expected a positive integer, got {panels!r}")
        edges = np.linspace(t0, t0 + T, panels + 1)
    else:
        inside = np.asarray(knots, dtype=float)
        inside = inside[(inside > t0) & (inside < t0 + T)]
        edges = np.unique(np.concatenate([[t0], inside, [t0 + T]]))
    x, w = _rule(int(n))
    widths = np.diff(edges)
    ts = (edges[:-1, None] + widths[:, None] * x[None, :]).ravel()
    weights = (widths[:, None] * w[None, :]).ravel()
    X = np.atleast_2d(curve.twist(ts))
    A = np.atleast_2d(curve.acceleration(ts))
    U = np.array(metric.function("covariant_acceleration").map(ts.size)(X.T, A.T)).T
    return float(np.einsum("i,ij,jk,ik->", weights, U, metric.M, U))
