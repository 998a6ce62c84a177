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

Examples
--------
>>> g0, gf = np.eye(4), se3.exp([0.0, 0.0, 1.0, 1.0, 0.0, 0.0])
>>> rest = np.zeros(6)                                   # rest to rest, T = 2 s
>>> c = cubic(g0, rest, gf, rest, "double_geodesic", T=2.0)
>>> bool(np.allclose(c.pose(2.0), gf)), c.twist(1.0)[:3].round(12) + 0.0  # omega (rad/s)
(True, array([0.  , 0.  , 0.75]))
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from symse3 import _numeric, se3, so3
from symse3._dual import check_numeric, is_symbolic

__all__ = ["STRUCTURES", "Curve", "SampledCurve", "cubic", "spline", "sample_and_hold",
           "cubic_function"]

STRUCTURES = ("screw", "double_geodesic")

# Legs of the control polygon must rotate by less than this (principal logarithm).
_MAX_ANGLE = math.pi - 1e-6
# Relative tolerance on the time domain for numeric evaluation.
_DOMAIN_TOL = 1e-12


def _checked_times(t, lo: float, hi: float, what: str) -> np.ndarray:
    """t as a float array within [lo, hi] (up to a relative rounding tolerance); ValueError
    for non-numbers, non-finite times or times outside."""
    try:
        ts = np.asarray(t, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"t: expected a float or an array of times, got {t!r}") from err
    if not np.all(np.isfinite(ts)):
        raise ValueError(f"t: expected finite times, got {t!r}")
    tol = _DOMAIN_TOL * max(1.0, abs(lo), abs(hi))
    if ts.size and (ts.min() < lo - tol or ts.max() > hi + tol):
        raise ValueError(f"t: the {what} is defined on [{lo}, {hi}], got times in "
                         f"[{ts.min()}, {ts.max()}]")
    return ts

# Layout of the control vector of one cubic segment (see _controls).
_NCTRL = {"screw": 4 * 12 + 3 * 6, "double_geodesic": 4 * 12 + 3 * 3}


def _check_structure(structure: str) -> str:
    if structure not in STRUCTURES:
        raise ValueError(f"structure: expected one of {STRUCTURES}, got {structure!r}")
    return structure


# --------------------------------------------------------------------------------------------
# Expression builders (CasADi SX/MX in, expressions out)
# --------------------------------------------------------------------------------------------

def _pose(R, p):
    return ca.vertcat(ca.horzcat(R, p), ca.DM([[0, 0, 0, 1]]))


def _flat(g):
    """A pose as 12 numbers: R column-major, then p."""
    return ca.vertcat(ca.vec(g[:3, :3]), g[:3, 3])


def _unflat(c):
    return ca.reshape(c[:9], 3, 3), c[9:12]


def _relative(g, h):
    """g^-1 h for poses (group inverse, no matrix inversion)."""
    R, p = g[:3, :3], g[:3, 3]
    S, q = h[:3, :3], h[:3, 3]
    return _pose(R.T @ S, R.T @ (q - p))


def _controls_expr(structure, g0, X0, gf, Xf, T):
    """Control vector of a cubic: 4 flattened control poses, then the 3 first-level increments.

    screw: increments V_0^1, V_1^1, V_2^1 (twists, g_{i+1} = g_i exp(V_i^1));
    double_geodesic: increments omega_i (rotation vectors, R_{i+1} = R_i exp(omega_i)).
    """
    V0, V2 = X0 * T / 3, Xf * T / 3
    if structure == "screw":
        g1 = g0 @ se3.exp(V0)
        g2 = gf @ se3.exp(-V2)
        g1 = _pose(g1[:3, :3], g1[:3, 3])
        g2 = _pose(g2[:3, :3], g2[:3, 3])
        V1 = se3.log(_relative(g1, g2))
        incs = [V0, V1, V2]
    else:
        R0, p0, Rf, pf = g0[:3, :3], g0[:3, 3], gf[:3, :3], gf[:3, 3]
        R1 = R0 @ so3.exp(V0[:3])
        R2 = Rf @ so3.exp(-V2[:3])
        p1 = p0 + R0 @ V0[3:]  # spatial velocity R0 v0: Bezier control point
        p2 = pf - Rf @ V2[3:]
        g1, g2 = _pose(R1, p1), _pose(R2, p2)
        incs = [V0[:3], so3.log(R1.T @ R2), V2[:3]]
    return ca.vertcat(*[_flat(g) for g in (g0, g1, g2, gf)], *incs)


