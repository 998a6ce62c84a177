"""A primal-dual interior-point method for stage problems: each iteration is ONE casadi.Function
(the model's derivative blocks, the residuals, Mehrotra's predictor-corrector step with the
Riccati recursion of :mod:`symse3.ocp.riccati`, the step sizes and the update), its stage
kernels compiled once per problem shape (:mod:`symse3.ocp._kernels`) or, ``specialised``, the
whole of it generated to C for one N.

The problem is a :class:`symse3.ocp._stages.Model` with bounds: every inequality is a row
``lo <= c <= hi`` of the stage constraints (the model's path rows, then chosen components of
x_k), or of the terminal constraints (the model's terminal rows after the first ``n_eq``
equalities, then chosen components of x_N). With slacks ``c - s_l = lo``, ``c + s_u = hi``
and the barrier ``-mu sum log s``, eliminating the slacks and their duals from the Newton system
(the usual primal-dual reduction) leaves an equality-constrained linear-quadratic problem in
(dx, du) with

    H~ = H + J^T Sigma J,       Sigma = z_l / s_l + z_u / s_u,
    g~ = grad l + J^T gamma,    gamma = mu / s_u - mu / s_l + (z_u / s_u) r_u + (z_l / s_l) r_l,

``r_l = c - s_l - lo``, ``r_u = c + s_u - hi`` (H the Hessian of the Lagrangian at the current
multipliers, J the Jacobian of the inequality rows). Each iteration is Mehrotra's
predictor-corrector: one Riccati factorisation (H~ does not depend on mu), the affine step
(mu = 0), the centring target ``sigma mu`` with ``sigma = (mu_aff / mu)^3``, and the corrected
step (``sigma mu - ds_aff dz_aff`` in place of mu) from the same factorisation by the re-solve
of :mod:`symse3.ocp.riccati`. Steps are cut by the fraction-to-boundary rule (tau = 0.995). There is
no line search: the method is for re-solving from a nearby solution (the caller falls back to
IPOPT when it does not converge).

Everything between two convergence tests is one call: Python only tests the residuals the
iteration returns and raises the regularisation when a factorisation fails (starting from the
last one that worked). The iterate stays in CasADi matrices between the calls. Bounds and duals
travel packed, four rows per inequality group: ``(lo, hi, has lo, has hi)`` and
``(s_l, s_u, z_l, z_u)`` (a missing bound has s = 1 and z = 0, so every expression is a masked
product, never a branch).
"""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np

from symse3 import codegen
from symse3.ocp import _cold_start, _kernels, _stages, riccati
from symse3.ocp._interior_bounds import (
    _DUALS,
    _bounds,
    _Group,
    _largest,
    _mean,
    _moved,
    _pack_bounds,
    _pack_duals,
    _probe,
    _recentred,
    _split,
    _step_sizes,
    _unpack_duals,
)
from symse3.ocp._kernels import kernel

_TAU = 0.995
#: Regularisations tried in turn when a factorisation fails (its step is not finite).
_DELTAS = (0.0, *(10.0 ** k for k in range(-8, -1)))


