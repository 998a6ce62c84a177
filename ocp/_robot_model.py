"""The derivative blocks of the robot motion problem (:mod:`symse3.ocp.robot`) in stage form
(:mod:`symse3.ocp._stages`).

Stage k has the state ``x = (q, dq, ddq)`` (3n) and the control ``u = j`` (the jerk, n); the
dynamics are exact and linear (:func:`symse3.ocp.trajectory.polynomial` at s = h). Everything
nonlinear is evaluated at points of an interval: the cost integrand at the Gauss-Legendre
nodes, the torque at the check points. The joint state at local time s is linear in (x, u),
``y = P(s) (x, u)``, so the derivatives with respect to (x, u) follow from those with respect
to y: ``grad = P^T grad_y``, ``H = P^T H_y P``. Each point quantity is one small SX function of
(x, u, s): the cost integrand (value and gradient; Hessian) and the inverse dynamics (value and
Jacobian; the Hessian of ``lam^T tau``). They do not depend on N or on the boundary data, are
generated to C once per robot (symse3.codegen, cached on disk) and mapped over all points of all
stages: exact second derivatives at the cost of the generated code.
"""

from __future__ import annotations

import functools
import threading
import warnings

import casadi as ca
import numpy as np

from symse3 import _numeric, codegen, se3
from symse3 import metric as _metric
from symse3.ocp import _stages
from symse3.ocp._kernels import kernel
from symse3.ocp.spline import _pose12
from symse3.ocp.trajectory import polynomial

#: Torque check points per interval, as fractions of h (the next node closes the interval).
CHECKS = (0.0, 0.5)
#: Gauss-Legendre points of the cost quadrature per interval (exact to degree 5).
QUADRATURE = 3


def _point_state(n: int):
    """Symbols x (3n), u (n), s and the joint state y = (q, dq, ddq)(s) with P = dy/d(x, u)."""
    x, u, s = ca.SX.sym("x", 3 * n), ca.SX.sym("u", n), ca.SX.sym("s")
    y = ca.vertcat(*polynomial(x, u, s, n))
    return x, u, s, y, ca.jacobian(y, ca.vertcat(x, u))


def _cost_functions(robot):
    """``cost_point(x, u, s, w, eps, M, Minv) -> (c, grad)`` and ``cost_point_hessian -> H`` of
    ``c = w (U^T M U + eps |ddq|^2)`` at local time s; M the 6x6 metric and Minv its inverse
    (column-major), inputs: one function for every metric."""
    n = robot.nq
    x, u, s, y, P = _point_state(n)
    w, eps, Mv, Minv_v = ca.SX.sym("w"), ca.SX.sym("eps"), ca.SX.sym("M", 36), ca.SX.sym("Mi", 36)
    M, Minv = ca.reshape(Mv, 6, 6), ca.reshape(Minv_v, 6, 6)
    ddq = y[2 * n:]
    Y = ca.SX.sym("y", 3 * n)
    Jq = robot.function("jacobian")(Y[:n])
    X = Jq @ Y[n:2 * n]
    Xdot = Jq @ Y[2 * n:] + robot.function("jacobian_dot_times_qdot")(Y[:n], Y[n:2 * n])
    # U = Xdot + nabla_X X (Prop. 1): nabla_X X = -M^-1 coad(X) M X, as ad(X) X = 0
    U_of = ca.Function("U", [Y, Mv, Minv_v], [Xdot - Minv @ (se3.coad(X) @ (M @ X))])
    mu = ca.SX.sym("mu", 6)
    JU_of = ca.Function("JU", [Y, Mv, Minv_v], [ca.jacobian(U_of(Y, Mv, Minv_v), Y)])
    HU_of = ca.Function("HU", [Y, Mv, Minv_v, mu],
                        [ca.hessian(ca.dot(mu, U_of(Y, Mv, Minv_v)), Y)[0]])
    U, JU = U_of(y, Mv, Minv_v), JU_of(y, Mv, Minv_v)
    MU = M @ U
    sel = ca.DM.zeros(3 * n, 3 * n)
    sel[2 * n:, 2 * n:] = ca.DM.eye(n)
    c = w * (U.T @ MU + eps * ca.sumsqr(ddq))
    grad_y = w * (2 * JU.T @ MU + 2 * eps * (sel @ y))
    H_y = w * (2 * JU.T @ M @ JU + HU_of(y, Mv, Minv_v, 2 * MU) + 2 * eps * sel)
    name = f"{robot.name}_ocp_cost_point"
    args, names = [x, u, s, w, eps, Mv, Minv_v], ["x", "u", "s", "w", "eps", "M", "Minv"]
    return (ca.Function(name, args, [c, ca.densify(P.T @ grad_y)], names, ["c", "grad"]),
            ca.Function(f"{name}_hessian", args, [ca.densify(P.T @ H_y @ P)], names, ["H"]))