class _SE3:
    """Screw geodesics: the group operations the construction needs, on 4x4 poses."""

    exp, log = staticmethod(se3.exp), staticmethod(se3.log)
    jr, jr_inv = staticmethod(se3.right_jacobian), staticmethod(se3.right_jacobian_inv)
    relative = staticmethod(_relative)

    @staticmethod
    def mul(a, b):
        return _pose(a[:3, :3] @ b[:3, :3], a[:3, :3] @ b[:3, 3] + a[:3, 3])

    @staticmethod
    def ad_inv(g, x):
        """Ad_{g^-1} x = (R^T w, R^T (v - p x w))."""
        R, p = g[:3, :3], g[:3, 3]
        return ca.vertcat(R.T @ x[:3], R.T @ (x[3:] - ca.cross(p, x[:3])))


class _SO3:
    """Rotation geodesics, on 3x3 rotations."""

    exp, log = staticmethod(so3.exp), staticmethod(so3.log)
    jr, jr_inv = staticmethod(so3.right_jacobian), staticmethod(so3.right_jacobian_inv)

    @staticmethod
    def relative(a, b):
        return a.T @ b

    @staticmethod
    def mul(a, b):
        return a @ b

    @staticmethod
    def ad_inv(R, w):
        return R.T @ w


def _interpolate(group, points, vels, tau):
    """One level of De Casteljau: c_i = a exp(tau W), W = log(a^-1 b), for consecutive a, b,
    with the body velocities d/dtau carried along by the chain rule:
    ``xi_rel = xi_b - Ad_{rel^-1} xi_a``, ``dW = J_r(W)^-1 xi_rel`` (derivative of log) and
    ``xi_c = Ad_{exp(-tau W)} xi_a + J_r(tau W) (W + tau dW)`` (derivative of exp)."""
    new_points, new_vels = [], []
    for a, b, xa, xb in zip(points[:-1], points[1:], vels[:-1], vels[1:], strict=True):
        rel = group.relative(a, b)
        W = group.log(rel)
        dW = group.jr_inv(W) @ (xb - group.ad_inv(rel, xa))
        E = group.exp(tau * W)
        new_points.append(group.mul(a, E))
        new_vels.append(group.ad_inv(E, xa) + group.jr(tau * W) @ (W + tau * dW))
    return new_points, new_vels


def _casteljau_expr(structure, tau, ctrl):
    """Nested geodesic interpolation of the control polygon at parameter tau (Section 3.2).

    ``tau`` must be an SX symbol. Returns the pose and its body velocity ``g^-1 dg/dtau``
    (exact, by the chain rule through the construction). Level 1 uses the stored increments:
    ``g_i exp(tau V_i^1)`` has the constant body velocity ``V_i^1``.
    """
    Rs, ps = zip(*[_unflat(ctrl[12 * i:12 * i + 12]) for i in range(4)], strict=True)
    if structure == "screw":
        V = [ctrl[48 + 6 * i:54 + 6 * i] for i in range(3)]
        pts = [_SE3.mul(_pose(Rs[i], ps[i]), se3.exp(tau * V[i])) for i in range(3)]
        for _ in range(2):  # levels 2 and 3
            pts, V = _interpolate(_SE3, pts, V, tau)
        return pts[0], V[0]
    w = [ctrl[48 + 3 * i:51 + 3 * i] for i in range(3)]
    rots = [Rs[i] @ so3.exp(tau * w[i]) for i in range(3)]
    for _ in range(2):
        rots, w = _interpolate(_SO3, rots, w, tau)
    pos = list(ps)
    for _ in range(3):  # De Casteljau on R^3: the cubic Bezier of the positions
        pos = [(1 - tau) * a + tau * b for a, b in zip(pos[:-1], pos[1:], strict=True)]
    return _pose(rots[0], pos[0]), ca.vertcat(w[0], rots[0].T @ ca.jtimes(pos[0], tau, 1))


