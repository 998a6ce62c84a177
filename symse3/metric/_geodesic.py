"""Geodesics of a left-invariant metric on SE(3) (Prop. 2 with f = 0): the closed forms for
M_dg (eq. 6) and M_Ad (eq. 5), and the order-4 Runge-Kutta-Munthe-Kaas integrator for any other
constant metric, adaptive in its step count. The numeric and symbolic front doors are
:meth:`symse3.metric.Metric.geodesic` and :meth:`~symse3.metric.Metric.geodesic_twist`; this
module holds their machinery, one :class:`GeodesicSolver` per metric (it caches the
integrators it builds).
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from symse3 import se3, so3
from symse3._checks import check_numeric, check_symbolic, is_symbolic


class GeodesicSolver:
    """The geodesics of one ``metric`` (a :class:`symse3.metric.Metric`: its ``structure``, M,
    and its ``euler_poincare`` casadi.Function for the Jacobian); ``euler_poincare(M, Minv, X,
    f)`` builds the expression of Prop. 2. Plain attributes only, so a metric still pickles
    (process pools, Dask)."""

    def __init__(self, metric, euler_poincare):
        self.metric, self._euler_poincare = metric, euler_poincare
        self.structure = metric.structure
        self._integrators = {}

    def _ep(self, Y):
        M, Minv = ca.DM(self.metric.M), ca.DM(self.metric.Minv)
        return self._euler_poincare(M, Minv, Y, ca.DM.zeros(6))

    def solve(self, g0, X0, t, method="auto", steps=None, tol=1e-11):
        """(pose(s), body twist(s)) of :meth:`symse3.metric.Metric.geodesic` and
        :meth:`~symse3.metric.Metric.geodesic_twist` at t (their docstrings)."""
        if method not in ("auto", "rkmk4"):
            raise ValueError(f"method: expected 'auto' or 'rkmk4', got {method!r}")
        closed = self.structure if method == "auto" else None
        if is_symbolic(g0, X0, t):
            args = ((g0, "pose", "g0"), (X0, "vec6", "X0"), (t, "scalar", "t"))
            g0, X0, t = (check_symbolic(a, k, n) if isinstance(a, (ca.SX, ca.MX))
                         else ca.DM(check_numeric(a, k, n)) for a, k, n in args)
            if closed:
                return closed_geodesic(closed, g0, X0, t)
            n = 128 if steps is None else check_steps(steps)
            g, X = self._integrator(n)(g0, X0, ca.repmat(t / n, 1, n))
            return g[:, -4:], X[:, -1]
        g0 = check_numeric(g0, "pose", "g0")
        X0 = check_numeric(X0, "vec6", "X0")[:, 0]
        ts = np.asarray(t, dtype=float)
        if ts.ndim > 1 or not np.all(np.isfinite(ts)):
            raise ValueError(f"t: expected a finite float or 1-d array of times, got {t!r}")
        tv = np.atleast_1d(ts)
        if closed:
            f = closed_function(closed).map(tv.size)
            g, X = f(g0, X0, tv[None, :])
            g, X = np.asarray(g), np.asarray(X)
        else:
            g, X = self._integrate(g0, X0, tv, steps, tol)
        poses = g.reshape(4, tv.size, 4).transpose(1, 0, 2)
        twists = X.T
        if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(twists))):
            raise ValueError("geodesic: the Euler-Poincare solution is not finite (blow-up)")
        return (poses[0], twists[0]) if ts.ndim == 0 else (poses, twists)

    def _integrator(self, n: int) -> ca.Function:
        """n RKMK4 steps as one mapaccum Function (g0, X0, H[1 x n]) -> (g_k, X_k), k = 1..n."""
        # local names, not a second lookup: another thread may prune the cache in between
        integrator = self._integrators.get(n)
        if integrator is None:
            step = self._integrators.get("step")
            if step is None:
                step = self._integrators["step"] = rkmk4_step(self._ep)
            if len(self._integrators) > 32:    # bound the cache (keep the step)
                self._integrators = {k: v for k, v in self._integrators.items()
                                     if isinstance(k, str)}
            integrator = self._integrators[n] = step.mapaccum(f"metric_rkmk4_{n}", n, 2)
        return integrator

    def _integrate(self, g0, X0, tv, steps, tol):
        """RKMK4 solution at the times tv (any signs, any order): backward times use the
        reversed geodesic, ``g(-s; X0) = g(s; -X0)``, ``X(-s; X0) = -X(s; -X0)``."""
        g = np.zeros((4, tv.size, 4))
        X = np.zeros((6, tv.size))
        for sign in (1.0, -1.0):     # the two half-lines, not a loop over steps
            idx = np.flatnonzero(tv >= 0) if sign > 0 else np.flatnonzero(tv < 0)
            if idx.size == 0:
                continue
            gs, Xs = self._integrate_forward(g0, sign * X0, sign * tv[idx], steps, tol)
            g[:, idx, :] = gs.reshape(4, -1, 4)
            X[:, idx] = sign * Xs
        return g.reshape(4, -1), X

    def _integrate_forward(self, g0, X0, tv, steps, tol):
        """States at the times tv >= 0: segments between sorted times, m steps each (one
        mapaccum over all n*m steps; the output columns at segment ends are returned)."""
        order = np.argsort(tv, kind="stable")
        ts = tv[order]
        seg = np.diff(np.concatenate([[0.0], ts]))
        T = ts[-1]
        if T == 0:
            return np.tile(g0, (1, tv.size)), np.tile(X0[:, None], (1, tv.size))

        def solve(n_total):
            m = max(1, math.ceil(n_total * seg.max() / T - 1e-9))
            H = np.repeat(seg / m, m)[None, :]
            gk, Xk = self._integrator(H.size)(g0, X0, H)
            gk, Xk = np.asarray(gk), np.asarray(Xk)
            ends = (np.arange(ts.size) + 1) * m - 1
            gsel = gk.reshape(4, -1, 4)[:, ends, :].reshape(4, -1)
            return gsel, Xk[:, ends]

        if steps is not None:
            gs, Xs = solve(check_steps(steps))
        else:
            n = self._initial_steps(X0, T)
            gs, Xs = solve(n)
            xscale = max(1.0, np.max(np.abs(X0)))
            while True:
                if n * ts.size > 2 ** 21:
                    raise ValueError(f"geodesic: the RKMK4 integrator did not reach tol={tol:g} "
                                     f"with {n} steps on [0, {T:g}]")
                g2, X2 = solve(2 * n)
                if not (np.all(np.isfinite(g2)) and np.all(np.isfinite(X2))):
                    raise ValueError("geodesic: the Euler-Poincare solution is not finite")
                diff = max(np.max(np.abs(g2 - gs)) / max(1.0, np.max(np.abs(g2[:3, 3::4]))),
                           np.max(np.abs(X2 - Xs)) / xscale)
                n, gs, Xs = 2 * n, g2, X2
                if diff < 15 * tol:
                    break
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        return gs.reshape(4, -1, 4)[:, inv, :].reshape(4, -1), Xs[:, inv]

    def _initial_steps(self, X0, T):
        """A first step count from the rate ``rho = |X0| + |d(EP)/dX (X0)|`` (h rho = 0.05)."""
        J = np.asarray(self._ep_jacobian()(X0))
        rho = np.linalg.norm(X0) + np.linalg.norm(J, 2)
        return int(2 ** math.ceil(math.log2(max(8.0, T * rho / 0.05))))

    def _ep_jacobian(self) -> ca.Function:
        """d(EP)/dX, from the same Function as :meth:`euler_poincare` (built once)."""
        jac = self._integrators.get("ep_jacobian")
        if jac is None:
            ep = self.metric.function("euler_poincare")
            X = ca.SX.sym("X", 6)
            J = ca.jacobian(ep(X, ca.DM.zeros(6)), X)
            jac = self._integrators["ep_jacobian"] = ca.Function("metric_ep_jacobian", [X], [J])
        return jac


def rkmk4_step(ep) -> ca.Function:
    """One step of RKMK4 for ``gdot = g X``, ``M Xdot = coad(X) M X``: classical RK4 on
    ``(u, X)`` with ``udot = J_r(u)^-1 X`` (exact inverse right Jacobian = dexp^-1), u(0) = 0,
    then ``g <- g exp(u(h))``. Order 4 in g and X; g stays on SE(3) up to rounding."""
    g, X, h = ca.SX.sym("g", 4, 4), ca.SX.sym("X", 6), ca.SX.sym("h")

    def rhs(u, Y):
        return se3.right_jacobian_inv(u) @ Y, ep(Y)

    k1u, k1x = X, ep(X)
    k2u, k2x = rhs(0.5 * h * k1u, X + 0.5 * h * k1x)
    k3u, k3x = rhs(0.5 * h * k2u, X + 0.5 * h * k2x)
    k4u, k4x = rhs(h * k3u, X + h * k3x)
    u = h / 6 * (k1u + 2 * k2u + 2 * k3u + k4u)
    Xn = X + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
    return ca.Function("metric_rkmk4_step", [g, X, h], [se3.compose(g, se3.exp(u)), Xn],
                       ["g", "X", "h"], ["g_next", "X_next"])


def check_steps(steps) -> int:
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"steps: expected a positive integer, got {steps!r}")
    return int(steps)


def closed_geodesic(structure, g0, X0, t):
    """Closed-form geodesic and body twist at time t (expressions)."""
    if structure == "ad_invariant":
        return se3.compose(g0, se3.exp(t * X0)), X0
    w, v = X0[:3], X0[3:]
    R0, p0 = g0[:3, :3], g0[:3, 3]
    Rt = so3.exp(t * w)
    g = ca.vertcat(ca.horzcat(R0 @ Rt, p0 + t * (R0 @ v)), ca.DM([[0, 0, 0, 1]]))
    return g, ca.vertcat(w, Rt.T @ v)


@functools.cache
def closed_function(structure) -> ca.Function:
    g0, X0, t = ca.SX.sym("g0", 4, 4), ca.SX.sym("X0", 6), ca.SX.sym("t")
    g, X = closed_geodesic(structure, g0, X0, t)
    return ca.Function(f"metric_geodesic_{structure}", [g0, X0, t], [g, X],
                       ["g0", "X0", "t"], ["g", "X"])