def _torque_functions(robot):
    """``torque_point(x, u, s) -> (tau, tau_xu)``, ``torque_point_hessian(x, u, s, lam)``,
    ``torque_point_along(x, u, s) -> (tau, d tau/ds, d^2 tau/ds^2)`` and
    ``torque_point_value(x, u, s) -> tau``: the inverse dynamics (eq. 22) at local time s, its
    derivatives, and the Hessian of ``lam^T tau``."""
    n = robot.nq
    x, u, s, y, P = _point_state(n)
    Y, lam = ca.SX.sym("y", 3 * n), ca.SX.sym("lam", n)
    tau_of = ca.Function("tau", [Y], [robot.function("inverse_dynamics")(Y[:n], Y[n:2 * n],
                                                                         Y[2 * n:])])
    H_of = ca.Function("H", [Y, lam], [ca.hessian(ca.dot(lam, tau_of(Y)), Y)[0]])
    name = f"{robot.name}_ocp_torque_point"
    J_of = ca.Function("J", [Y], [ca.jacobian(tau_of(Y), Y)])
    tau = tau_of(y)
    d1 = ca.jacobian(tau, s)
    return (ca.Function(name, [x, u, s], [tau, ca.densify(J_of(y) @ P)], ["x", "u", "s"],
                        ["tau", "tau_xu"]),
            ca.Function(f"{name}_hessian", [x, u, s, lam], [ca.densify(P.T @ H_of(y, lam) @ P)],
                        ["x", "u", "s", "lam"], ["H"]),
            ca.Function(f"{name}_along", [x, u, s], [tau, d1, ca.jacobian(d1, s)],
                        ["x", "u", "s"], ["tau", "dtau", "ddtau"]),
            ca.Function(f"{name}_value", [x, u, s], [tau], ["x", "u", "s"], ["tau"]))


def point_functions(robot, compiled: bool = True) -> dict[str, ca.Function]:
    """The per-point functions of the robot (module docstring), generated to C and loaded
    (``compiled``; CasADi's virtual machine, same results, when there is no C compiler), or as
    SX functions (to be generated with a larger function that calls them). Built once per
    robot, whichever thread asks first (a RobotPlanner's IPOPT call and its interior point)."""
    if not compiled:
        return _symbolic_points(robot)
    with _COMPILING:
        return _compiled_points(robot)


_COMPILING = threading.Lock()


@functools.cache
def _symbolic_points(robot) -> dict[str, ca.Function]:
    cost, cost_h = _cost_functions(robot)
    torque, torque_h, along, value = _torque_functions(robot)
    return {"cost": cost, "cost_hessian": cost_h, "torque": torque,
            "torque_hessian": torque_h, "torque_along": along, "torque_value": value}


@functools.cache
def _compiled_points(robot) -> dict:
    functions = _symbolic_points(robot)
    along, value = functions["torque_along"], functions["torque_value"]
    try:
        # quick: a new robot's first solution does not wait for gcc's optimiser (-O1: 17 s)
        lib = codegen.build(list(functions.values()), f"{robot.name}_ocp_points", batch=True,
                            quick=True)
    except codegen.CompilerNotFound:
        warnings.warn("no C compiler: the robot motion problem runs in CasADi's virtual "
                      "machine (slower)", RuntimeWarning, stacklevel=3)
        return {**functions, "torque_along_batch": _numeric._VirtualMachine(along),
                "torque_value_batch": _numeric._VirtualMachine(value)}
    # the torque between grid points, sampled after every solve (values) and polished near the
    # limits (derivatives along the interval): one C loop over the samples each
    return {**{key: lib[f.name()] for key, f in functions.items()},
            "torque_along_batch": codegen.BatchFunction(lib.library, along),
            "torque_value_batch": codegen.BatchFunction(lib.library, value)}