@functools.cache
def _controls(structure: str) -> ca.Function:
    g0, gf = ca.SX.sym("g0", 4, 4), ca.SX.sym("gf", 4, 4)
    X0, Xf, T = ca.SX.sym("X0", 6), ca.SX.sym("Xf", 6), ca.SX.sym("T")
    return ca.Function(f"casteljau_{structure}_controls", [g0, X0, gf, Xf, T],
                       [_controls_expr(structure, g0, X0, gf, Xf, T)],
                       ["g0", "X0", "gf", "Xf", "T"], ["ctrl"])


@functools.cache
def _evaluator(structure: str) -> ca.Function:
    """(t, t0, T, ctrl) -> (pose, twist, acceleration) of one cubic segment on [t0, t0 + T].

    The twist is the body velocity of the construction divided by T (d/dt = d/dtau / T); the
    acceleration its CasADi forward derivative in t.
    """
    t, t0, T = ca.SX.sym("t"), ca.SX.sym("t0"), ca.SX.sym("T")
    ctrl = ca.SX.sym("ctrl", _NCTRL[structure])
    tau = ca.SX.sym("tau")
    pose, xi = _casteljau_expr(structure, tau, ctrl)
    pose, twist = ca.substitute([pose, xi / T], [tau], [(t - t0) / T])
    outs = [pose, twist, ca.jtimes(twist, t, 1)]
    return ca.Function(f"casteljau_{structure}_eval", [t, t0, T, ctrl], outs,
                       ["t", "t0", "T", "ctrl"], ["pose", "twist", "acceleration"])


@functools.cache
def cubic_function(structure: str) -> ca.Function:
    """The De Casteljau cubic (Section 3.2) as one code-generatable ``casadi.Function``.

    ``casteljau_<structure>(t, g0, X0, gf, Xf, T) -> (pose, twist, acceleration)`` with t in
    [0, T], poses 4x4, body twists (omega, v); the same expression as :func:`cubic`, with the
    boundary data as run-time inputs (a trajectory generator for a C control loop). It does not
    check the data: keep the legs of the control polygon below a rotation of pi.

    Parameters
    ----------
    structure : {"screw", "double_geodesic"}
        As :func:`cubic`.

    Returns
    -------
    casadi.Function
        Inputs ``t`` (1x1), ``g0`` (4x4), ``X0`` (6x1), ``gf`` (4x4), ``Xf`` (6x1), ``T``
        (1x1); outputs ``pose`` (4x4), ``twist`` and ``acceleration`` (6x1, (omega, v)).

    Raises
    ------
    ValueError
        An unknown structure.

    Examples
    --------
    >>> import numpy as np
    >>> f = cubic_function("screw")
    >>> g, X, A = f(0.0, np.eye(4), [0, 0, 1, 1, 0, 0], np.eye(4), [0, 0, 1, 1, 0, 0], 2.0)
    >>> np.allclose(np.array(X).ravel(), [0, 0, 1, 1, 0, 0])
    True
    """
    _check_structure(structure)
    t, g0, gf = ca.SX.sym("t"), ca.SX.sym("g0", 4, 4), ca.SX.sym("gf", 4, 4)
    X0, Xf, T = ca.SX.sym("X0", 6), ca.SX.sym("Xf", 6), ca.SX.sym("T")
    ctrl = _controls_expr(structure, g0, X0, gf, Xf, T)
    outs = _evaluator(structure)(t, 0, T, ctrl)
    return ca.Function(f"casteljau_{structure}", [t, g0, X0, gf, Xf, T], list(outs),
                       ["t", "g0", "X0", "gf", "Xf", "T"], ["pose", "twist", "acceleration"])


# --------------------------------------------------------------------------------------------
# Curves
# --------------------------------------------------------------------------------------------

_OUTPUTS = ("pose", "twist", "acceleration")


