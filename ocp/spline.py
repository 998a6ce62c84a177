"""The acceleration-cost spline on SE(3) (paper Section 3.1, Theorem 1) as an optimal control
problem.

Minimise ``J = int_0^T <nabla_gammadot gammadot, nabla_gammadot gammadot>_M dt`` over curves on
SE(3) with given end poses and body twists, for any positive-definite constant metric M.

The discretisation lives on the group (no pose is ever a free 4x4 matrix):

* the time grid has N uniform intervals per segment; on interval k the body twist X(t) is the
  cubic Hermite polynomial of the node values (X_k, A_k, X_{k+1}, A_{k+1}), ``A = Xdot``, so X is
  C^1 and the covariant acceleration ``U = Xdot + connection(X, X)`` (Prop. 1) is continuous;
* the pose is propagated by the sixth-order Magnus integrator of ``gdot = g X`` on the three
  Gauss-Legendre nodes of the interval, ``g_{k+1} = g_k exp(Omega_k)``;
* each node pose is a chart around a reference pose, ``g_k = gref_k exp(xi_k)`` (gref from the
  warm start, passed as NLP *parameters*), and the dynamics are the group defects
  ``log(g_{k+1}^-1 g_k exp(Omega_k)) = 0`` (smooth at 0 with exact derivatives);
* J is the three-point Gauss-Legendre quadrature of ``<U, U>_M`` on each interval.

Each ingredient is exact for polynomials of degree 5 or has a local error O(h^7), so the cost
converges at order 6 in h (measured in tests/test_ocp.py and docs/ocp.md). The NLP is built once
per (number of segments, N, metric) -- interval lengths, boundary twists and reference poses are
parameters -- and solved by IPOPT with exact Hessians.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from symse3 import casteljau, se3
from symse3 import metric as _metric
from symse3._checks import check_numeric

# the discretisation and its NLP; the private names are re-exported for the stage form
# (planner), trajectory, _stages, _robot_model, the bench and the tests
from symse3.ocp._spline_nlp import _IPOPT, _assemble, _compiled_interval, _interval, _problem  # noqa: F401
from symse3.ocp._spline_scheme import _C, _W, _hermite, _pose12, magnus6  # noqa: F401

__all__ = ["SplineResult", "SolveError", "solve_spline", "solve_spline_through",
           "theorem1_residual", "magnus6", "ORDER"]

#: Order of accuracy of the discretisation in the interval length h (cost and nodal values).
ORDER = 6


class SolveError(RuntimeError):
    """IPOPT did not converge. ``status`` is IPOPT's return status, ``iterations`` its count and
    ``iterate`` the last iterate (a :class:`SplineResult` whose cost is that of the iterate, or
    the robot OCP's ``RobotMotion``; None for a task refused before solving, such as a goal
    beyond the robot's reach, status ``"Unreachable_Goal"``)."""

    def __init__(self, message: str, status: str, iterations: int, iterate: SplineResult):
        super().__init__(message)
        self.status, self.iterations, self.iterate = status, iterations, iterate


@dataclass(frozen=True)
class SplineResult:
    """A discrete acceleration-cost spline.

    ``times`` (n,), ``poses`` (n, 4, 4), body ``twists`` (n, 6) and ``accelerations`` (n, 6)
    (``d/dt`` of the body twist; at an interior knot the value just after it) at the grid nodes;
    ``cost`` the discrete J; ``knots`` the node indices of the waypoints and ``jumps`` the jump
    ``A(t_k+) - A(t_k-)`` at each interior knot (free variables of the NLP, zero for a C^2
    optimum); ``stats`` holds IPOPT's ``status``, ``iterations``, ``wall_time`` (s) and the
    ``build_time`` (s, 0 when the NLP came from the cache).
    """

    times: np.ndarray
    poses: np.ndarray
    twists: np.ndarray
    accelerations: np.ndarray
    cost: float
    stats: dict = field(default_factory=dict)
    knots: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    jumps: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))




# ----------------------------------------------------------------------------- inputs


