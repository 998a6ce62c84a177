"""A primal-dual interior-point method for stage problems, its Newton systems solved by the
Riccati recursion of :mod:`symse3.ocp.riccati` in generated C.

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
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3._threads import PerThread
from symse3.ocp import _stages, riccati

_TAU = 0.995


class InteriorPoint:
    """The interior-point iteration for one stage model (module docstring).

    ``n_eq``: the first n_eq terminal rows are equalities (via the Riccati recursion), the rest
    inequalities; ``stage_bounds``, ``terminal_bounds``: indices of x_k (x_N) components with
    bounds; ``free``: 1 for the components of x_0 that may move. ``rho``: the augmented term of
    the terminal equalities (:mod:`symse3.ocp.riccati`).
    """

    def __init__(self, model: _stages.Model, n_eq: int, stage_bounds, terminal_bounds, free,
                 name: str, rho: float = 1e2, blocks_model: _stages.Model | None = None):
        L = self.layout = model.layout
        self.n_eq, self.rho, self.free = n_eq, rho, np.asarray(free, dtype=float)
        self.sb, self.tb = np.asarray(stage_bounds, int), np.asarray(terminal_bounds, int)
        self.m_s = L.ng + len(self.sb)                  # inequality rows per stage
        self.m_t = L.nt - n_eq + len(self.tb)           # terminal inequality rows
        # the model's blocks: generated to C with the step (``blocks_model``, the same model
        # built for code generation), or in the virtual machine through a FunctionBuffer
        blocks = _blocks_function(blocks_model or model)
        if blocks_model is not None:
            self._blocks = riccati.compiled([blocks], f"{name}_ip_blocks_{L.N}")[0]
        else:
            self._blocks = _BufferedFunction(blocks)
        F_sp, J_sp = self._sparsity(model)
        self._factor, self._resolve = riccati.compiled(
            list(_step_functions(L, n_eq, self.m_s, self.m_t, F_sp, J_sp)),
            f"{name}_ip_{L.N}")

    def _sparsity(self, model):
        """The block patterns of [A B] and of the stage inequality rows (the zeros are
        skipped in the generated code)."""
        L = model.layout
        X, U = ca.MX.sym("X", L.nx, L.N), ca.MX.sym("U", L.nu, L.N)
        S = model.stage(X, U, ca.MX.sym("P", L.nps, L.N))
        sel = ca.DM.zeros(len(self.sb), L.nxu)
        for i, j in enumerate(self.sb):
            sel[i, int(j)] = 1.0
        rows = [ca.DM(_stages.blocks(S["c_xu"], L.nxu, L.N)[1], 1)] if L.ng else []
        J_sp = ca.sparsify(ca.vertcat(*rows, sel)).sparsity() if self.m_s else \
            ca.Sparsity(0, L.nxu)
        return _stages.blocks(S["f_xu"], L.nxu, L.N)[1], J_sp

    # -- rows -------------------------------------------------------------------------------

    def _rows(self, b):
        """Stage inequality rows (m_s, N) and their Jacobians (m_s, nxu N), terminal rows
        (m_t,) and theirs (m_t, nx)."""
        L, N = self.layout, self.layout.N
        sel = np.zeros((len(self.sb), L.nxu))
        sel[np.arange(len(self.sb)), self.sb] = 1.0
        cs = np.vstack([b["c"], b["X"][self.sb, :N]])
        Js = np.vstack([b["c_xu"], np.tile(sel, (1, N))])
        selt = np.zeros((len(self.tb), L.nx))
        selt[np.arange(len(self.tb)), self.tb] = 1.0
        ct = np.concatenate([b["cN"].ravel()[self.n_eq:], b["X"][self.tb, N]])
        Jt = np.vstack([b["cN_x"][self.n_eq:], selt])
        return cs, Js, ct, Jt

    def _evaluate(self, X, U, P, pt, duals):
        """The model's blocks at (X, U) with the multipliers of ``duals``."""
        L = self.layout
        lam, nu = duals["lam"], duals["nu"]
        zs = (duals["zu_s"] - duals["zl_s"])[:L.ng]
        zt = np.concatenate([nu, (duals["zu_t"] - duals["zl_t"])[:L.nt - self.n_eq]])
        out = self._blocks(X, U, P, pt, lam, zs, zt)
        b = dict(zip(_BLOCKS, out, strict=True))
        b.update(X=X, U=U)
        return b

    def _empty_duals(self) -> dict:
        L = self.layout
        return {"lam": np.zeros((L.nx, L.N)), "nu": np.zeros(self.n_eq),
                **{f"{v}_{k}": np.zeros((self.m_s, L.N) if k == "s" else self.m_t)
                   for v in ("sl", "su", "zl", "zu") for k in ("s", "t")}}

    def duals(self, X, U, P, pt, bounds, mu: float, floor: float = 1e-2, lam=None, nu=None,
              zs=None, zt=None) -> dict:
        """Duals at (X, U): slacks at the distance to the bounds (at least ``mu / z`` or
        ``floor``, whichever is smaller), bound duals from the signed multipliers ``zs``
        (m_s, N), ``zt`` (m_t,) (positive: the upper bound) and at least mu / s; ``lam``, ``nu``
        (default zero) for the equalities."""
        empty = self._empty_duals()
        cs, _, ct, _ = self._rows(self._evaluate(X, U, P, pt, empty))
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

    def solve(self, X, U, P, pt, lo_s, hi_s, lo_t, hi_t, duals=None, tol: float = 1e-9,
              max_iter: int = 60, mu0: float = 1e-1, log: list | None = None,
              tol_dual: float = 1e-7, tol_complementarity: float = 1e-11,
              mu_warm: float = 1e-6) -> dict:
        """Iterate from (X (nx, N + 1), U (nu, N)) with the bounds ``lo_s, hi_s`` (m_s, N) and
        ``lo_t, hi_t`` (m_t,) (+-inf: no bound); ``duals``: those of a previous solve for a warm
        start (else the slacks start at the distance to the bounds, at least 1e-2, and the bound
        duals at mu0 / s). ``log``: a list to which the residuals of every iteration are
        appended. Returns X, U, ``duals``, ``converged``, ``iterations``, ``cost``, the final
        ``residuals`` and ``mu``."""
        X, U = np.array(X, dtype=float, order="F"), np.array(U, dtype=float, order="F")
        bounds = self.bounds(lo_s, hi_s, lo_t, hi_t)
        if duals is None:
            duals = self.duals(X, U, P, pt, bounds, mu0)
        else:
            duals = _recentred({k: np.array(v, dtype=float) for k, v in duals.items()}, bounds,
                               mu_warm)
        mu = _mean_complementarity(duals, bounds)
        tol_c = tol_complementarity
        it, converged, res = 0, False, {}
        for it in range(max_iter + 1):
            b = self._evaluate(X, U, P, pt, duals)
            rows = self._rows(b)
            res = self._residuals(b, duals, rows, bounds, mu)
            if log is not None:
                log.append({k: res[k] for k in ("primal", "dual", "complementarity")} | {"mu": mu})
            if res["primal"] <= tol and res["dual"] <= tol_dual and res["complementarity"] <= tol_c:
                converged = True
                break
            if it == max_iter:
                break
            step, mu = self._newton(b, duals, rows, bounds, res, tol_c / 10)
            if step is None:
                break
            X, U, duals = _update(X, U, duals, step, bounds)
        return {"X": X, "U": U, "duals": duals, "converged": converged, "iterations": it,
                "cost": float(np.sum(b["l"]) + np.sum(b["lN"])), "residuals": res, "mu": mu}

    def _residuals(self, b, duals, rows, bounds, mu) -> dict:
        """Primal and dual infeasibility, complementarity (and its distance to mu)."""
        L, N = self.layout, self.layout.N
        cs, Js, ct, Jt = rows
        gaps = b["f"] - b["X"][:, 1:]
        eq = b["cN"].ravel()[:self.n_eq]
        out = {"gaps": gaps, "eq": eq}
        primal = [np.abs(gaps).max(), np.abs(eq).max() if eq.size else 0.0]
        comp = [0.0]
        for key, c in (("s", cs), ("t", ct)):
            lo, hi, ml, mh = bounds[key]
            sl, su, zl, zu = (duals[f"{v}_{key}"] for v in ("sl", "su", "zl", "zu"))
            rl, ru = np.where(ml, c - sl - lo, 0.0), np.where(mh, c + su - hi, 0.0)
            out.update({f"rl_{key}": rl, f"ru_{key}": ru})
            primal += [np.abs(rl).max(initial=0.0), np.abs(ru).max(initial=0.0)]
            for s, z, m in ((sl, zl, ml), (su, zu, mh)):
                comp.append(np.abs(np.where(m, s * z, 0.0)).max(initial=0.0))
        # stationarity of the Lagrangian in (x_k, u_k) and x_N
        lam = duals["lam"]
        F3 = b["f_xu"].reshape(L.nx, N, L.nxu)
        J3 = Js.reshape(self.m_s, N, L.nxu)
        zs = duals["zu_s"] - duals["zl_s"]
        stat = b["l_xu"] + np.einsum("xki,xk->ik", F3, lam) + np.einsum("mki,mk->ik", J3, zs)
        stat[:L.nx, 1:] -= lam[:, :-1]
        stat[:L.nx, 0] *= self.free
        zt = duals["zu_t"] - duals["zl_t"]
        statN = (b["lN_x"].ravel() - lam[:, -1] + b["cN_x"][:self.n_eq].T @ duals["nu"]
                 + Jt.T @ zt)
        out.update(primal=max(primal), dual=max(np.abs(stat).max(), np.abs(statN).max()),
                   complementarity=max(comp))
        return out

    def _newton(self, b, duals, rows, bounds, res, mu_min):
        """Mehrotra's predictor-corrector step (one factorisation, two solves) and the mean
        complementarity it aims at; (None, mu) if the factorisation fails even regularised."""
        cs, Js, ct, Jt = rows
        mu = _mean_complementarity(duals, bounds)
        pairs = {}
        for key in ("s", "t"):
            lo, hi, ml, mh = bounds[key]
            sl, su, zl, zu = (duals[f"{v}_{key}"] for v in ("sl", "su", "zl", "zu"))
            sl, su = np.where(ml, sl, 1.0), np.where(mh, su, 1.0)
            pairs[key] = (sl, su, zl, zu, ml, mh, res[f"rl_{key}"], res[f"ru_{key}"])
        sig = {k: np.where(p[4], p[2] / p[0], 0.0) + np.where(p[5], p[3] / p[1], 0.0)
               for k, p in pairs.items()}
        zero = {k: (np.zeros_like(p[0]), np.zeros_like(p[1])) for k, p in pairs.items()}
        base = [b["l_xu"], b["f_xu"], res["gaps"], b["lN_x"], b["cN_x"][:self.n_eq], res["eq"]]
        delta = 0.0
        for _ in range(8):                          # the affine (predictor) step, mu = 0
            out = self._factor(b["H"], base[0], base[1], base[2], b["HN"], *base[3:], Js,
                               sig["s"], _gamma(pairs["s"], zero["s"]), Jt, sig["t"],
                               _gamma(pairs["t"], zero["t"]), self.free, self.rho, delta)
            if all(np.all(np.isfinite(o)) for o in out[:6]):
                break
            delta = max(1e-8, 10 * delta)
        else:
            return None, mu
        factors = out[6:]
        affine = _slack_steps(pairs, out[4], out[5].ravel(), zero)
        ap, ad = _step_sizes(
            {f"{v}_{k}": pairs[k][i] for k in pairs for i, v in enumerate(("sl", "su", "zl",
                                                                           "zu"))},
            {f"{v}_{k}": affine[k][i] for k in pairs for i, v in enumerate(("sl", "su", "zl",
                                                                            "zu"))},
            bounds, tau=1.0)
        mu_aff = _mean_complementarity(
            {f"{v}_{k}": pairs[k][i] + (ap if i < 2 else ad) * affine[k][i]
             for k in pairs for i, v in enumerate(("sl", "su", "zl", "zu"))}, bounds)
        target = max(mu_min, mu * min(1.0, (mu_aff / mu) ** 3) if mu > 0 else mu_min)
        # the corrector: per pair, target - ds_aff dz_aff in place of mu
        mus = {k: (target - affine[k][0] * affine[k][2], target - affine[k][1] * affine[k][3])
               for k in pairs}
        dx, du, lam, nu, dcs, dct = self._resolve(
            *base, Js, _gamma(pairs["s"], mus["s"]), Jt, _gamma(pairs["t"], mus["t"]),
            self.free, self.rho, *factors)
        ds = _slack_steps(pairs, dcs, dct.ravel(), mus)
        step = {"dx": dx, "du": du, "lam": lam, "nu": nu}
        for key in pairs:
            for i, v in enumerate(("sl", "su", "zl", "zu")):
                step[f"{v}_{key}"] = ds[key][i]
        return step, target