class InteriorPoint:
    """The interior-point iteration for one stage model (module docstring).

    ``model``: the stage model, or ``compiled -> model`` (:func:`symse3.ocp._kernels.build`);
    ``specialised``: generate the whole iteration to C for this N (the model's per-point
    functions SX, so that they are generated with it) instead of compiling its stage kernels
    once for every N; ``n_eq``: the first n_eq terminal rows are equalities (via the Riccati
    recursion), the rest inequalities; ``stage_bounds``, ``terminal_bounds``: indices of x_k
    (x_N) components with bounds; ``free``: 1 for the components of x_0 that may move.
    ``rho``: the augmented term of the terminal equalities (:mod:`symse3.ocp.riccati`).
    """

    def __init__(self, model: _stages.Model, n_eq: int, stage_bounds, terminal_bounds, free,
                 name: str, rho: float = 1e2, specialised: bool = False):
        sketch = model(False) if callable(model) else model
        L = self.layout = sketch.layout
        self.n_eq, self.rho, self.free = n_eq, rho, np.asarray(free, dtype=float)
        self.sb, self.tb = np.asarray(stage_bounds, int), np.asarray(terminal_bounds, int)
        self.m_s = L.ng + len(self.sb)                  # inequality rows per stage
        self.m_t = L.nt - n_eq + len(self.tb)           # terminal inequality rows
        if specialised:     # the whole iteration generated to C, for this N
            iteration = _specialised(_iteration(sketch, n_eq, self.sb, self.tb),
                                     f"{name}_ip_{L.N}")
        else:               # compiled per problem shape; the horizon loop in CasADi's VM
            iteration = _kernels.build(lambda compiled: _iteration(
                model(True) if compiled and callable(model) else sketch, n_eq, self.sb,
                self.tb), f"{name}_ip")
        iteration, residuals, *cold = iteration
        self._iterate, self._iterate_dm = _kernels.numpy_function(iteration), iteration.call
        self._residuals_dm = residuals.call
        # the cold start's (symse3.ocp._cold_start.functions)
        self._direction_dm, self._merit_dm, self._redirection_dm, self._step_dm = (
            f.call for f in cold)

    # -- duals ------------------------------------------------------------------------------

    def _rows(self, X, U, P, pt):
        """The inequality rows at (X, U): stage (m_s, N) and terminal (m_t,)."""
        L = self.layout
        Bs, Bt = np.zeros((4 * self.m_s, L.N)), np.zeros(4 * self.m_t)
        Ds, Dt = _pack_duals(self._empty_duals(), Bs, Bt, self.m_s, self.m_t)
        out = self._call(X, U, P, pt, np.zeros((L.nx, L.N)), np.zeros(self.n_eq), Ds, Dt, Bs,
                         Bt, 0.0, 0.0)
        return out["cs"], out["ct"].ravel()

    def _empty_duals(self) -> dict:
        L = self.layout
        return {"lam": np.zeros((L.nx, L.N)), "nu": np.zeros(self.n_eq),
                **{f"{v}_{k}": np.zeros((self.m_s, L.N) if k == "s" else self.m_t)
                   for v in _DUALS for k in ("s", "t")}}

    def duals(self, X, U, P, pt, bounds, mu: float, floor: float = 1e-2, lam=None, nu=None,
              zs=None, zt=None) -> dict:
        """Duals at (X, U): slacks at the distance to the bounds (at least ``mu / z`` or
        ``floor``, whichever is smaller), bound duals from the signed multipliers ``zs``
        (m_s, N), ``zt`` (m_t,) (positive: the upper bound) and at least mu / s; ``lam``, ``nu``
        (default zero) for the equalities."""
        empty = self._empty_duals()
        cs, ct = self._rows(X, U, P, pt)
        out = {"lam": empty["lam"] if lam is None else np.array(lam, dtype=float),
               "nu": empty["nu"] if nu is None else np.array(nu, dtype=float)}
        for key, c, z in (("s", cs, zs), ("t", ct, zt)):
            lo, hi, ml, mh = bounds[key]
            z = np.zeros_like(c) if z is None else z
            for side, dist, zi, m in (("l", c - lo, -z, ml), ("u", hi - c, z, mh)):
                # a bound with a multiplier keeps it, with s z = mu (s at most the floor)
                slack = np.maximum(dist, np.minimum(mu / np.maximum(zi, 1e-300), floor))
                out[f"s{side}_{key}"] = np.where(m, slack, 1.0)
                out[f"z{side}_{key}"] = np.where(m, np.maximum(zi, mu / slack), 0.0)
        return out

    @staticmethod
    def bounds(lo_s, hi_s, lo_t, hi_t) -> dict:
        """The bounds in the form of :meth:`duals`: (lo, hi, has lo, has hi) per row group."""
        return {"s": _bounds(lo_s, hi_s), "t": _bounds(lo_t, hi_t)}

    # -- the iteration ----------------------------------------------------------------------

    def _call(self, X, U, P, pt, lam, nu, Ds, Dt, Bs, Bt, delta, mu_min) -> dict:
        out = self._iterate(X, U, P, pt, lam, nu, Ds, Dt, Bs, Bt, self.free, self.rho, delta,
                            mu_min)
        return dict(zip(_OUTPUTS, out, strict=True))

    def solve(self, X, U, P, pt, lo_s, hi_s, lo_t, hi_t, duals=None, tol: float = 1e-9,
              max_iter: int = 60, mu0: float = 1e-1, log: list | None = None,
              tol_dual: float = 1e-7, tol_complementarity: float = 1e-11,
              mu_warm: float = 1e-6) -> dict:
        """Iterate from (X (nx, N + 1), U (nu, N)) with the bounds ``lo_s, hi_s`` (m_s, N) and
        ``lo_t, hi_t`` (m_t,) (+-inf: no bound); ``duals``: those of a previous solve for a warm
        start (else the slacks start at the distance to the bounds, at least 1e-2, and the bound
        duals at mu0 / s). ``log``: a list to which the residuals of every iteration are
        appended. Returns X, U, ``duals``, ``converged``, ``iterations``, ``cost``, the final
        ``residuals`` and ``mu``, and ``finite``: False when an iterate, its residuals or its
        cost stopped being finite numbers (then it is never ``converged``: the residuals of a
        NaN iterate can read 0, as ``fmax`` ignores NaN)."""
        X, U = np.array(X, dtype=float, order="F"), np.array(U, dtype=float, order="F")
        bounds = self.bounds(lo_s, hi_s, lo_t, hi_t)
        if duals is None:
            duals = self.duals(X, U, P, pt, bounds, mu0)
        else:
            duals = _recentred({k: np.array(v, dtype=float) for k, v in duals.items()}, bounds,
                               mu_warm)
        Bs, Bt = _pack_bounds(bounds)
        Ds, Dt = _pack_duals(duals, Bs, Bt, self.m_s, self.m_t)
        # the iterate stays in CasADi's matrices between calls: numpy <-> DM conversions cost
        # more than an iteration's arithmetic on the large ones
        point = [ca.DM(a) for a in (X, U, duals["lam"], duals["nu"], Ds, Dt)]
        fixed = [ca.DM(a) for a in (P, pt, Bs, Bt, self.free)] + [ca.DM(self.rho)]
        mu_min = tol_complementarity / 10
        it, converged, res, mu, cost, finite, start = 0, False, {}, np.nan, np.nan, True, 0
        near = False

        def assess(out, record: bool = True):
            primal, dual, comp, mu_now = out["residuals"].full().ravel()
            res = {"primal": primal, "dual": dual, "complementarity": comp}
            cost = float(out["cost"])
            finite = bool(np.isfinite(float(out["point_finite"])) and np.isfinite(cost)
                          and np.isfinite([primal, dual, comp]).all())
            converged = (finite and primal <= tol and dual <= tol_dual
                         and comp <= tol_complementarity)
            if log is not None and (record or converged or not finite):
                log.append(res | {"mu": mu_now})
            return res, cost, finite, converged

        for it in range(max_iter + 1):
            if near:    # the last step was from close by: test this point before stepping
                res, cost, finite, converged = assess(self._residuals_at(point, fixed), False)
                if converged or not finite:
                    break
            out, start = self._regularised(point, fixed, start, mu_min)
            res, cost, finite, converged = assess(out)
            if converged or it == max_iter or not finite or not np.isfinite(float(out["finite"])):
                break
            point, mu = [out[k] for k in _NEXT], float(out["mu"])
            near = max(res["primal"], res["dual"]) <= _NEAR
        X, U, lam, nu, Ds, Dt = (a.full() for a in point)
        return {"X": X, "U": U, "duals": _unpack_duals(lam, nu.ravel(), Ds, Dt.ravel(), self.m_s,
                                                         self.m_t),
                "converged": converged, "iterations": it, "cost": cost, "residuals": res,
                "mu": mu, "finite": finite}

    def solve_cold(self, X, U, P, pt, lo_s, hi_s, lo_t, hi_t, tol: float = 1e-9,
                   max_iter: int = 300, mu0: float = 1e-1, log: list | None = None,
                   tol_dual: float = 1e-7, tol_complementarity: float = 1e-11) -> dict:
        """As :meth:`solve` from a guess far from the optimum, without duals: IPOPT's monotone
        barrier and filter line search on the stage structure (:mod:`symse3.ocp._cold_start`).
        Returns the dict of :meth:`solve` (``converged`` False when the line search finds no
        acceptable step: the caller falls back to IPOPT)."""
        X, U, packed = _cold_start.start(self, X, U, P, pt, lo_s, hi_s, lo_t, hi_t, mu0)
        out = _cold_start.solve(self, X, U, P, pt, packed, tol=tol, tol_dual=tol_dual,
                                tol_complementarity=tol_complementarity, max_iter=max_iter,
                                mu0=mu0, log=log)
        out["duals"] = _unpack_duals(out.pop("lam"), out.pop("nu"), out.pop("Ds"),
                                     np.ravel(out.pop("Dt")), self.m_s, self.m_t)
        return out

    def _regularised(self, point, fixed, start: int, mu_min: float):
        """The iteration at ``point`` with the smallest regularisation of :data:`_DELTAS`, from
        index ``start - 1`` on (the last one that worked, tried smaller first), whose
        factorisation succeeds; (outputs, index)."""
        for i in range(max(start - 1, 0), len(_DELTAS)):
            out = self._call_dm(point, fixed, _DELTAS[i], mu_min)
            if np.isfinite(float(out["finite"])) or not np.isfinite(float(out["point_finite"])):
                return out, i
        return out, len(_DELTAS) - 1

    def _residuals_at(self, point, fixed) -> dict:
        """The residuals, cost and finiteness at ``point`` without the step (a fifth of an
        iteration: no Hessians, no factorisation)."""
        X, U, lam, nu, Ds, Dt = point
        P, pt, Bs, Bt, free, rho = fixed
        out = self._residuals_dm([X, U, P, pt, lam, nu, Ds, Dt, Bs, Bt, free, rho, 0.0, 0.0])
        return dict(zip(("residuals", "cost", "point_finite"), out, strict=True))

    def _call_dm(self, point, fixed, delta, mu_min) -> dict:
        X, U, lam, nu, Ds, Dt = point
        P, pt, Bs, Bt, free, rho = fixed
        out = self._iterate_dm([X, U, P, pt, lam, nu, Ds, Dt, Bs, Bt, free, rho, delta, mu_min])
        return dict(zip(_OUTPUTS, out, strict=True))