def _as_metric(metric):
    if metric is None:
        return _metric.double_geodesic(1.0, 1.0)
    if not isinstance(metric, _metric.Metric):
        metric = _metric.Metric(check_numeric(metric, "mat6", "metric"))
    if not metric.is_positive_definite:
        raise ValueError("metric: the acceleration cost needs a positive-definite metric M; this "
                         "one is indefinite (e.g. the Ad-invariant metric), so J would be "
                         "unbounded below")
    return metric


def _check_N(N) -> int:
    if not isinstance(N, (int, np.integer)) or isinstance(N, bool) or N < 2:
        raise ValueError(f"N: expected an integer number of intervals >= 2, got {N!r}")
    return int(N)


def _check_times(times) -> np.ndarray:
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError(f"times: expected a strictly increasing finite 1-D array of at least two "
                         f"knot times, got {times!r}")
    return t


def _eval_curve(curve, t):
    """Poses, twists, accelerations of a Curve at the (global) times t."""
    return tuple(np.asarray(x) for x in curve.evaluate(t))  # one evaluation gives all three


def _chord_twists(poses, times):
    """Body twists at the knots from the neighbouring chords (the warm start's knot velocities):
    the mean of ``log(g_{k-1}^-1 g_k) / dt`` and ``log(g_k^-1 g_{k+1}) / dt``."""
    chords = np.array([se3.log(se3.inv(a) @ b) / (tb - ta) for a, b, ta, tb in
                       zip(poses[:-1], poses[1:], times[:-1], times[1:], strict=True)])
    return 0.5 * (chords[:-1] + chords[1:])


def _warm_start(warm_start, poses, twists, times, N):
    """Poses, twists and accelerations at every grid node, from a structure name, a Curve or a
    SplineResult on the same grid."""
    grid = _grid(times, N)
    if warm_start is None:
        warm_start = "double_geodesic"
    if isinstance(warm_start, SplineResult):
        if warm_start.times.shape != grid.shape or not np.allclose(warm_start.times, grid):
            raise ValueError("warm_start: a SplineResult must be on the same time grid")
        return warm_start.poses, warm_start.twists, warm_start.accelerations
    if isinstance(warm_start, str):
        if warm_start not in ("double_geodesic", "screw"):
            raise ValueError(f"warm_start: expected 'double_geodesic', 'screw', a Curve or a "
                             f"SplineResult, got {warm_start!r}")
        try:
            return _casteljau_nodes(warm_start, poses, twists, times, N)
        except ValueError:
            # De Casteljau is undefined (a control-polygon leg reaches a rotation of pi)
            return _chord_nodes(poses, times, N)
    if all(hasattr(warm_start, a) for a in ("pose", "twist", "acceleration")):
        return _eval_curve(warm_start, grid)
    raise ValueError(f"warm_start: expected 'double_geodesic', 'screw', a Curve or a "
                     f"SplineResult, got {type(warm_start).__name__}")


def _casteljau_nodes(structure, poses, twists, times, N):
    """The De Casteljau spline (one cubic per segment) at the grid nodes, in one evaluation.
    ValueError if a control-polygon leg reaches pi."""
    curve = casteljau.spline(list(poses), list(twists), times, structure)
    return curve.evaluate(np.clip(_grid(times, N), times[0], times[-1]))