def _bernstein(x, u, h, n):
    """Interior Bernstein coefficients of q (cubic: b1, b2) and dq (quadratic: d1) on an
    interval; with the node values they bound q and dq on the whole interval."""
    q, dq, ddq = x[:n], x[n:2 * n], x[2 * n:]
    return (q + h * dq / 3, q + 2 * h * dq / 3 + h**2 * ddq / 6, dq + h * ddq / 2)


@functools.cache
def _linear_functions(n: int, limits: bool) -> ca.Function:
    """``(x, u, h) -> (f, f_xu, b, b_xu)``: the dynamics and the Bernstein bounds (linear)."""
    x, u, h = ca.SX.sym("x", 3 * n), ca.SX.sym("u", n), ca.SX.sym("h")
    xu = ca.vertcat(x, u)
    f = ca.vertcat(*polynomial(x, u, h, n))
    b = ca.vertcat(*_bernstein(x, u, h, n)) if limits else ca.SX(0, 1)
    return ca.Function("robot_linear", [x, u, h], [f, ca.jacobian(f, xu), b, ca.jacobian(b, xu)])


@functools.cache
def _terminal_function(robot, limits: bool) -> ca.Function:
    """``(x_N, (gf, Xf)) -> (c, 0)``: ``log(gf^-1 fk(q))``, ``J(q) dq - Xf`` (and the torque at
    the last node with the limits)."""
    n = robot.nq
    xN, pt = ca.SX.sym("xN", 3 * n), ca.SX.sym("pt", 18)
    q, dq, ddq = xN[:n], xN[n:2 * n], xN[2 * n:]
    g, gf = robot.function("fk")(q), _pose12(pt[:12])
    R = gf[:3, :3].T
    error = se3.log(ca.vertcat(ca.horzcat(R @ g[:3, :3], R @ (g[:3, 3] - gf[:3, 3])),
                               ca.DM([[0, 0, 0, 1]])))
    c = [error, robot.function("jacobian")(q) @ dq - pt[12:]]
    if limits:
        c.append(robot.function("inverse_dynamics")(q, dq, ddq))
    return ca.Function("robot_terminal", [xN, pt], [ca.vertcat(*c), ca.SX(0)])


def layout(robot, N: int, limits: bool) -> _stages.Layout:
    n = robot.nq
    return _stages.Layout(N=N, nx=3 * n, nu=n, ng=(3 + len(CHECKS)) * n if limits else 0,
                          nt=12 + (n if limits else 0), nps=2, npt=18)