@functools.cache
def _numeric_evaluator(structure: str) -> ca.Function:
    """:func:`_evaluator` with the pose written row-major (numpy's layout), for the batch loop
    of the numeric front door (symse3._numeric.batch_backend)."""
    t, t0, T = ca.SX.sym("t"), ca.SX.sym("t0"), ca.SX.sym("T")
    ctrl = ca.SX.sym("ctrl", _NCTRL[structure])
    pose, twist, acc = _evaluator(structure)(t, t0, T, ctrl)
    return ca.Function(f"casteljau_{structure}_numeric", [t, t0, T, ctrl],
                       [ca.vec(pose.T), twist, acc], ["t", "t0", "T", "ctrl"],
                       ["pose", "twist", "acceleration"])


class Curve:
    """A curve t -> g(t) in SE(3) on [t0, t0 + T], given by one CasADi expression in t.

    ``pose(t)``, ``twist(t)`` (body twist ``g^-1 dg/dt``) and ``acceleration(t)`` (its time
    derivative) accept a float (-> (4, 4) / (6,)), an array of times of any shape (-> that shape
    followed by (4, 4) / (6,), one call of generated C) or a CasADi symbol (-> expression).
    ``function`` is ``Function('curve', [t, *params], [pose, twist, acceleration])``;
    ``params`` are the free symbols of symbolic boundary data (empty for numeric data).

    For numeric data the curve keeps its segments (start times, durations, control vectors) and
    evaluates the cached per-structure segment Function on them (no symbolic work per curve).
    The result at a time depends on nothing else: not on the other times of the call, not on
    earlier calls, not on the thread.
    Made by :func:`cubic` and :func:`spline`, not by hand.

    Attributes
    ----------
    structure : str
        ``"screw"`` or ``"double_geodesic"``.
    t0, T : float
        Start time and duration (s): the curve is defined on ``[t0, t0 + T]``.
    params : list of casadi symbols
        The free symbols of symbolic boundary data.

    Examples
    --------
    >>> c = cubic(np.eye(4), np.zeros(6), np.eye(4), np.zeros(6), "double_geodesic")
    >>> c, c.pose(0.5).shape, c.twist([0.0, 0.5]).shape
    (Curve('double_geodesic', t in [0.0, 1.0]), (4, 4), (2, 6))
    """

    def __init__(self, structure: str, t0: float, T: float, build, params=(), segments=None):
        self.structure = structure
        self.t0 = t0
        self.T = T
        self._build = build  # t (SX or MX symbol/expression) -> (pose, twist, acceleration)
        self.params = list(params)
        self._segments = segments  # (starts (m,), durations (m,), ctrl (nctrl, m)) or None
        self._function = None

    @property
    def function(self) -> ca.Function:
        """``Function('curve', [t, *params], [pose, twist, acceleration])``, built once.

        Returns
        -------
        casadi.Function
            ``t`` (1x1) and the params in; ``pose`` (4x4), ``twist``, ``acceleration`` (6x1,
            (omega, v)) out: for ``map``, derivatives or code generation.
        """
        if self._function is None:
            sym = ca.MX if any(isinstance(p, ca.MX) for p in self.params) else ca.SX
            t = sym.sym("t")
            self._function = ca.Function(
                "curve", [t, *self.params], list(self._build(t)),
                ["t"] + [f"p{i}" for i in range(len(self.params))], list(_OUTPUTS))
        return self._function

    def __repr__(self) -> str:
        return f"Curve({self.structure!r}, t in [{self.t0}, {self.t0 + self.T}])"

    def evaluate(self, t):
        """``(pose, twist, acceleration)`` at numeric times t from one evaluation:
        ``(4, 4), (6,), (6,)`` for a float, ``(..., 4, 4), (..., 6), (..., 6)`` for an array of
        times of shape ``(...)``: one call of generated C for all of them (symse3._numeric).

        Parameters
        ----------
        t : float or array_like of any shape
            Times in ``[t0, t0 + T]`` (s).

        Returns
        -------
        tuple of ndarray
            Pose, body twist (omega, v) (rad/s, m/s) and its time derivative.

        Raises
        ------
        ValueError
            Symbolic boundary data, times that are not finite or outside the domain, or a
            non-finite value.

        Examples
        --------
        >>> c = cubic(np.eye(4), np.zeros(6), se3.exp([0, 0, 1, 1, 0, 0]), np.zeros(6), "screw")
        >>> g, X, A = c.evaluate([0.0, 0.5, 1.0])
        >>> g.shape, X.shape, A.shape
        ((3, 4, 4), (3, 6), (3, 6))
        """
        if self.params:
            raise ValueError("the boundary data of this curve are symbolic: evaluate it at a "
                             "symbol t, or call curve.function with values for curve.params")
        ts = _checked_times(t, self.t0, self.t0 + self.T, "curve")
        tt = ts.reshape(-1)
        n = tt.size
        starts, durations, ctrl = self._segments
        k = np.clip(np.searchsorted(starts, tt, side="right") - 1, 0, starts.size - 1)
        # one batch of generated C (the per-structure segment evaluator), any number of times
        pose, twist, acc = _numeric.batch_backend(_numeric_evaluator(self.structure)).evaluate(
            n, [tt, starts[k], durations[k], np.ascontiguousarray(ctrl[:, k].T)],
            [1, 1, 1, ctrl.shape[0]])
        if not (np.isfinite(pose.sum()) and np.isfinite(twist.sum()) and np.isfinite(acc.sum())):
            raise ValueError("non-finite value (a leg of the control polygon reached a rotation "
                             "of pi)")
        return (pose.reshape(*ts.shape, 4, 4), twist.reshape(*ts.shape, 6),
                acc.reshape(*ts.shape, 6))

    def _evaluate(self, t, which: int):
        if is_symbolic(t):
            return self._build(t)[which]
        return self.evaluate(t)[which]

    def pose(self, t):
        """The pose g(t), 4x4.

        Parameters
        ----------
        t : float, (n,) array_like or casadi.SX/MX
            Time(s) in ``[t0, t0 + T]`` (s), or a symbol.

        Returns
        -------
        (4, 4) or (n, 4, 4) ndarray, or a casadi expression for a symbolic t
            The pose.

        Raises
        ------
        ValueError
            As :meth:`evaluate`.
        """
        return self._evaluate(t, 0)

    def twist(self, t):
        """The body twist ``vee(g(t)^-1 dg/dt)`` = (omega, v), exact (CasADi AD).

        Parameters
        ----------
        t : float, (n,) array_like or casadi.SX/MX
            Time(s) in ``[t0, t0 + T]`` (s), or a symbol.

        Returns
        -------
        (6,) or (n, 6) ndarray, or a casadi expression for a symbolic t
            The twist, (omega, v) in rad/s, m/s.

        Raises
        ------
        ValueError
            As :meth:`evaluate`.
        """
        return self._evaluate(t, 1)

    def acceleration(self, t):
        """The time derivative of the body twist, exact (CasADi AD).

        Parameters
        ----------
        t : float, (n,) array_like or casadi.SX/MX
            Time(s) in ``[t0, t0 + T]`` (s), or a symbol.

        Returns
        -------
        (6,) or (n, 6) ndarray, or a casadi expression for a symbolic t
            The acceleration, (omega, v) in rad/s^2, m/s^2.

        Raises
        ------
        ValueError
            As :meth:`evaluate`.
        """
        return self._evaluate(t, 2)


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