def _chord_nodes(poses, times, N):
    """Screw chords between consecutive waypoints, timed like a rest-to-rest cubic:
    ``g_s exp(s(tau) xi_s)``, ``xi_s = log(g_s^-1 g_{s+1})``, ``s = 3 tau^2 - 2 tau^3`` (the exact
    optimum for collinear rest-to-rest data). The fallback warm start where De Casteljau is
    undefined; it ignores the boundary twists (they are NLP parameters anyway)."""
    S = len(times) - 1
    seg = np.minimum(np.arange(S * N + 1) // N, S - 1)
    xi = np.array([se3.log(se3.inv(a) @ b) for a, b in zip(poses[:-1], poses[1:], strict=True)])
    dt = np.diff(times)[seg]
    tau = (_grid(times, N) - times[seg]) / dt
    s, ds, dds = 3 * tau**2 - 2 * tau**3, (6 * tau - 6 * tau**2) / dt, (6 - 12 * tau) / dt**2
    steps = np.array(_exp_map(S * N + 1)((xi[seg] * s[:, None]).T))
    g = np.einsum("nij,njk->nik", poses[seg], steps.reshape(4, -1, 4).transpose(1, 0, 2))
    return g, xi[seg] * ds[:, None], xi[seg] * dds[:, None]


@functools.cache
def _exp_map(n: int) -> ca.Function:
    return se3.exp.function().map(n)



def _grid(times, N):
    segs = [np.linspace(a, b, N + 1)[:-1] for a, b in zip(times[:-1], times[1:], strict=True)]
    return np.concatenate([*segs, times[-1:]])


# ----------------------------------------------------------------------------- solve


@functools.cache
def _log_map(n: int) -> ca.Function:
    d = ca.SX.sym("d", 12)
    return ca.Function("log12", [d], [se3.log(_pose12(d))]).map(n)


_pose_of = ca.Function("chart_pose", *(lambda g, x: ([g, x], [se3.compose(g, se3.exp(x))]))(
    ca.SX.sym("g", 4, 4), ca.SX.sym("xi", 6)))


def _prepare(poses, twists, times, N, metric, warm_start, options):
    """The cached NLP and its data for one solve: (problem, build time, x0, p, reference poses).

    The reference poses (the chart centres) come from the warm start, with the waypoints
    themselves at the knots; p holds the boundary twists, the interval lengths and the relative
    reference poses ``D_k = gref_{k+1}^-1 gref_k``; x0 has zero chart coordinates, the warm
    start's twists and accelerations, and the exact increments ``log(D_k^-1)`` as Omega.
    """
    metric = _as_metric(metric)
    M_bytes = np.ascontiguousarray(metric.M, dtype=float).tobytes()
    n_seg = len(times) - 1
    if options is not None and not isinstance(options, dict):
        raise ValueError(f"options: expected a dict of IPOPT options, got {options!r}")
    key = tuple(sorted((options or {}).items()))
    cached = _problem.cache_info().currsize
    prob = _problem(n_seg, N, M_bytes, key)
    build_time = prob.build_time if _problem.cache_info().currsize > cached else 0.0
    K = n_seg * N
    knots = np.arange(0, K + 1, N)

    gref, Xw, Aw = _warm_start(warm_start, poses, twists, times, N)
    gref = np.array(gref, dtype=float)
    gref[knots] = poses                          # the charts are centred exactly on the data
    Xw, Aw = np.array(Xw, dtype=float), np.array(Aw, dtype=float)
    D = np.einsum("kji,kjl->kil", gref[1:, :3, :3], gref[:-1, :3, :3])  # R_{k+1}^T R_k
    dp = np.einsum("kji,kj->ki", gref[1:, :3, :3], gref[:-1, :3, 3] - gref[1:, :3, 3])
    D12 = np.concatenate([D.transpose(0, 2, 1).reshape(K, 9), dp], axis=1)  # column-major R
    p = np.concatenate([twists[0], twists[-1], np.diff(_grid(times, N)), D12.ravel()])

    free = np.setdiff1d(np.arange(K + 1), knots)
    A_left = Aw[knots[1:-1]]
    omega0 = -np.array(_log_map(K)(D12.T)).T           # exact increments of the reference
    w0 = np.concatenate([np.zeros(6 * len(free)), Xw[1:-1].ravel(), Aw.ravel(), A_left.ravel(),
                         omega0.ravel()])
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(w0))):
        raise ValueError("warm_start: the initial guess is not finite")
    return prob, build_time, w0, p, gref


def _solve(poses, twists, times, N, metric, warm_start, options):
    """The common solver of :func:`solve_spline` and :func:`solve_spline_through`."""
    prob, build_time, w0, p, gref = _prepare(poses, twists, times, N, metric, warm_start,
                                             options)
    K = (len(times) - 1) * N
    grid = _grid(times, N)
    knots = np.arange(0, K + 1, N)
    t0 = time.perf_counter()
    sol = prob.solver(x0=w0, p=p, lbg=0, ubg=0)
    wall = time.perf_counter() - t0
    st = prob.solver.stats()
    xi, X, A_start, A_end = (np.array(v) for v in prob.unpack(sol["x"], p))
    pose_map = _pose_of.map(K + 1)
    g = np.array(pose_map(ca.horzcat(*gref), xi)).reshape(4, K + 1, 4).transpose(1, 0, 2)
    acc = np.concatenate([A_start.T, A_end[:, -1:].T])
    inner = knots[1:-1]
    result = SplineResult(
        times=grid, poses=g, twists=X.T, accelerations=acc, cost=float(sol["f"]),
        stats={"status": st["return_status"], "iterations": int(st["iter_count"]),
               "wall_time": wall, "build_time": build_time, "success": bool(st["success"])},
        knots=knots, jumps=A_start[:, inner].T - A_end[:, inner - 1].T)
    if not st["success"]:
        raise SolveError(f"IPOPT did not converge: {st['return_status']} after "
                         f"{st['iter_count']} iterations", st["return_status"],
                         int(st["iter_count"]), result)
    return result