def _specialised(functions, name: str) -> tuple:
    """The functions generated to C as a whole and loaded (CasADi's VM without a compiler)."""
    try:
        lib = codegen.build(list(functions), name)
    except codegen.CompilerNotFound:
        warnings.warn(f"no C compiler: {name} runs in CasADi's virtual machine (slower)",
                      RuntimeWarning, stacklevel=3)
        return tuple(functions)
    return tuple(lib[f.name()] for f in functions)


#: After a step from a point with primal and dual residuals below this, the next point is tested
#: by the residuals alone before an iteration (typically the last test of a warm re-solve).
_NEAR = 1e-4

_NEXT = ("X_next", "U_next", "lam_next", "nu_next", "Ds_next", "Dt_next")
_OUTPUTS = ("residuals", "cost", "cs", "ct", "X_next", "U_next", "lam_next", "nu_next",
            "Ds_next", "Dt_next", "mu", "finite", "point_finite")


# ----------------------------------------------------------------------------- functions


def _selection(indices, width: int) -> ca.DM:
    sel = ca.DM.zeros(len(indices), width)
    for i, j in enumerate(indices):
        sel[i, int(j)] = 1.0
    return sel


def _stationarity(nx: int, nxu: int, F_sp, J_sp) -> ca.Function:
    """``g + F^T lam + J^T z`` of one stage."""
    g, F, lam = ca.SX.sym("g", nxu), ca.SX.sym("F", F_sp), ca.SX.sym("lam", nx)
    J, z = ca.SX.sym("J", J_sp), ca.SX.sym("z", J_sp.size1())
    return ca.Function("ip_stationarity", [g, F, lam, J, z], [ca.densify(g + F.T @ lam + J.T @ z)])