# --------------------------------------------------------------------------------------------
# Sample and hold: piecewise screw motion (Section 6.2.2)
# --------------------------------------------------------------------------------------------

@dataclass
class SampledCurve:
    """A continuous piecewise screw motion: ``g(t_k + s) = poses[k] exp(s twists[k])``.

    ``times`` (K+1,), ``poses`` (K+1, 4, 4) = the sampled curve, ``twists`` (K, 6) the constant
    body twists held on ``[times[k], times[k+1]]`` (rad/s, m/s). Made by
    :func:`sample_and_hold`.

    Examples
    --------
    >>> c = cubic(np.eye(4), np.zeros(6), se3.exp([0, 0, 1, 1, 0, 0]), np.zeros(6), "screw")
    >>> sh = sample_and_hold(c, 0.5)
    >>> sh.times, sh.poses.shape, sh.twists.shape
    (array([0. , 0.5, 1. ]), (3, 4, 4), (2, 6))
    """

    times: np.ndarray
    poses: np.ndarray
    twists: np.ndarray

    def _index(self, t):
        ts = _checked_times(t, self.times[0], self.times[-1], "sampled curve")
        k = np.clip(np.searchsorted(self.times, ts, side="right") - 1, 0, len(self.twists) - 1)
        return ts, k

    def pose(self, t):
        """The piecewise screw motion at t (eq. 25): (4, 4) or (n, 4, 4).

        Parameters
        ----------
        t : float or (n,) array_like
            Times in ``[times[0], times[-1]]`` (s).

        Returns
        -------
        (4, 4) or (n, 4, 4) ndarray

        Raises
        ------
        ValueError
            Times that are not finite or outside the domain.
        """
        ts, k = self._index(t)
        # g_k exp(s V_k), one batch of the compiled exp and product for all times
        return se3.compose(self.poses[k], se3.exp((ts - self.times[k])[..., None]
                                                  * self.twists[k]))

    def twist(self, t):
        """The held body twist V_k at t (right-continuous; the last one at the end time).

        Parameters
        ----------
        t : float or (n,) array_like
            Times in ``[times[0], times[-1]]`` (s).

        Returns
        -------
        (6,) or (n, 6) ndarray
            ``(omega, v)`` (rad/s, m/s).

        Raises
        ------
        ValueError
            Times that are not finite or outside the domain.
        """
        ts, k = self._index(t)
        return self.twists[k]