class RobotModel(_stages.Model):
    """The stage blocks of the robot motion problem; stage parameters (h, eps), terminal
    parameters (gf column-major R then p, Xf). ``compiled``: call the per-point functions as
    loaded generated C (for CasADi's virtual machine), else as SX functions (for a function
    generated to C as a whole); ``points``: those functions (default
    :func:`point_functions`)."""

    def __init__(self, robot, N: int, metric: _metric.Metric, limits: bool,
                 compiled: bool = True, points: dict | None = None):
        self.robot, self.limits, self.compiled = robot, limits, compiled
        self.layout = layout(robot, N, limits)
        self.M = np.asarray(metric.M, dtype=float).ravel(order="F")
        self.Minv = np.linalg.inv(metric.M).ravel(order="F")
        self.points = point_functions(robot, compiled) if points is None else points
        L = self.layout
        self._terminal, self._terminal_h = _stages.terminal_blocks(
            _terminal_function(robot, limits), L.nx, L.npt, L.nt)

    def _quadrature(self, h):
        c, w = _stages.gauss_legendre(QUADRATURE)
        return [(cj * h, wj * h) for cj, wj in zip(c, w, strict=True)]

    @functools.cached_property
    def _stage_functions(self) -> tuple[ca.Function, ca.Function]:
        """One stage's first-order blocks ``(x, u, p) -> (l, l_xu, f, f_xu, c, c_xu)`` and its
        Hessian ``(x, u, p, lam_f, lam_c, sigma) -> H``, mapped over the stages, for the model
        generated to C as a whole (``compiled=False``): every block of a stage is assembled
        next to its points, so the generated code never rearranges the blocks of all stages (a
        vertcat of (., nxu N) matrices is a transpose in CasADi: a third of an interior-point
        iteration). In the virtual machine (``compiled``: IPOPT's NLP) calls stage by stage cost
        more than those rearrangements, so :meth:`stage` assembles all stages at once there."""
        n, L = self.robot.nq, self.layout
        x, u, p = ca.MX.sym("x", L.nx), ca.MX.sym("u", L.nu), ca.MX.sym("p", L.nps)
        h, eps = p[0], p[1]
        f, f_xu, b, b_xu = _linear_functions(n, self.limits)(x, u, h)
        l, l_xu = 0, 0
        for s, w in self._quadrature(h):
            c, g = self.points["cost"](x, u, s, w, eps, self.M, self.Minv)
            l, l_xu = l + c, l_xu + g
        c, c_xu = ca.MX(0, 1), ca.MX(0, L.nxu)
        if self.limits:
            taus = [self.points["torque"](x, u, s * h) for s in CHECKS]
            c = ca.vertcat(b, *[t[0] for t in taus])
            c_xu = ca.vertcat(b_xu, *[t[1] for t in taus])
        first = ca.Function("robot_stage", [x, u, p], [l, l_xu, f, f_xu, c, c_xu],
                            ["x", "u", "p"], list(_stages.STAGE_BLOCKS))
        lam_f, lam_c, sigma = ca.MX.sym("lam_f", L.nx), ca.MX.sym("lam_c", L.ng), \
            ca.MX.sym("sigma")
        H = 0
        for s, w in self._quadrature(h):
            H += self.points["cost_hessian"](x, u, s, w * sigma, eps, self.M, self.Minv)
        if self.limits:
            for i, s in enumerate(CHECKS):
                H += self.points["torque_hessian"](x, u, s * h,
                                                   lam_c[3 * n + i * n:3 * n + (i + 1) * n])
        hessian = ca.Function("robot_stage_hessian", [x, u, p, lam_f, lam_c, sigma], [H])
        return first.map(L.N), hessian.map(L.N)

    def stage(self, x, u, p) -> dict:
        if not self.compiled:
            return dict(zip(_stages.STAGE_BLOCKS, self._stage_functions[0](x, u, p),
                            strict=True))
        N, n = self.layout.N, self.robot.nq
        h, eps = p[0, :], p[1, :]
        f, f_xu, b, b_xu = kernel(_linear_functions(n, self.limits)).map(N)(x, u, h)
        cost = self.points["cost"].map(N)
        l, l_xu = 0, 0
        for s, w in self._quadrature(h):
            c, g = cost(x, u, s, w, eps, self.M, self.Minv)
            l, l_xu = l + c, l_xu + g
        out = {"l": l, "l_xu": l_xu, "f": f, "f_xu": f_xu, "c": ca.MX(0, N),
               "c_xu": ca.MX(0, N * self.layout.nxu)}
        if self.limits:
            torque = self.points["torque"].map(N)
            taus = [torque(x, u, s * h) for s in CHECKS]
            out["c"] = ca.vertcat(b, *[t[0] for t in taus])
            out["c_xu"] = ca.vertcat(b_xu, *[t[1] for t in taus])
        return out

    def stage_values(self, x, u, p) -> dict:
        if not self.compiled:
            return super().stage_values(x, u, p)
        N, n = self.layout.N, self.robot.nq
        h, eps = p[0, :], p[1, :]
        f, _, b, _ = kernel(_linear_functions(n, self.limits)).map(N)(x, u, h)
        cost = self.points["cost"].map(N)
        l = sum(cost(x, u, s, w, eps, self.M, self.Minv)[0] for s, w in self._quadrature(h))
        c = ca.MX(0, N)
        if self.limits:
            value = self.points["torque_value"].map(N)
            c = ca.vertcat(b, *[value(x, u, s * h) for s in CHECKS])
        return {"l": l, "f": f, "c": c}

    def stage_hessian(self, x, u, p, lam_f, lam_c, sigma):
        if not self.compiled:
            return self._stage_functions[1](x, u, p, lam_f, lam_c, sigma)
        N, n = self.layout.N, self.robot.nq
        h, eps = p[0, :], p[1, :]
        cost_h = self.points["cost_hessian"].map(N)
        H = 0
        for s, w in self._quadrature(h):
            H += cost_h(x, u, s, w * sigma, eps, self.M, self.Minv)
        if self.limits:
            torque_h = self.points["torque_hessian"].map(N)
            for i, s in enumerate(CHECKS):
                H += torque_h(x, u, s * h, lam_c[3 * n + i * n:3 * n + (i + 1) * n, :])
        return H

    def terminal(self, x, p) -> dict:
        return dict(zip(_stages.TERMINAL_BLOCKS, self._terminal(x, p), strict=True))

    def terminal_hessian(self, x, p, lam, sigma):
        return self._terminal_h(x, p, lam, sigma)