def _iteration(model: _stages.Model, n_eq: int, sb, tb) -> tuple[ca.Function, ca.Function]:
    """One interior-point iteration (module docstring) as a casadi.Function, and the function
    of its residuals, cost and ``point_finite`` only::

        (X, U, P, pt, lam, nu, Ds, Dt, Bs, Bt, free, rho, delta, mu_min) -> (residuals, cost,
         cs, ct, X, U, lam, nu, Ds, Dt, mu, finite)

    ``residuals`` (primal, dual, complementarity, mean complementarity), ``cost``, and the rows
    ``cs``, ``ct`` at the given point; the point after the step, the centring target ``mu`` of
    the step, ``finite`` (a finite number unless the factorisation failed: raise delta) and
    ``point_finite`` (finite unless the given point is not finite numbers), see ``_probe``."""
    L = model.layout
    N, nx, nxu = L.N, L.nx, L.nxu
    m_s, m_t = L.ng + len(sb), L.nt - n_eq + len(tb)
    sym = ca.MX.sym
    X, U, P, pt = sym("X", nx, N + 1), sym("U", L.nu, N), sym("P", L.nps, N), sym("pt", L.npt)
    lam, nu = sym("lam", nx, N), sym("nu", n_eq)
    Ds, Dt, Bs, Bt = sym("Ds", 4 * m_s, N), sym("Dt", 4 * m_t), sym("Bs", 4 * m_s, N), \
        sym("Bt", 4 * m_t)
    free, rho, delta, mu_min = sym("free", nx), sym("rho"), sym("delta"), sym("mu_min")
    zs = _split(Ds, m_s)[3] - _split(Ds, m_s)[2]
    zt = _split(Dt, m_t)[3] - _split(Dt, m_t)[2]
    # the model's blocks at (X, U) with the multipliers of the gaps, path and terminal rows
    d = ca.densify
    S, T = model.stage(X[:, :N], U, P), model.terminal(X[:, N], pt)
    H = d(model.stage_hessian(X[:, :N], U, P, lam, zs[:L.ng, :], 1.0))
    HN = d(model.terminal_hessian(X[:, N], pt, ca.vertcat(nu, zt[:L.nt - n_eq]), 1.0))
    cN, cN_x = d(T["c"]), d(T["c_x"])
    # the inequality rows and their Jacobians
    cs = ca.vertcat(d(S["c"]), X[list(sb), :N] if len(sb) else ca.MX(0, N))
    Js = kernel(_with_selection(L.ng, nxu, sb)).map(N)(d(S["c_xu"]))
    ct = ca.vertcat(cN[n_eq:], X[list(tb), N] if len(tb) else ca.MX(0, 1))
    Jt = ca.vertcat(cN_x[n_eq:, :], _selection(tb, nx))
    groups = [_Group(cs, Ds, Bs, m_s), _Group(ct, Dt, Bt, m_t)]
    sp = (_stages.blocks(S["f_xu"], nxu, N)[1], _row_sparsity(S, L, sb))
    # the Newton system: gradient, dynamics [A B], gaps; terminal gradient, equalities
    base = [d(S["l_xu"]), d(S["f_xu"]), d(S["f"]) - X[:, 1:], d(T["l_x"]), cN_x[:n_eq, :],
            cN[:n_eq]]
    residuals = _residuals(L, groups, base, Js, Jt, lam, nu, zs, zt, free, sp)
    first, again = _step_functions(L, n_eq, m_s, m_t, *sp)
    step, target, finite = _mehrotra(groups, base, H, HN, Js, Jt, free, rho, delta, mu_min,
                                     residuals[3], first, again)
    ap, dx, du, lam_n, nu_n, new = step
    cost = ca.sum2(d(S["l"])) + d(T["l"])
    point_finite = _probe([X, U, lam, nu, Ds, Dt])
    names_in = ["X", "U", "P", "pt", "lam", "nu", "Ds", "Dt", "Bs", "Bt", "free", "rho", "delta",
                "mu_min"]
    inputs = [X, U, P, pt, lam, nu, Ds, Dt, Bs, Bt, free, rho, delta, mu_min]
    cold = _cold_start.functions(
        {"layout": L, "model": model, "groups": groups, "base": base, "H": H, "HN": HN,
         "Js": Js, "Jt": Jt, "free": free, "rho": rho, "delta": delta, "mu": mu_min,
         "residuals": residuals, "cost": cost, "inputs": inputs, "names": names_in, "sb": sb,
         "tb": tb, "n_eq": n_eq, "m_s": m_s, "m_t": m_t, "Ds": Ds, "Dt": Dt, "Bs": Bs,
         "Bt": Bt}, first, again)
    return (ca.Function(
        f"ip_iteration_{nx}_{L.nu}_{N}", inputs,
        [residuals, cost, cs, ct, X + ap * dx, U + ap * du, lam + ap * (lam_n - lam),
         nu + ap * (nu_n - nu), d(new[0]), d(new[1]), target, finite, point_finite],
        names_in, list(_OUTPUTS)),
        # the same graph for its first outputs only: what they do not need is not evaluated
        ca.Function(f"ip_residuals_{nx}_{L.nu}_{N}", inputs, [residuals, cost, point_finite],
                    names_in, ["residuals", "cost", "point_finite"]), *cold)


