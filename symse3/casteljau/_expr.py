"""The De Casteljau construction of Section 3.2 as CasADi expressions, and its Functions.

The control vector of one cubic segment (the four control poses of eq. 12 and the first-level
increments, ``_controls_expr``), the nested geodesic interpolation of the control polygon with
its body twist carried along by the chain rule (``_interpolate``, ``_casteljau_expr``), and the
per-structure ``casadi.Function`` objects built once from them: the control vector, the segment
evaluator, its numpy layout for the numeric front door, and the code-generatable
:func:`cubic_function`. Symbols in, expressions out: no checks of numeric data and no curve
objects here (those are in :mod:`symse3.casteljau`).
"""

from __future__ import annotations

import functools

import casadi as ca

from symse3 import se3, so3

STRUCTURES = ("screw", "double_geodesic")

# Layout of the control vector of one cubic segment (see _controls).
_NCTRL = {"screw": 4 * 12 + 3 * 6, "double_geodesic": 4 * 12 + 3 * 3}


def _check_structure(structure: str) -> str:
    if structure not in STRUCTURES:
        raise ValueError(f"structure: expected one of {STRUCTURES}, got {structure!r}")
    return structure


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
