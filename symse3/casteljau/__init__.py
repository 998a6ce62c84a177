"""Geodesic De Casteljau splines on SE(3) and their sample-and-hold discretisation.

Paper Section 3.2 (the De Casteljau algorithm on SE(3)) and Section 6.2.2 (eqs. 24-25).

A cubic is built from boundary data ``(g0, X0)`` at ``t = 0`` and ``(gf, Xf)`` at ``t = T``:

* ``g0, gf`` are 4x4 poses; ``X0, Xf`` are **body** twists ``g^-1 dg/dt = (omega, v)`` in the
  units of the curve's time t (so ``v`` is the body-frame linear velocity, ``R v`` the velocity
  of the position p).
* Time is scaled to ``tau = t / T`` in [0, 1]; the control points are the time-one geodesics
  ``g1 = Exp_{g0}(V_0^1)`` and ``g2 = Exp_{gf}(-V_2^1)`` with ``3 V_0^1 = T X0`` and
  ``3 V_2^1 = T Xf``; three levels of geodesic interpolation of the polygon ``g0, g1, g2, gf``
  at the same parameter tau give ``gamma(tau)``.

The geodesics depend on the metric structure (paper Section 2.1, eqs. 5-7):

``"screw"`` (Ad-invariant pseudo-Riemannian metric, eq. 5)
    geodesics ``g exp(s log(g^-1 h))`` (screw motions). The nested interpolation unrolls to the
    paper's ``gamma(t) = g0 e^{t V_0^1} e^{t V_0^2(t)} e^{t V_0^3(t)}``. The curve is invariant
    under changes of both the inertial and the body frame.
``"double_geodesic"`` (metric diag(alpha I, beta I) of SO(3) x R^3, eq. 6)
    every geodesic, the control points included, is split: ``R exp(s log(R^T R'))`` for the
    rotation and ``p + s (p' - p)`` for the position. The control points use the spatial
    velocity ``R0 v0``: ``p1 = p0 + T R0 v0 / 3``, ``p2 = pf - T Rf vf / 3``, so the position is
    exactly the cubic Bezier curve of the positions. Invariant under inertial frame changes
    only.

Everything is one CasADi expression in t. The body twist is exact: it is carried through the
construction by the chain rule (right Jacobians of exp and log, ``_interpolate``), which equals
CasADi's AD of the pose expression (tested) at about 60 % of its cost; the acceleration is the
CasADi forward derivative (``jtimes``) of the twist. Numeric evaluation over arrays of times uses
``Function.map``, and :func:`cubic_function` is the code-generatable trajectory generator.

The construction needs principal logarithms: each leg of the control polygon must rotate by
less than pi (then so do the legs of the intermediate polygons, see ``_check_legs``). Numeric
boundary data that violate this raise ValueError; split the motion with :func:`spline`.

This package makes the curves from boundary data and checks the data (:func:`cubic`,
:func:`spline`). The construction as expressions and :func:`cubic_function` are in
``symse3.casteljau._expr``, :class:`Curve` in ``symse3.casteljau._curve``, sample and hold in
``symse3.casteljau._sampled``; every name of ``__all__`` is importable from here.

Examples
--------
>>> from symse3 import se3
>>> g0, gf = np.eye(4), se3.exp([0.0, 0.0, 1.0, 1.0, 0.0, 0.0])
>>> rest = np.zeros(6)                                   # rest to rest, T = 2 s
>>> c = cubic(g0, rest, gf, rest, "double_geodesic", T=2.0)
>>> bool(np.allclose(c.pose(2.0), gf)), c.twist(1.0)[:3].round(12) + 0.0  # omega (rad/s)
(True, array([0.  , 0.  , 0.75]))
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from symse3._checks import check_numeric, is_symbolic
from symse3.casteljau._curve import Curve
from symse3.casteljau._expr import (
    STRUCTURES,
    _check_structure,
    _controls,
    _evaluator,
    cubic_function,
)
from symse3.casteljau._sampled import SampledCurve, sample_and_hold

# in the order of the API page (docs/api/casteljau.md orders the members by __all__)
__all__ = ["STRUCTURES", "Curve", "SampledCurve", "cubic_function", "cubic", "spline",
           "sample_and_hold"]

# Legs of the control polygon must rotate by less than this (principal logarithm).
_MAX_ANGLE = math.pi - 1e-6


def _data(g0, X0, gf, Xf, T):
    """Checked boundary data: DM for numbers, the expression itself for symbols."""
    out = []
    for x, kind, name in ((g0, "pose", "g0"), (X0, "vec6", "X0"), (gf, "pose", "gf"),
                          (Xf, "vec6", "Xf"), (T, "scalar", "T")):
        if is_symbolic(x):
            shape = {"pose": (4, 4), "vec6": (6, 1), "scalar": (1, 1)}[kind]
            if kind == "vec6" and x.shape == (1, 6):
                x = x.T
            if x.shape != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {x.shape}")
            out.append(x)
        else:
            out.append(ca.DM(check_numeric(x, kind, name)))
    if not is_symbolic(out[4]) and float(out[4]) <= 0:
        raise ValueError(f"T: the duration must be positive, got {float(out[4])}")
    return out


def _check_legs(structure: str, ctrl: np.ndarray) -> None:
    """ValueError unless each leg of the control polygon rotates by less than pi.

    The legs of the intermediate polygons then stay below pi too (so the principal logarithms
    along the construction are continuous): their relative rotation is
    ``exp((1 - tau) A) exp(tau B)`` for two legs A, B of the level above, whose angle is at most
    ``(1 - tau)|A| + tau |B|`` by the triangle inequality of the bi-invariant distance on SO(3).
    The rotation part of both structures is the same SO(3) construction.
    """
    width = 6 if structure == "screw" else 3
    angles = np.array([np.linalg.norm(ctrl[48 + width * i:51 + width * i], axis=0)
                       for i in range(3)])
    for i in range(ctrl.shape[1]):
        if not angles[:, i].max() < _MAX_ANGLE:
            raise ValueError(
                f"segment {i}: the legs of the De Casteljau control polygon rotate by "
                f"{np.round(angles[:, i], 4).tolist()} rad; each must be below pi (the "
                "principal logarithm jumps there). Use smaller boundary angular velocities "
                "(|omega| T / 3 < pi) or insert waypoints (spline)")


def cubic(g0, X0, gf, Xf, structure: str, T=1.0) -> Curve:
    """The geodesic De Casteljau cubic of Section 3.2 on [0, T] (boundary conditions eq. 12).

    Any argument may be a CasADi expression; the curve is then symbolic in its free symbols
    (``curve.params``).

    Parameters
    ----------
    g0, gf : (4, 4) array_like or casadi.SX/MX
        Poses at t = 0 and t = T.
    X0, Xf : (6,) array_like or casadi.SX/MX
        Body twists ``g^-1 dg/dt = (omega, v)`` at t = 0 and t = T (rad/s, m/s in the time
        units of t).
    structure : {"screw", "double_geodesic"}
        ``"screw"``: Ad-invariant metric, screw-motion geodesics; ``"double_geodesic"``:
        SO(3) x R^3, rotation geodesics and straight lines, translational control points from
        the spatial velocities ``R0 v0``, ``Rf vf``.
    T : float or casadi scalar
        Duration > 0 (s). The control points are ``g1 = Exp_{g0}(T X0 / 3)``,
        ``g2 = Exp_{gf}(-T Xf / 3)``.

    Returns
    -------
    Curve
        On [0, T]: ``pose(t)`` (4, 4), ``twist(t)`` and ``acceleration(t)`` (6,) in (omega, v)
        order; (n, 4, 4) and (n, 6) for n times.

    Raises
    ------
    ValueError
        An unknown structure; numeric data that are not poses / finite 6-vectors; T <= 0; a leg
        of the control polygon that rotates by pi or more (use :func:`spline`).

    Examples
    --------
    >>> import numpy as np
    >>> from symse3 import se3
    >>> c = cubic(np.eye(4), np.zeros(6), se3.exp([0, 0, 1, 1, 0, 0]), np.zeros(6), "screw", 2.0)
    >>> bool(np.allclose(c.pose(2.0), se3.exp([0, 0, 1, 1, 0, 0])))
    True
    >>> c.twist(np.array([0.0, 1.0, 2.0])).round(6)[:, 2] + 0.0  # (+ 0.0: no -0.0)
    array([0.  , 0.75, 0.  ])
    """
    _check_structure(structure)
    data = _data(g0, X0, gf, Xf, T)
    ctrl = _controls(structure)(*data)
    segments = None
    if not is_symbolic(*data):
        ctrl = np.array(ctrl)
        _check_legs(structure, ctrl)
        Tn = float(data[4])
        params = ()
        segments = (np.array([0.0]), np.array([Tn]), ctrl)
        ctrl = ca.DM(ctrl)
    else:
        Tn = data[4] if is_symbolic(data[4]) else float(data[4])
        params = ca.symvar(ca.veccat(*[d for d in data if is_symbolic(d)]))
    evaluator = _evaluator(structure)

    def build(t):
        return evaluator(t, 0, data[4], ctrl)

    return Curve(structure, 0.0, Tn, build, params, segments)


def spline(poses, twists, times, structure: str) -> Curve:
    """A C^1 piecewise De Casteljau curve through waypoints (end of Section 3.2).

    Segment i is :func:`cubic` from ``(poses[i], twists[i])`` to ``(poses[i+1], twists[i+1])``
    with duration ``times[i+1] - times[i]``; poses and body twists are continuous at the knots,
    the acceleration in general is not. Numeric data only.

    Parameters
    ----------
    poses : sequence of n (4, 4) array_like
        Waypoint poses.
    twists : sequence of n (6,) array_like, or (n, 6) array_like
        Body twists (omega, v) at the waypoints.
    times : (n,) array_like
        Strictly increasing knot times (s), n >= 2.
    structure : {"screw", "double_geodesic"}
        As :func:`cubic`.

    Returns
    -------
    Curve
        On ``[times[0], times[-1]]``.

    Raises
    ------
    ValueError
        Lengths that differ, times not strictly increasing, invalid poses or twists, or a leg
        of a segment's control polygon that rotates by pi or more.

    Examples
    --------
    >>> import numpy as np
    >>> from symse3 import se3
    >>> g = [np.eye(4), se3.exp([0, 0, 0.5, 1, 0, 0]), se3.exp([0, 0, 1.0, 2, 0, 0])]
    >>> s = spline(g, np.tile([0, 0, 0.5, 1, 0, 0], (3, 1)), [0.0, 1.0, 2.0], "screw")
    >>> bool(np.allclose(s.pose(1.0), g[1]))
    True
    """
    _check_structure(structure)
    try:
        ts = np.asarray(times, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError("times: expected a 1-D array of floats") from err
    if ts.ndim != 1 or ts.size < 2 or not np.all(np.isfinite(ts)):
        raise ValueError(f"times: expected a finite 1-D array of at least 2 times, got {times!r}")
    if np.any(np.diff(ts) <= 0):
        raise ValueError(f"times: expected strictly increasing times, got {ts.tolist()}")
    n = ts.size
    if len(poses) != n or len(twists) != n:
        raise ValueError(f"poses, twists, times: expected equal lengths, got {len(poses)}, "
                         f"{len(twists)}, {n}")
    gs = [check_numeric(g, "pose", f"poses[{i}]") for i, g in enumerate(poses)]
    Xs = [check_numeric(X, "vec6", f"twists[{i}]") for i, X in enumerate(twists)]
    m = n - 1
    ctrl = np.array(_controls(structure).map(m)(
        np.hstack(gs[:-1]), np.column_stack(Xs[:-1]), np.hstack(gs[1:]),
        np.column_stack(Xs[1:]), np.diff(ts).reshape(1, -1)))
    _check_legs(structure, ctrl)
    starts, durations, evaluator = ts[:-1], np.diff(ts), _evaluator(structure)

    def build(t):
        # one-hot selection of the active segment, then one evaluation of the cubic
        upper = [t >= ts[i] for i in range(1, m)]
        active = [1 - upper[0] if m > 1 else 1]
        active += [upper[i - 1] - upper[i] for i in range(1, m - 1)]
        active += [upper[-1]] if m > 1 else []
        w = ca.vertcat(*active)
        return evaluator(t, ca.mtimes(ca.DM(starts).T, w), ca.mtimes(ca.DM(durations).T, w),
                         ca.mtimes(ca.DM(ctrl), w))

    return Curve(structure, float(ts[0]), float(ts[-1] - ts[0]), build,
                 segments=(starts, durations, ctrl))