def _residuals(L, groups, base, Js, Jt, lam, nu, zs, zt, free, sp) -> ca.MX:
    """(primal, dual, complementarity, mean complementarity) at the current point: the gaps,
    the terminal equalities and the slack equations; the stationarity of the Lagrangian in every
    (x_k, u_k) and in x_N; the largest and the mean s z of the bounded pairs."""
    N, nx = L.N, L.nx
    l_xu, f_xu, gaps, lN_x, C, eq = base
    stationarity = kernel(_stationarity(nx, L.nxu, *sp)).map(N)
    stat = stationarity(l_xu, ca.project(f_xu, stationarity.sparsity_in(1)), lam,
                        ca.project(Js, stationarity.sparsity_in(3)), zs)
    stat_x = stat[:nx, :] - ca.horzcat(ca.MX.zeros(nx, 1), lam[:, :N - 1])
    stat_x = ca.horzcat(free * stat_x[:, 0], stat_x[:, 1:])
    statN = lN_x - lam[:, N - 1] + C.T @ nu + Jt.T @ zt
    primal = _largest([ca.fabs(gaps), ca.fabs(eq)] + [ca.fabs(r) for g in groups
                                                        for r in (g.rl, g.ru)])
    dual = _largest([ca.fabs(stat_x), ca.fabs(stat[nx:, :]), ca.fabs(statN)])
    comp = _largest([ca.fabs(c) for g in groups for c in g.complementarity()])
    return ca.vertcat(primal, dual, comp, _mean(groups))