def solve_spline(g0, X0, gf, Xf, T: float = 1.0, N: int = 64, metric=None,
                 warm_start=None, options: dict | None = None) -> SplineResult:
    """The minimiser of the acceleration cost J of paper Section 3.1 between two poses.

    Minimises ``J = int_0^T <nabla_gammadot gammadot, nabla_gammadot gammadot>_M dt`` over curves
    with ``gamma(0) = g0``, ``gamma(T) = gf`` and body twists X0, Xf at the ends; its extremals
    satisfy Theorem 1 (see :func:`theorem1_residual`). The scheme (module docstring) has order 6
    in h = T/N. The NLP is built once per (N, metric, options) and re-solved with new boundary
    data and T (they are NLP parameters).

    Parameters
    ----------
    g0, gf : (4, 4) array
        The poses at t = 0 and t = T.
    X0, Xf : (6,) array
        The body twists (omega, v) there.
    T : float
        The duration (> 0).
    N : int
        The number of intervals of the grid.
    metric : symse3.metric.Metric or (6, 6) array, optional
        Positive definite; default ``double_geodesic(1, 1)``.
    warm_start : str, Curve or SplineResult, optional
        ``"double_geodesic"`` (default) or ``"screw"`` De Casteljau curve, any Curve, or a
        SplineResult on the same grid.
    options : dict, optional
        Extra nlpsol/IPOPT options, e.g. ``{"ipopt.max_iter": 20}``.

    Returns
    -------
    SplineResult
        The poses, twists and accelerations at the N + 1 grid times, J (``cost``) and IPOPT's
        ``stats``. IPOPT runs to a KKT error of 1e-11; ``stats["status"]`` may also be
        ``"Solved_To_Acceptable_Level"`` (KKT error below 1e-9 but stalled, e.g. data within
        1e-6 of a rotation by pi).

    Raises
    ------
    ValueError
        Bad input (shapes, non-finite numbers, a non-orthonormal rotation, T <= 0).
    SolveError
        IPOPT did not converge.

    Examples
    --------
    >>> import numpy as np
    >>> from symse3 import se3
    >>> res = solve_spline(np.eye(4), np.zeros(6), se3.exp([0, 0, 1.0, 1.0, 0, 0]), np.zeros(6))
    >>> res.poses.shape, res.stats["status"]
    ((65, 4, 4), 'Solve_Succeeded')
    """
    g0 = check_numeric(g0, "pose", "g0")
    gf = check_numeric(gf, "pose", "gf")
    X0 = check_numeric(X0, "vec6", "X0")[:, 0]
    Xf = check_numeric(Xf, "vec6", "Xf")[:, 0]
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"T: expected a positive finite duration, got {T!r}")
    return _solve(np.array([g0, gf]), np.array([X0, Xf]), np.array([0.0, float(T)]),
                  _check_N(N), metric, warm_start, options)


