"""The interior point of :mod:`symse3.ocp.interior` from a cold start: IPOPT's algorithm (Wachter
and Biegler 2006) on the stage structure, a monotone barrier globalised by a filter line search.

Mehrotra's predictor-corrector of the warm re-solves has no globalisation. From a guess far from
the optimum each iteration here is instead

* the Newton step of the barrier problem for a fixed mu (one Riccati factorisation, with
  ``gamma`` at mu; the Hessian regularised by delta until it succeeds, the inertia correction,
  delta raised as IPOPT first raises it), cut by the fraction-to-boundary rule
  ``tau = max(0.99, 1 - mu)``, the bound duals by their own step size;
* a backtracking line search with IPOPT's filter on ``theta`` (the l1 norm of the gaps, the
  terminal equalities and the slack equations) and the barrier objective
  ``phi = l - mu sum log s``: Armijo's condition on phi when theta is small and the step a
  descent direction of phi, else a sufficient decrease of theta or of phi (the filter then
  remembers the point);
* mu falls (``mu <- max(mu_min, min(0.2 mu, mu^1.5))``, as many times as the test allows)
  once the barrier problem's error is below ``kappa mu`` (the step for the new mu a re-solve
  with the same factorisation: Sigma does not depend on mu), and the filter starts again; bound
  duals stay within ``[mu / (k s), k mu / s]`` (k = 1e10). IPOPT's kappa is 10; here it is
  100, which solves each barrier problem more loosely (measured, N = 40, from the IK start: on
  the report's 50 tasks, seed 2003, kappa = 10, 100, 1000 converged on 35, 35, 32 in 61, 54,
  67 s including the failures, IPOPT on 41; on the 50 tasks of seed 0 on 39, 42, 41 of
  IPOPT's 45; the paper's task took 43, 28, 18 iterations: 1000 decreases mu while the
  iterate is still infeasible, and then stalls near the bounds; measured before the retries,
  the regularisation schedule and the re-solve for a new mu).

As IPOPT: bounded state components start pushed inside their bounds, the bound duals at 1, the
slacks at the distance to the bounds (at least 1e-2), mu at 0.1. Where the filter accepts no
step size, the direction is taken again with more regularisation (twice); then, where IPOPT
would start its restoration phase, the call ends unconverged and the caller falls back to
IPOPT. The terminal equalities' augmented term (:mod:`symse3.ocp.riccati`) is
``rho = 1e6`` here: with 1e2 the Riccati recursion fails more often along the constrained
directions far from the optimum, where the Hessian is indefinite (on the first 20 tasks of
seed 0, 15 converged with 1e2, 17 with 1e4 or 1e6).

Each iteration is casadi.Functions on the stage kernels: the direction (with the errors, the
merit terms at the current point and the factorisation), the merit at each trial point, the
step; Python keeps the scalars of the line search.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3.ocp import riccati
from symse3.ocp._interior_bounds import (
    _Group,
    _pack_bounds,
    _pack_duals,
    _probe,
    _step_sizes,
    _total,
)

#: Armijo's constant, the barrier error factor of a mu update (IPOPT's is 10: module docstring),
#: the safeguard of the bound duals, IPOPT's bound push, the augmented weight of the terminal
#: equalities.
_ETA, _KAPPA_EPS, _KAPPA_SIGMA, _PUSH, RHO = 1e-4, 1e2, 1e10, 1e-2, 1e6
#: mu's update, ``max(mu_min, min(KAPPA_MU mu, mu ** THETA_MU))`` (IPOPT's defaults).
_KAPPA_MU, _THETA_MU = 0.2, 1.5
#: Regularisations of the Hessian tried in turn when a factorisation fails: from a cold start
#: they reach much further than for a warm re-solve.
_DELTAS = (0.0, *(10.0 ** k for k in range(-8, 5)))
_FIRST_DELTA = _DELTAS.index(1e-4)
#: Where the filter accepts no step, the direction again with 10^4 times the regularisation,
#: this many times (a shorter, more gradient-like step: on the report's 50 tasks 38 converge
#: instead of 35; 4 retries converge on no more).
_RETRIES = 2
_DIRECTION = ("error", "dx", "du", "lam_next", "nu_next", "dDs", "dDt", "alpha", "merit",
              "finite")
_OUTPUTS = (*_DIRECTION, *riccati.FACTORS)
_STEP = ("dx", "du", "lam_next", "nu_next", "dDs", "dDt")


# ----------------------------------------------------------------------------- functions


def _theta(gaps, eq, groups) -> ca.MX:
    """The l1 norm of the gaps, the terminal equalities and the slack equations."""
    return _total([ca.fabs(gaps), ca.fabs(eq)] + [ca.fabs(r) for g in groups
                                                   for r in (g.rl, g.ru)])


def _log_barrier(groups) -> ca.MX:
    """``-sum log s`` over the bounded slacks."""
    return -_total([m * ca.log(s) for g in groups for m, s in ((g.ml, g.sl), (g.mh, g.su))])


def _products(groups) -> tuple[ca.MX, ca.MX]:
    """The largest and the smallest ``s z`` of the bounded pairs (0 and 1e300 for none)."""
    pairs = [(m, s * z) for g in groups for m, s, z in ((g.ml, g.sl, g.zl), (g.mh, g.su, g.zu))
             if s.numel()]
    largest = ca.mmax(ca.vertcat(*[ca.vec(m * p) for m, p in pairs], ca.MX(0)))
    smallest = ca.mmin(ca.vertcat(*[ca.vec(m * p + (1 - m) * 1e300) for m, p in pairs],
                                  ca.MX(1e300)))
    return largest, smallest


def functions(p: dict, first, again) -> tuple[ca.Function, ...]:
    """The direction, merit, redirection and step functions from the pieces of
    :func:`symse3.ocp.interior._iteration` (``p``: its symbols and expressions) and its step
    functions ``first`` (with the factorisation) and ``again`` (a re-solve with it)::

        direction(X, U, P, pt, lam, nu, Ds, Dt, Bs, Bt, free, rho, delta, mu)
            -> (error, dx, du, lam_next, nu_next, dDs, dDt, alpha, merit, finite, *FACTORS)
        merit(X, U, P, pt, Ds, Dt, Bs, Bt, dx, du, dDs, dDt, alpha) -> (l, B, theta)
        redirection(X, ..., mu, *FACTORS) -> (error, ..., finite)
        step(X, U, lam, nu, Ds, Dt, Bs, Bt, dx, ..., dDt, alpha, alpha_dual, mu)
            -> the next (X, U, lam, nu, Ds, Dt)

    ``error``: (primal, dual, largest and smallest s z of the bounded pairs); ``dDs``,
    ``dDt`` the steps of the packed slacks and duals; ``alpha`` the fraction-to-boundary step
    sizes (primal, dual); ``merit``: (l, B, theta, grad l . d, sum ds / s) at the current
    point; ``finite`` a number that is finite unless the factorisation failed.
    ``redirection`` is the direction for another mu with the factorisation of ``direction``
    (the barrier's Sigma does not depend on mu): no Hessians, no factorisation."""
    L, groups, base, mu = p["layout"], p["groups"], p["base"], p["mu"]
    sides = [p["Js"], groups[0].gamma(mu, mu), p["Jt"], groups[1].gamma(mu, mu), p["free"],
             p["rho"]]
    out = first(p["H"], *base[:3], p["HN"], *base[3:], sides[0], groups[0].sigma(), sides[1],
                sides[2], groups[1].sigma(), *sides[3:], p["delta"])
    names_in = p["names"][:-1] + ["mu"]
    direction = ca.Function(f"ip_direction_{L.nx}_{L.nu}_{L.N}", p["inputs"],
                            [*_outputs(p, out[:6], mu), *out[6:]], names_in,
                            [*_DIRECTION, *riccati.FACTORS])
    factors = [ca.MX.sym(n, first.sparsity_out(6 + i)) for i, n in enumerate(riccati.FACTORS)]
    redirection = ca.Function(f"ip_redirection_{L.nx}_{L.nu}_{L.N}", p["inputs"] + factors,
                              _outputs(p, again(*base, *sides, *factors), mu),
                              names_in + list(riccati.FACTORS), list(_DIRECTION))
    return direction, _merit_function(p), redirection, _step_function(p)


def _outputs(p, step, mu) -> list:
    """The direction's outputs (:data:`_DIRECTION`) from the Newton step ``step`` (dx, du,
    lam, nu, and the changes of the rows) of the barrier problem mu."""
    N, base, groups = p["layout"].N, p["base"], p["groups"]
    dx, du, lam_n, nu_n = step[:4]
    steps = [g.steps(dc, mu, mu) for g, dc in zip(groups, step[4:6], strict=True)]
    ap, ad = _step_sizes(groups, steps, ca.fmax(0.99, 1 - mu))
    l_xu, lN_x = base[0], base[3]
    slope = ca.dot(l_xu, ca.vertcat(dx[:, :N], du)) + ca.dot(lN_x, dx[:, N])
    ds_s = _total([m * d / s for g, st in zip(groups, steps, strict=True)
                   for m, d, s in ((g.ml, st[0], g.sl), (g.mh, st[1], g.su))])
    error = ca.vertcat(p["residuals"][0], p["residuals"][1], *_products(groups))
    merit = ca.vertcat(p["cost"], _log_barrier(groups), _theta(base[2], base[5], groups),
                       slope, ds_s)
    dD = [ca.densify(ca.vertcat(*st)) for st in steps]
    return [error, dx, du, lam_n, nu_n, dD[0], dD[1], ca.vertcat(ap, ad), merit,
            _probe([dx, du, lam_n, nu_n, *dD, ap, ad])]


def _step_function(p: dict) -> ca.Function:
    """The point after a step: X, U, lam and nu by alpha towards the direction's, the slacks
    by alpha and their duals by the dual step size, every bounded dual z kept within
    ``[mu / (k s), k mu / s]``."""
    X, U, _, _, lam, nu, Ds, Dt, Bs, Bt = p["inputs"][:10]
    L, sym = p["layout"], ca.MX.sym
    dx, du, lam_n, nu_n = sym("dx", *X.shape), sym("du", *U.shape), sym("lam_next", *lam.shape), \
        sym("nu_next", *nu.shape)
    dDs, dDt, ap, ad, mu = sym("dDs", *Ds.shape), sym("dDt", *Dt.shape), sym("alpha"), \
        sym("alpha_dual"), sym("mu")
    moved = []
    for D, dD, B, m in ((Ds, dDs, Bs, p["m_s"]), (Dt, dDt, Bt, p["m_t"])):
        s = D[:2 * m, :] + ap * dD[:2 * m, :]
        z = D[2 * m:, :] + ad * dD[2 * m:, :]
        bounded = B[2 * m:, :]                  # (has lo, has hi): the rows of (z_l, z_u)
        clipped = ca.fmin(ca.fmax(z, mu / (_KAPPA_SIGMA * s)), _KAPPA_SIGMA * mu / s)
        moved.append(ca.vertcat(s, bounded * clipped + (1 - bounded) * z))
    return ca.Function(f"ip_step_{L.nx}_{L.nu}_{L.N}",
                       [X, U, lam, nu, Ds, Dt, Bs, Bt, dx, du, lam_n, nu_n, dDs, dDt, ap, ad,
                        mu],
                       [X + ap * dx, U + ap * du, lam + ap * (lam_n - lam), nu + ap * (nu_n - nu),
                        *moved],
                       ["X", "U", "lam", "nu", "Ds", "Dt", "Bs", "Bt", "dx", "du", "lam_next",
                        "nu_next", "dDs", "dDt", "alpha", "alpha_dual", "mu"],
                       ["X_next", "U_next", "lam_after", "nu_after", "Ds_next", "Dt_next"])


def _merit_function(p: dict) -> ca.Function:
    """(l, B, theta) at the point moved by alpha along the direction (the slacks; their duals
    do not enter the merit)."""
    L, model, sb, tb, n_eq = p["layout"], p["model"], p["sb"], p["tb"], p["n_eq"]
    N, m_s, m_t = L.N, p["m_s"], p["m_t"]
    X, U, P, pt = p["inputs"][:4]
    Ds, Dt, Bs, Bt = p["Ds"], p["Dt"], p["Bs"], p["Bt"]
    sym = ca.MX.sym
    dx, du = sym("dx", *X.shape), sym("du", *U.shape)
    dDs, dDt, alpha = sym("dDs", *Ds.shape), sym("dDt", *Dt.shape), sym("alpha")
    Xa, Ua = X + alpha * dx, U + alpha * du
    Dsa = ca.vertcat(Ds[:2 * m_s, :] + alpha * dDs[:2 * m_s, :], Ds[2 * m_s:, :])
    Dta = ca.vertcat(Dt[:2 * m_t] + alpha * dDt[:2 * m_t], Dt[2 * m_t:])
    d = ca.densify
    S, T = model.stage_values(Xa[:, :N], Ua, P), model.terminal(Xa[:, N], pt)
    cN = d(T["c"])
    cs = ca.vertcat(d(S["c"]), Xa[list(sb), :N] if len(sb) else ca.MX(0, N))
    ct = ca.vertcat(cN[n_eq:], Xa[list(tb), N] if len(tb) else ca.MX(0, 1))
    groups = [_Group(cs, Dsa, Bs, m_s), _Group(ct, Dta, Bt, m_t)]
    cost = ca.sum2(d(S["l"])) + d(T["l"])
    return ca.Function(f"ip_merit_{L.nx}_{L.nu}_{N}",
                       [X, U, P, pt, Ds, Dt, Bs, Bt, dx, du, dDs, dDt, alpha],
                       [cost, _log_barrier(groups),
                        _theta(d(S["f"]) - Xa[:, 1:], cN[:n_eq], groups)],
                       ["X", "U", "P", "pt", "Ds", "Dt", "Bs", "Bt", "dx", "du", "dDs", "dDt",
                        "alpha"], ["l", "B", "theta"])


# ----------------------------------------------------------------------------- the start


def pushed(v, lo, hi, push: float = _PUSH):
    """``v`` moved inside its bounds (IPOPT's bound_push and bound_frac): by at least
    ``push max(1, |bound|)`` from each, and at most a fraction ``push`` of the interval."""
    v, lo, hi = (np.asarray(a, dtype=float) for a in (v, lo, hi))
    with np.errstate(invalid="ignore"):
        width = np.where(np.isfinite(lo) & np.isfinite(hi), hi - lo, np.inf)
        pl = np.minimum(push * np.maximum(1.0, np.abs(lo)), push * width)
        ph = np.minimum(push * np.maximum(1.0, np.abs(hi)), push * width)
        return np.clip(v, np.where(np.isfinite(lo), lo + pl, -np.inf),
                       np.where(np.isfinite(hi), hi - ph, np.inf))


def start(ip, X, U, P, pt, lo_s, hi_s, lo_t, hi_t, mu0: float):
    """The cold start of the module docstring: (X, U) and the packed bounds and duals."""
    L, g, t = ip.layout, ip.layout.ng, ip.layout.nt - ip.n_eq
    X, U = np.array(X, dtype=float, order="F"), np.array(U, dtype=float, order="F")
    if len(ip.sb):
        X[ip.sb, :L.N] = pushed(X[ip.sb, :L.N], lo_s[g:], hi_s[g:])
    if len(ip.tb):
        X[ip.tb, L.N] = pushed(X[ip.tb, L.N], lo_t[t:], hi_t[t:])
    bounds = ip.bounds(lo_s, hi_s, lo_t, hi_t)
    duals = ip.duals(X, U, P, pt, bounds, mu0)
    for key in ("s", "t"):
        for side, m in (("l", bounds[key][2]), ("u", bounds[key][3])):
            duals[f"z{side}_{key}"] = np.where(m, 1.0, 0.0)
    Bs, Bt = _pack_bounds(bounds)
    Ds, Dt = _pack_duals(duals, Bs, Bt, ip.m_s, ip.m_t)
    return X, U, {"lam": duals["lam"], "nu": duals["nu"], "Ds": Ds, "Dt": Dt.ravel(),
                  "Bs": Bs, "Bt": Bt}


# ----------------------------------------------------------------------------- the iterations


def solve(ip, X, U, P, pt, packed: dict, *, tol: float, tol_dual: float,
          tol_complementarity: float, max_iter: int, mu0: float, log: list | None) -> dict:
    """The iterations of the module docstring from :func:`start`; returns X, U, the packed
    ``lam, nu, Ds, Dt``, ``converged``, ``iterations``, ``cost``, ``residuals``, ``mu``,
    ``finite``. The iterate stays in CasADi matrices (numpy conversions would cost more than
    the updates, which are a casadi.Function too)."""
    X, U, lam, nu, Ds, Dt = (ca.DM(np.asarray(a, dtype=float)) for a in (
        X, U, packed["lam"], packed["nu"], packed["Ds"], packed["Dt"]))
    data = [ca.DM(P), ca.DM(pt)], [ca.DM(packed["Bs"]), ca.DM(packed["Bt"]), ca.DM(ip.free),
                                   ca.DM(RHO)]
    mu, index, filt, mu_min = mu0, 0, None, tol_complementarity / 10
    converged, finite, it, res, cost = False, True, 0, {}, np.nan
    for it in range(max_iter + 1):  # noqa: B007 (reported)
        point = [X, U, *data[0], lam, nu, Ds, Dt, *data[1]]
        out, index = _direction(ip, point, index, mu)
        err, merit = out["error"].full().ravel(), out["merit"].full().ravel()
        res = {"primal": err[0], "dual": err[1], "complementarity": err[2]}
        cost = float(merit[0])
        finite = bool(np.isfinite(err).all() and np.isfinite(merit).all())
        converged = (finite and err[0] <= tol and err[1] <= tol_dual
                     and err[2] <= tol_complementarity)
        if log is not None:
            log.append(res | {"mu": mu})
        if converged or not finite or it == max_iter or not np.isfinite(float(out["finite"])):
            break
        smaller = _next_mu(err, mu, mu_min)
        if smaller != mu:   # the barrier problem is solved: the step for the new mu
            mu, filt = smaller, None
            out = _redirected(ip, point, out, mu)
            if not np.isfinite(float(out["finite"])):
                out, index = _direction(ip, point, index, mu)
            merit = out["merit"].full().ravel()
        filt = filt or _Filter(merit[2])
        alpha = filt.step(ip, point, out, merit, mu)
        for _ in range(_RETRIES if alpha is None else 0):  # a shorter, more gradient-like step
            out, index = _direction(ip, point, min(index + 4, len(_DELTAS) - 1), mu)
            merit = out["merit"].full().ravel()
            alpha = filt.step(ip, point, out, merit, mu)
            if alpha is not None:
                break
        if alpha is None:       # IPOPT would restore feasibility here: the caller falls back
            break
        X, U, lam, nu, Ds, Dt = ip._step_dm(
            [X, U, lam, nu, Ds, Dt, *data[1][:2], *(out[k] for k in _STEP), alpha,
             out["alpha"][1], mu])
    return {"X": X.full(), "U": U.full(), "lam": lam.full(), "nu": nu.full().ravel(),
            "Ds": Ds.full(), "Dt": Dt.full().ravel(), "converged": converged, "iterations": it,
            "cost": cost, "residuals": res, "mu": mu, "finite": finite}


def _next_mu(err, mu: float, mu_min: float) -> float:
    """mu after as many decreases as the barrier error allows (``err``: primal, dual, largest
    and smallest s z, which give the complementarity error ``max |s z - mu|`` for any mu)."""
    while mu > mu_min and max(err[0], err[1], err[2] - mu, mu - err[3]) <= _KAPPA_EPS * mu:
        mu = max(mu_min, min(_KAPPA_MU * mu, mu ** _THETA_MU))
    return mu


def _direction(ip, point, index: int, mu: float):
    """The direction with a regularisation of :data:`_DELTAS` whose factorisation succeeds,
    tried from ``index - 1`` (a tenth of the last) and raised as IPOPT first raises it: from 0
    to 1e-4, then a hundredfold at a time (each failure costs a whole direction; on the
    report's 50 tasks this takes 40 s where tenfold steps take 52 s); (outputs, index)."""
    i, last = max(index - 1, 0), len(_DELTAS) - 1
    while True:
        out = dict(zip(_OUTPUTS, ip._direction_dm(point + [_DELTAS[i], mu]), strict=True))
        if np.isfinite(float(out["finite"])) or i == last:
            return out, i
        i = min(last, max(i + 2, _FIRST_DELTA))


def _redirected(ip, point, out, mu: float):
    """The direction with ``out``'s factorisation for the barrier problem mu."""
    factors = {k: out[k] for k in riccati.FACTORS}
    step = ip._redirection_dm(point + [0.0, mu, *factors.values()])
    return dict(zip(_DIRECTION, step, strict=True)) | factors


class _Filter:
    """IPOPT's filter of one barrier problem: the (theta, phi) pairs that a trial point must
    improve on, and its line search."""

    _GAMMA_THETA, _GAMMA_PHI, _DELTA, _S_THETA, _S_PHI = 1e-5, 1e-8, 1.0, 1.1, 2.3

    def __init__(self, theta0: float):
        self.entries = [(1e4 * max(1.0, theta0), -np.inf)]
        self.theta_min = 1e-4 * max(1.0, theta0)

    def acceptable(self, theta: float, phi: float) -> bool:
        return all(theta < t or phi < f for t, f in self.entries)

    def step(self, ip, point, out, merit, mu: float) -> float | None:
        """The accepted step size, or None (no trial point acceptable down to alpha_min)."""
        l0, B0, th0, slope, ds_s = merit
        phi0, D = l0 + mu * B0, slope - mu * ds_s
        gt, gp = self._GAMMA_THETA, self._GAMMA_PHI
        alpha_min = 1e-10
        if D < 0:
            alpha_min = min(gt, gp * th0 / -D,
                            self._DELTA * th0 ** self._S_THETA / (-D) ** self._S_PHI)
        alpha = float(out["alpha"].full().ravel()[0])
        while alpha >= alpha_min:
            l, B, th = (float(v) for v in ip._merit_dm(_trial(point, out, alpha)))
            phi = l + mu * B
            if np.isfinite(phi + th) and self.acceptable(th, phi):
                switching = D < 0 and alpha * (-D) ** self._S_PHI > self._DELTA * th0 ** \
                    self._S_THETA
                if switching and th0 <= self.theta_min:
                    if phi <= phi0 + _ETA * alpha * D:      # an f-type step: no filter entry
                        return alpha
                elif th <= (1 - gt) * th0 or phi <= phi0 - gp * th0:
                    self.entries.append(((1 - gt) * th0, phi0 - gp * th0))
                    return alpha
            alpha *= 0.5
        return None


def _trial(point, out, alpha: float) -> list:
    """The arguments of the merit function: the point moved by alpha along out."""
    X, U, P, pt, _, _, Ds, Dt, Bs, Bt = point[:10]
    return [X, U, P, pt, Ds, Dt, Bs, Bt, *(out[k] for k in ("dx", "du", "dDs", "dDt")), alpha]