def _mehrotra(groups, base, H, HN, Js, Jt, free, rho, delta, mu_min, mu, first, again):
    """Mehrotra's predictor (one factorisation, mu = 0) and corrector (a re-solve with the
    target ``sigma mu - ds_aff dz_aff``), cut by the fraction-to-boundary rule: ((alpha_primal,
    dx, du, lam, nu, the new (s, z) of each group), the target, ``finite``)."""
    zero = ca.MX(0)
    aff = first(H, *base[:3], HN, *base[3:], Js, groups[0].sigma(), groups[0].gamma(zero, zero),
                Jt, groups[1].sigma(), groups[1].gamma(zero, zero), free, rho, delta)
    affine = [g.steps(dc, zero, zero) for g, dc in zip(groups, aff[4:6], strict=True)]
    ap, ad = _step_sizes(groups, affine, 1.0)
    mu_aff = _mean(groups, _moved(groups, affine, ap, ad))
    centring = ca.fmin(1, (mu_aff / ca.fmax(mu, 1e-300)) ** 3)
    target = ca.fmax(mu_min, ca.if_else(mu > 0, mu * centring, mu_min))
    mus = [(target - a[0] * a[2], target - a[1] * a[3]) for a in affine]
    corr = again(*base, Js, groups[0].gamma(*mus[0]), Jt, groups[1].gamma(*mus[1]), free, rho,
                 *aff[6:])
    steps = [g.steps(dc, *m) for g, dc, m in zip(groups, corr[4:6], mus, strict=True)]
    ap, ad = _step_sizes(groups, steps, _TAU)
    new = [ca.vertcat(*v) for v in _moved(groups, steps, ap, ad)]
    dx, du, lam_n, nu_n = corr[:4]
    finite = _probe([dx, du, lam_n, nu_n, *aff[:4], ap, ad])
    return (ap, dx, du, lam_n, nu_n, new), target, finite