def solve_spline_through(poses, times, X0, Xf, N: int = 32, metric=None,
                         warm_start=None, options: dict | None = None) -> SplineResult:
    """The acceleration-cost spline (Section 3.1) through waypoints: a C^2 spline on SE(3).

    ``poses`` (n, 4, 4) are passed at ``times`` (n,); the body twists are X0 at the first and Xf
    at the last waypoint and free at the interior ones. Each of the n - 1 segments has N
    intervals. The velocity is continuous by construction, the acceleration is allowed to jump
    at the interior knots, and the optimum makes it continuous (``result.jumps`` -> 0 with h):
    unlike the C^1 De Casteljau spline, the result is C^2. The default warm start is the De
    Casteljau double-geodesic spline with knot twists from the neighbouring chords.
    """
    P = np.asarray(poses, dtype=float)
    if P.ndim != 3 or P.shape[1:] != (4, 4) or P.shape[0] < 2:
        raise ValueError(f"poses: expected an array (n, 4, 4) of n >= 2 poses, got {P.shape}")
    P = np.array([check_numeric(g, "pose", f"poses[{i}]") for i, g in enumerate(P)])
    t = _check_times(times)
    if t.size != P.shape[0]:
        raise ValueError(f"times: expected {P.shape[0]} knot times, got {t.size}")
    X0 = check_numeric(X0, "vec6", "X0")[:, 0]
    Xf = check_numeric(Xf, "vec6", "Xf")[:, 0]
    twists = np.concatenate([X0[None], _chord_twists(P, t), Xf[None]]) if len(t) > 2 \
        else np.array([X0, Xf])
    return _solve(P, twists, t, _check_N(N), metric, warm_start, options)


# ----------------------------------------------------------------------------- Theorem 1


@functools.cache
def _residual_function(M_bytes: bytes, sign: int) -> ca.Function:
    metric = _metric.Metric(np.frombuffer(M_bytes).reshape(6, 6))
    V, U, W, Wd = (ca.SX.sym(n, 6) for n in ("V", "U", "W", "Wd"))
    # nabla^3 V = D_t(nabla^2 V), with D_t Y = Ydot + connection(V, Y) in the algebra
    third = metric.covariant_derivative(V, W, Wd)
    curv = metric.curvature(U, V, V) if sign > 0 else metric.curvature(V, U, V)
    return ca.Function("theorem1", [V, U, W, Wd], [third + curv])


def _ddt(Y, h):
    """Fourth-order central differences of the rows of Y (n, 6) on a uniform grid (interior)."""
    return (-Y[4:] + 8 * Y[3:-1] - 8 * Y[1:-3] + Y[:-4]) / (12 * h)


def theorem1_residual(result: SplineResult, metric=None, convention: str = "noakes"):
    """Residual of Theorem 1 along a discrete solution, at its interior grid nodes.

    With ``R(X, Y)Z = nabla_X nabla_Y Z - nabla_Y nabla_X Z - nabla_[X,Y] Z`` (symse3.metric):
    ``convention="noakes"`` evaluates ``nabla^3 V + R(nabla V, V) V`` (Noakes-Heinzinger-Paden),
    ``convention="paper"`` evaluates ``nabla^3 V + R(V, nabla V) V`` as printed in Theorem 1.
    Only the first vanishes on extremals for this sign of R (docs/ocp.md). Derivatives along the
    curve are covariant (``D_t Y = Ydot + connection(V, Y)``), time derivatives of node values by
    fourth-order differences (one segment, uniform grid). Returns an array (n - 8, 6).
    """
    if convention not in ("noakes", "paper"):
        raise ValueError(f"convention: expected 'noakes' or 'paper', got {convention!r}")
    metric = _as_metric(metric)
    if len(result.knots) > 2:
        raise ValueError("theorem1_residual: one segment only (the derivatives jump at knots)")
    h = result.times[1] - result.times[0]
    acc = _metric_map(metric, "covariant_acceleration", len(result.times))
    V = result.twists
    U = np.array(acc(V.T, result.accelerations.T)).T                 # nabla_V V
    cov = _metric_map(metric, "covariant_derivative", len(V) - 4)
    W = np.array(cov(V[2:-2].T, U[2:-2].T, _ddt(U, h).T)).T            # nabla^2 V
    f = _residual_function(np.ascontiguousarray(metric.M).tobytes(),
                           1 if convention == "noakes" else -1).map(len(W) - 4)
    return np.array(f(V[4:-4].T, U[4:-4].T, W[2:-2].T, _ddt(W, h).T)).T


def _metric_map(metric, name: str, n: int) -> ca.Function:
    """A method of the metric with twist arguments, as a casadi.Function mapped n times."""
    method = getattr(metric, name)
    nargs = {"covariant_acceleration": 2, "covariant_derivative": 3}[name]
    args = [ca.SX.sym(f"a{i}", 6) for i in range(nargs)]
    return ca.Function(name, args, [method(*args)]).map(n)
