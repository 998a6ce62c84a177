"""The continuous curves of the discrete solutions of :mod:`ocp`: :class:`JointTrajectory` (a
joint trajectory of constant jerk per interval, and the end-effector curve it moves) and
:class:`SplineCurve` (the spline of a :class:`~ocp.SplineResult` between its nodes).

On interval k, ``t = t_k + s`` with ``s`` in ``[0, h_k]``::

    q(t)   = q_k + dq_k s + ddq_k s^2 / 2 + j_k s^3 / 6
    dq(t)  = dq_k + ddq_k s + j_k s^2 / 2
    ddq(t) = ddq_k + j_k s

so q is C^2 (a cubic spline in each joint) when the node values are consistent, which the
optimal control problems of :mod:`symse3.ocp.robot` impose as their (linear) dynamics. The end
effector's pose, body twist and its derivative follow from the robot's symbolic kinematics
(eq. 23 and Section 4.2): ``g = fk(q)``, ``X = J(q) dq``, ``Xdot = J(q) ddq + Jdot(q, dq) dq``.

A :class:`JointTrajectory` is therefore also a curve on SE(3) in the sense of
:func:`symse3.ocp.acceleration_cost` and of the simulator's reference tables (``t0``, ``T``,
``evaluate``, ``pose``, ``twist``, ``acceleration``), and a joint reference (``joints``).
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from symse3 import _numeric

__all__ = ["JointTrajectory", "SplineCurve", "polynomial", "mapped"]


def polynomial(x, j, s, n: int):
    """(q, dq, ddq) at local time s of an interval with start state ``x = (q, dq, ddq)`` (3n)
    and jerk j (n); works on numbers and CasADi expressions alike."""
    q, dq, ddq = x[:n], x[n:2 * n], x[2 * n:3 * n]
    return (q + dq * s + ddq * s**2 / 2 + j * s**3 / 6, dq + ddq * s + j * s**2 / 2,
            ddq + j * s)


@functools.lru_cache(maxsize=64)
def mapped(f: ca.Function, n: int) -> ca.Function:
    """``f.map(n)``, built once per (f, n)."""
    return f.map(n)


def batched(f: ca.Function, *rows) -> list[np.ndarray]:
    """``f`` on a batch in one call of its generated C (``symse3._numeric.batch_backend``:
    cached on disk; CasADi's map without a C compiler): item k of input i is row k of
    ``rows[i]``; outputs (m, nnz_out), column-major per item."""
    m = len(rows[0])
    rows = [np.ascontiguousarray(r, dtype=float).reshape(m, -1) for r in rows]
    return _numeric.batch_backend(f).evaluate(m, rows, [r.shape[1] for r in rows])


@functools.cache
def _end_effector(robot) -> ca.Function:
    """``(q, dq, ddq) -> (vec(g) column-major, X, Xdot)`` of the tip frame."""
    n = robot.nq
    q, dq, ddq = (ca.SX.sym(name, n) for name in ("q", "dq", "ddq"))
    J = robot.function("jacobian")(q)
    Xdot = J @ ddq + robot.function("jacobian_dot_times_qdot")(q, dq)
    return ca.Function(f"{robot.name}_end_effector", [q, dq, ddq],
                       [ca.vec(robot.function("fk")(q)), J @ dq, Xdot])


def _locate(times: np.ndarray, t):
    """(interval index, local time) of the times t on the grid ``times``; ValueError outside
    it (beyond a relative rounding tolerance)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    t0, t1 = times[0], times[-1]
    tol = 1e-9 * max(t1 - t0, 1.0)
    if not np.all(np.isfinite(t)) or np.any(t < t0 - tol) or np.any(t > t1 + tol):
        raise ValueError(f"t: expected times in [{t0}, {t1}]")
    t = np.clip(t, t0, t1)
    k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
    return k, t - times[k]


class JointTrajectory:
    """The joint trajectory through node states with constant jerk on each interval (module
    docstring), and the end-effector curve it moves.

    ``times`` (N + 1,) increasing; ``q, dq, ddq`` (N + 1, n) the node states; ``jerk`` (N, n).
    Evaluation outside ``[t0, t0 + T]`` raises ValueError (the ends are clamped within 1e-9 T).
    """

    def __init__(self, robot, times, q, dq, ddq, jerk):
        self.robot = robot
        self.times = np.asarray(times, dtype=float)
        self.q, self.dq, self.ddq = (np.asarray(a, dtype=float) for a in (q, dq, ddq))
        self.jerk = np.asarray(jerk, dtype=float)
        N = len(self.times) - 1
        if N < 1 or np.any(np.diff(self.times) <= 0):
            raise ValueError("times: expected at least two increasing times")
        for name, a, rows in (("q", self.q, N + 1), ("dq", self.dq, N + 1),
                              ("ddq", self.ddq, N + 1), ("jerk", self.jerk, N)):
            if a.shape != (rows, robot.nq):
                raise ValueError(f"{name}: expected shape {(rows, robot.nq)}, got {a.shape}")
        self.t0 = float(self.times[0])
        self.T = float(self.times[-1] - self.times[0])

    def __repr__(self) -> str:
        return (f"JointTrajectory({self.robot.name!r}, {len(self.times) - 1} intervals on "
                f"[{self.t0:g}, {self.t0 + self.T:g}] s)")

    def _locate(self, t):
        return _locate(self.times, t)

    def joints(self, t):
        """``(q, dq, ddq)`` at the times t, each (len(t), n)."""
        k, s = self._locate(t)
        x = np.hstack([self.q[k], self.dq[k], self.ddq[k]]).T
        return tuple(a.T for a in polynomial(x, self.jerk[k].T, s, self.robot.nq))

    def torques(self, t) -> np.ndarray:
        """Inverse dynamics ``tau = M(q) ddq + C(q, dq) dq + g(q)`` (eq. 22) along the
        trajectory at the times t, (len(t), n)."""
        return batched(self.robot.function("inverse_dynamics"), *self.joints(t))[0]

    def evaluate(self, t):
        """End-effector poses (m, 4, 4), body twists (m, 6) and their time derivatives (m, 6)
        at the times t, in one evaluation."""
        g, X, Xdot = batched(_end_effector(self.robot), *self.joints(t))
        return g.reshape(-1, 4, 4).transpose(0, 2, 1), X, Xdot

    def _one(self, t, which: int):
        out = self.evaluate(t)[which]
        return out[0] if np.ndim(t) == 0 else out

    def pose(self, t):
        """End-effector pose(s) ``fk(q(t))``."""
        return self._one(t, 0)

    def twist(self, t):
        """End-effector body twist(s) ``J(q) dq``, (omega, v)."""
        return self._one(t, 1)

    def acceleration(self, t):
        """Time derivative of the body twist, ``J(q) ddq + Jdot(q, dq) dq``."""
        return self._one(t, 2)


@functools.cache
def _spline_point() -> ca.Function:
    """``(g_k, X_k, A_k, X_k+1, A_k+1, h, s) -> (vec(g), X, Xdot)`` at local time s of an
    interval of a discrete acceleration-cost spline (:class:`SplineCurve`)."""
    from symse3 import se3
    from symse3.ocp import spline

    g16, h, s = ca.SX.sym("g", 16), ca.SX.sym("h"), ca.SX.sym("s")
    g = ca.reshape(g16, 4, 4)
    X0, A0, X1, A1 = (ca.SX.sym(name, 6) for name in ("X0", "A0", "X1", "A1"))

    def twist(tau):
        h00, h10 = 2 * tau**3 - 3 * tau**2 + 1, tau**3 - 2 * tau**2 + tau
        h01, h11 = -2 * tau**3 + 3 * tau**2, tau**3 - tau**2
        return h00 * X0 + h10 * h * A0 + h01 * X1 + h11 * h * A1

    def derivative(tau):
        d00, d10 = 6 * tau**2 - 6 * tau, 3 * tau**2 - 4 * tau + 1
        d01, d11 = -6 * tau**2 + 6 * tau, 3 * tau**2 - 2 * tau
        return (d00 * X0 + d01 * X1) / h + d10 * A0 + d11 * A1

    nodes = [twist(c * s / h) for c in spline._C]            # Gauss nodes of [0, s]
    pose = se3.compose(g, se3.exp(spline.magnus6(s, *nodes)))
    return ca.Function("spline_point", [g16, X0, A0, X1, A1, h, s],
                       [ca.vec(pose), twist(s / h), derivative(s / h)])


class SplineCurve:
    """The continuous curve of a one-segment :class:`~symse3.ocp.SplineResult`
    (:func:`~symse3.ocp.solve_spline`, :class:`~symse3.ocp.Planner`): on interval k the body twist
    is the cubic Hermite polynomial of the node values (X_k, A_k, X_{k+1}, A_{k+1}), as in the NLP,
    and the pose ``g_k exp(Omega(s))`` with Omega the sixth-order Magnus step over [t_k, t_k + s]. A
    curve in the sense of :func:`symse3.ocp.acceleration_cost` and of the simulator's reference
    tables."""

    def __init__(self, result):
        if len(result.jumps):
            raise ValueError("SplineCurve: one segment only (the acceleration jumps at knots)")
        self.result = result
        self.times = np.asarray(result.times, dtype=float)
        self.t0, self.T = float(self.times[0]), float(self.times[-1] - self.times[0])

    def evaluate(self, t):
        """Poses (m, 4, 4), body twists (m, 6) and their derivatives (m, 6) at the times t."""
        r = self.result
        k, s = _locate(self.times, t)
        h = self.times[k + 1] - self.times[k]
        g = r.poses[k].transpose(0, 2, 1).reshape(-1, 16).T              # column-major
        out = mapped(_spline_point(), len(k))(g, r.twists[k].T, r.accelerations[k].T,
                                          r.twists[k + 1].T, r.accelerations[k + 1].T, h, s)
        poses = np.array(out[0]).T.reshape(-1, 4, 4).transpose(0, 2, 1)
        return poses, np.array(out[1]).T, np.array(out[2]).T

    def pose(self, t):
        out = self.evaluate(t)[0]
        return out[0] if np.ndim(t) == 0 else out

    def twist(self, t):
        out = self.evaluate(t)[1]
        return out[0] if np.ndim(t) == 0 else out

    def acceleration(self, t):
        out = self.evaluate(t)[2]
        return out[0] if np.ndim(t) == 0 else out