_BLOCKS = ("l", "l_xu", "f", "f_xu", "c", "c_xu", "H", "lN", "lN_x", "cN", "cN_x", "HN")


def _bounds(lo, hi):
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    ml, mh = np.isfinite(lo), np.isfinite(hi)
    return np.where(ml, lo, 0.0), np.where(mh, hi, 0.0), ml, mh


def _recentred(duals, bounds, mu):
    """Every complementarity product raised to at least mu: an active bound (z >= s) gets
    the slack mu / z, the others the slack max(s, sqrt(mu)) and the dual mu / s."""
    out = dict(duals)
    for key in ("s", "t"):
        for i, (sv, zv) in enumerate((("sl", "zl"), ("su", "zu"))):
            m = bounds[key][2 + i]
            s, z = duals[f"{sv}_{key}"], duals[f"{zv}_{key}"]
            low = m & (s * z < mu)
            active = low & (z >= s)
            rest = low & ~active
            s_new = np.where(active, mu / np.where(active, z, 1.0),
                             np.where(rest, np.maximum(s, np.sqrt(mu)), s))
            out[f"{sv}_{key}"] = s_new
            out[f"{zv}_{key}"] = np.where(rest, mu / s_new, z)
    return out


def _mean_complementarity(duals, bounds) -> float:
    values = [np.where(bounds[k][2 + i], duals[f"{v}_{k}"] * duals[f"{z}_{k}"], np.nan).ravel()
              for k in ("s", "t") for i, (v, z) in enumerate((("sl", "zl"), ("su", "zu")))]
    values = np.concatenate(values)
    values = values[np.isfinite(values)]
    return float(values.mean()) if values.size else 0.0