def sample_and_hold(curve: Curve, dt: float) -> SampledCurve:
    """First-order sample and hold of a curve as a piecewise screw motion (eqs. 24-25).

    Samples ``g_k = curve(t0 + k dt)`` (the last interval is shorter if T/dt is not an integer)
    and the constant body twists ``V_k = log(g_k^-1 g_{k+1}) / dt_k``, so that
    ``g(t_k + s) = g_k exp(s V_k)`` for s in [0, dt_k] and the samples are reproduced exactly.
    The paper's eq. (24) writes ``V_k = log(...)`` for the increment over one sampling period and
    eq. (25) ``g_k e^{V_k theta T}`` with theta in [0, 1]; here V_k is the increment divided by
    the period, i.e. a velocity, so that eq. (25) reads ``g_k exp(s V_k)`` with s = theta T.

    Parameters
    ----------
    curve : Curve
        A numeric curve (:func:`cubic`, :func:`spline`).
    dt : float
        Sampling period > 0 (s).

    Returns
    -------
    SampledCurve
        K = ceil(T / dt) intervals: times (K+1,), poses (K+1, 4, 4), twists (K, 6).

    Raises
    ------
    ValueError
        A curve that is not a numeric Curve, or dt not a positive finite number.

    Examples
    --------
    >>> import numpy as np
    >>> c = cubic(np.eye(4), np.zeros(6), se3.exp([0, 0, 1, 1, 0, 0]), np.zeros(6), "screw")
    >>> sh = sample_and_hold(c, 0.25)
    >>> sh.twists.shape, bool(np.allclose(sh.pose(0.6), c.pose(0.6), atol=0.02))
    ((4, 6), True)
    """
    if not isinstance(curve, Curve):
        raise ValueError(f"curve: expected a Curve, got {type(curve).__name__}")
    if curve.params:
        raise ValueError("curve: sample_and_hold needs numeric boundary data")
    try:
        dt = float(dt)
    except (TypeError, ValueError) as err:
        raise ValueError(f"dt: expected a positive float, got {dt!r}") from err
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a positive float, got {dt}")
    steps = max(int(math.ceil(curve.T / dt - 1e-9)), 1)
    times = curve.t0 + np.minimum(np.arange(steps + 1) * dt, curve.T)
    times[-1] = curve.t0 + curve.T
    poses = curve.pose(times)
    # V_k = log(g_k^-1 g_(k+1)) / dt_k (eq. 24), one batch for all intervals
    twists = se3.log(se3.compose(se3.inv(poses[:-1]), poses[1:])) / np.diff(times)[:, None]
    return SampledCurve(times, poses, twists)