def _with_selection(ng: int, nxu: int, sb) -> ca.Function:
    """A stage's inequality Jacobian: its path rows', then the selected components of x_k (a
    map of it keeps each stage's rows together, where a vertcat of all stages transposes)."""
    J = ca.SX.sym("J", ng, nxu)
    return ca.Function("ip_stage_rows", [J], [ca.densify(ca.vertcat(J, _selection(sb, nxu)))])


def _row_sparsity(S, L: _stages.Layout, sb) -> ca.Sparsity:
    """The block pattern of the stage inequality rows (the zeros are skipped in the generated
    code)."""
    sel = _selection(sb, L.nxu)
    rows = [ca.DM(_stages.blocks(S["c_xu"], L.nxu, L.N)[1], 1)] if L.ng else []
    m_s = L.ng + len(sb)
    return ca.sparsify(ca.vertcat(*rows, sel)).sparsity() if m_s else ca.Sparsity(0, L.nxu)


def _barrier(nxu: int, m: int, J_sp=None) -> ca.Function:
    """``H + J^T diag(Sigma) J + delta I`` (its upper triangle computed) and
    ``g + J^T gamma`` of one stage, J with the sparsity J_sp."""
    J = ca.SX.sym("J", ca.Sparsity.dense(m, nxu) if J_sp is None else J_sp)
    H, g = ca.SX.sym("H", nxu, nxu), ca.SX.sym("g", nxu)
    Sig, gam, delta = ca.SX.sym("Sig", m), ca.SX.sym("gam", m), ca.SX.sym("delta")
    Ht = riccati.symmetric(H + J.T @ (ca.diag(Sig) @ J)) + delta * ca.SX.eye(nxu)
    return ca.Function(f"ip_barrier_{nxu}_{m}", [H, g, J, Sig, gam, delta],
                       [ca.densify(Ht), ca.densify(g + J.T @ gam)])