def _gamma(pair, mus):
    """gamma of the module docstring with a per-pair target mu (lower, upper)."""
    sl, su, zl, zu, ml, mh, rl, ru = pair
    mu_l, mu_u = mus
    return np.where(mh, mu_u / su + zu / su * ru, 0.0) + np.where(ml, -mu_l / sl + zl / sl * rl,
                                                                  0.0)


def _slack_steps(pairs, dcs, dct, mus):
    """(dsl, dsu, dzl, dzu) per row group from the change of the rows J dxu."""
    out = {}
    for key, dc in (("s", dcs), ("t", dct)):
        sl, su, zl, zu, ml, mh, rl, ru = pairs[key]
        mu_l, mu_u = mus[key]
        dsl, dsu = np.where(ml, dc + rl, 0.0), np.where(mh, -dc - ru, 0.0)
        out[key] = (dsl, dsu, np.where(ml, mu_l / sl - zl - zl / sl * dsl, 0.0),
                    np.where(mh, mu_u / su - zu - zu / su * dsu, 0.0))
    return out


def _fraction_to_boundary(v, dv, tau: float = _TAU):
    """The largest alpha in (0, 1] with v + alpha dv >= (1 - tau) v."""
    shrink = dv < 0
    if not np.any(shrink):
        return 1.0
    return float(min(1.0, np.min(-tau * v[shrink] / dv[shrink])))


def _step_sizes(duals, step, bounds, tau: float = _TAU) -> tuple[float, float]:
    """Fraction-to-boundary step sizes of the slacks and of the bound duals."""
    out = []
    for names in (("sl", "su"), ("zl", "zu")):
        v = np.concatenate([duals[f"{n}_{k}"][bounds[k][2 + i]] for k in ("s", "t")
                            for i, n in enumerate(names)])
        dv = np.concatenate([step[f"{n}_{k}"][bounds[k][2 + i]] for k in ("s", "t")
                             for i, n in enumerate(names)])
        out.append(_fraction_to_boundary(v, dv, tau))
    return out[0], out[1]


def _update(X, U, duals, step, bounds):
    ap, ad = _step_sizes(duals, step, bounds)
    out = dict(duals)
    for k in ("s", "t"):
        for v, a in (("sl", ap), ("su", ap), ("zl", ad), ("zu", ad)):
            out[f"{v}_{k}"] = duals[f"{v}_{k}"] + a * step[f"{v}_{k}"]
    out["lam"] = duals["lam"] + ap * (step["lam"] - duals["lam"])
    out["nu"] = duals["nu"] + ap * (step["nu"].ravel() - duals["nu"])
    return (np.asfortranarray(X + ap * step["dx"]), np.asfortranarray(U + ap * step["du"]),
            out)