def _gradient(nxu: int, J_sp) -> ca.Function:
    """``g + J^T gamma`` of one stage."""
    J, g, gam = ca.SX.sym("J", J_sp), ca.SX.sym("g", nxu), ca.SX.sym("gam", J_sp.size1())
    return ca.Function(f"ip_gradient_{nxu}", [g, J, gam], [ca.densify(g + J.T @ gam)])


def _apply(J_sp) -> ca.Function:
    J, v = ca.SX.sym("J", J_sp), ca.SX.sym("v", J_sp.size2())
    return ca.Function("ip_apply", [J, v], [ca.densify(J @ v)])


def _step_functions(L: _stages.Layout, n_eq: int, m_s: int, m_t: int, F_sp, J_sp):
    """The barrier Newton step with its factorisation, and the step for another right-hand
    side (another mu) with that factorisation (module docstring)."""
    nxu, N = L.nxu, L.N
    sym = ca.MX.sym
    H, g, F, d = sym("H", nxu, nxu * N), sym("g", nxu, N), sym("F", L.nx, nxu * N), \
        sym("d", L.nx, N)
    HN, gN, C, c = sym("HN", L.nx, L.nx), sym("gN", L.nx), sym("C", n_eq, L.nx), sym("c", n_eq)
    Js, Sig_s, gam_s = sym("Js", m_s, nxu * N), sym("Sig_s", m_s, N), sym("gam_s", m_s, N)
    Jt, Sig_t, gam_t = sym("Jt", m_t, L.nx), sym("Sig_t", m_t), sym("gam_t", m_t)
    free, rho, delta = sym("free", L.nx), sym("rho"), sym("delta")
    barrier = kernel(_barrier(nxu, m_s, J_sp))
    Jsp = ca.project(Js, barrier.map(N).sparsity_in(2))
    Ht, gt = barrier.map(N)(H, g, Jsp, Sig_s, gam_s, delta)
    HNt, gNt = _barrier(L.nx, m_t)(HN, gN, Jt, Sig_t, gam_t, delta)
    factor = riccati.factor_function(L.nx, L.nu, n_eq, N, F_sp)
    Fsp = ca.project(F, factor.sparsity_in(2))
    out = factor(Ht, gt, Fsp, d, HNt, gNt, C, c, free, rho)
    apply = kernel(_apply(J_sp)).map(N)

    def changes(dx, du):
        return apply(Jsp, ca.vertcat(dx[:, :N], du)), Jt @ dx[:, N]

    names = ["H", "g", "F", "d", "HN", "gN", "C", "c", "Js", "Sig_s", "gam_s", "Jt", "Sig_t",
             "gam_t", "free", "rho", "delta"]
    ins = [H, g, F, d, HN, gN, C, c, Js, Sig_s, gam_s, Jt, Sig_t, gam_t, free, rho, delta]
    steps = ["dx", "du", "lam_next", "nu_next", "dcs", "dct"]
    first = ca.Function(f"ip_factor_{L.nx}_{L.nu}_{N}", ins,
                        [*out[:4], *changes(out[0], out[1]), *out[4:]],
                        names, [*steps, *riccati.FACTORS])
    factors = [sym(n, factor.sparsity_out(4 + i)) for i, n in enumerate(riccati.FACTORS)]
    gs = kernel(_gradient(nxu, J_sp)).map(N)(g, Jsp, gam_s)
    gNs = gN + Jt.T @ gam_t
    resolve = riccati.resolve_function(L.nx, L.nu, n_eq, N, F_sp)
    dx, du, lam, nu = resolve(gs, Fsp, d, gNs, C, c, free, rho, *factors)
    again = ca.Function(f"ip_resolve_{L.nx}_{L.nu}_{N}",
                        [g, F, d, gN, C, c, Js, gam_s, Jt, gam_t, free, rho, *factors],
                        [dx, du, lam, nu, *changes(dx, du)],
                        ["g", "F", "d", "gN", "C", "c", "Js", "gam_s", "Jt", "gam_t", "free",
                         "rho", *riccati.FACTORS], steps)
    return first, again