# ----------------------------------------------------------------------------- functions


def _blocks_function(model: _stages.Model) -> ca.Function:
    """``(X, U, P, pt, lam, zs, zt) -> blocks`` (dense; :data:`_BLOCKS`) of a model, with the
    multipliers of the gaps (lam), of its path rows (zs) and terminal rows (zt)."""
    L = model.layout
    X, U = ca.MX.sym("X", L.nx, L.N + 1), ca.MX.sym("U", L.nu, L.N)
    P, pt = ca.MX.sym("P", L.nps, L.N), ca.MX.sym("pt", L.npt)
    lam, zs, zt = ca.MX.sym("lam", L.nx, L.N), ca.MX.sym("zs", L.ng, L.N), ca.MX.sym("zt", L.nt)
    S, T = model.stage(X[:, :L.N], U, P), model.terminal(X[:, L.N], pt)
    H = model.stage_hessian(X[:, :L.N], U, P, lam, zs, 1.0)
    HN = model.terminal_hessian(X[:, L.N], pt, zt, 1.0)
    d = ca.densify
    outs = [S["l"], S["l_xu"], S["f"], S["f_xu"], S["c"], S["c_xu"], H, T["l"], T["l_x"],
            T["c"], T["c_x"], HN]
    return ca.Function("ip_blocks", [X, U, P, pt, lam, zs, zt], [d(o) for o in outs],
                       ["X", "U", "P", "pt", "lam", "zs", "zt"], list(_BLOCKS))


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
    barrier = _barrier(nxu, m_s, J_sp)
    Jsp = ca.project(Js, barrier.map(N).sparsity_in(2))
    Ht, gt = barrier.map(N)(H, g, Jsp, Sig_s, gam_s, delta)
    HNt, gNt = _barrier(L.nx, m_t)(HN, gN, Jt, Sig_t, gam_t, delta)
    factor = riccati.factor_function(L.nx, L.nu, n_eq, N, F_sp)
    Fsp = ca.project(F, factor.sparsity_in(2))
    out = factor(Ht, gt, Fsp, d, HNt, gNt, C, c, free, rho)
    apply = _apply(J_sp).map(N)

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
    gs = _gradient(nxu, J_sp).map(N)(g, Jsp, gam_s)
    gNs = gN + Jt.T @ gam_t
    resolve = riccati.resolve_function(L.nx, L.nu, n_eq, N, F_sp)
    dx, du, lam, nu = resolve(gs, Fsp, d, gNs, C, c, free, rho, *factors)
    again = ca.Function(f"ip_resolve_{L.nx}_{L.nu}_{N}",
                        [g, F, d, gN, C, c, Js, gam_s, Jt, gam_t, free, rho, *factors],
                        [dx, du, lam, nu, *changes(dx, du)],
                        ["g", "F", "d", "gN", "C", "c", "Js", "gam_s", "Jt", "gam_t", "free",
                         "rho", *riccati.FACTORS], steps)
    return first, again


class _BufferedFunction:
    """Numeric calls of a dense casadi.Function through a ``FunctionBuffer`` (about 2 us of
    overhead instead of the 20-30 us of ``Function.__call__`` with numpy arguments); one
    buffer per thread. Returns 2-D arrays, as :class:`symse3.cfunction.CFunction`."""

    def __init__(self, function: ca.Function):
        self.function = function
        self.in_sizes = [function.numel_in(i) for i in range(function.n_in())]
        self.out_shapes = [function.size_out(i) for i in range(function.n_out())]
        self._state = PerThread(self._buffer)

    def _buffer(self):
        buf, trigger = self.function.buffer()
        ins = [np.zeros(n) for n in self.in_sizes]
        outs = [np.zeros(r * c) for r, c in self.out_shapes]
        for i, a in enumerate(ins):
            buf.set_arg(i, memoryview(a))
        for i, a in enumerate(outs):
            buf.set_res(i, memoryview(a))
        return buf, trigger, ins, outs

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        _, trigger, ins, outs = self._state.get()
        for a, x in zip(ins, args, strict=True):
            a[:] = np.ravel(x, order="F")
        trigger()
        return [o.reshape(shape, order="F").copy()
                for o, shape in zip(outs, self.out_shapes, strict=True)]
