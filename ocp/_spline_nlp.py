"""The NLP of the acceleration-cost spline (paper Section 3.1, the scheme in the docstring of
:mod:`symse3.ocp.spline`): one interval's constraints, cost and exact derivatives as SX functions,
and the global problem that sums them, built once per (segments, N, metric, options) and solved
by IPOPT.

The global gradient, Jacobian and Lagrangian Hessian are the per-interval blocks (one mapped
function) scattered by sparse 0/1 matrices (:func:`_assemble`, also used by the stage models of
:mod:`symse3.ocp._stages`).
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np

from symse3 import codegen, se3
from symse3 import metric as _metric
from symse3._threads import PerThread
from symse3.ocp._spline_scheme import _C, _W, _hermite, _pose12, magnus6

# tol: KKT error of the optimum; an "acceptable" stop (counted as converged) still needs 1e-9
_IPOPT = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-11,
          "ipopt.acceptable_tol": 1e-9, "ipopt.max_iter": 200, "calc_lam_p": False,
          "calc_lam_x": False, "no_nlp_grad": True}   # exact derivatives are all given

#: The local unknowns of an interval (6 each): chart coordinates of both nodes, twists and
#: accelerations of both nodes, and the lifted Magnus step Omega.
_LOCAL = ("xi0", "xi1", "X0", "A0", "X1", "A1", "Omega")
_NZ = 6 * len(_LOCAL)


@functools.cache
def _interval(M_bytes: bytes) -> dict:
    """One interval as casadi.Functions of (z, D, h), z the 42 local unknowns (``_LOCAL``).

    Constraints (12): the Magnus condition ``Omega - magnus6(h, X(c_1), X(c_2), X(c_3)) = 0``
    and the group defect ``log(exp(-xi1) D exp(xi0) exp(Omega))`` = ``log(g_{k+1}^-1 g_k
    exp(Omega))``, zero when the Magnus step lands on the next node; ``D = gref_{k+1}^-1 gref_k``
    (a 12-vector). Lifting Omega keeps the second derivatives of the group defect to 18 unknowns
    (exp/log compositions are the expensive part). Cost: 3-point Gauss-Legendre quadrature of
    ``<U, U>_M``, ``U = Xdot + connection(X, X)``.

    Returns ``"val"``: (z, D, h) -> (constraints, cost); ``"grad"``: -> d cost/dz; ``"jac"``:
    -> d constraints/dz; ``"hess"``: (z, D, h, sigma, lam) -> the sparse Hessian of
    ``sigma cost + lam^T constraints``.
    """
    metric = _metric.Metric(np.frombuffer(M_bytes).reshape(6, 6))
    z, D, h = ca.SX.sym("z", _NZ), ca.SX.sym("D", 12), ca.SX.sym("h")
    xi0, xi1, X0, A0, X1, A1, omega = ca.vertsplit(z, 6)
    H, dH = _hermite(_C)
    Xg = [H[0, j] * X0 + H[1, j] * h * A0 + H[2, j] * X1 + H[3, j] * h * A1 for j in range(3)]
    Ag = [(dH[0, j] * X0 + dH[2, j] * X1) / h + dH[1, j] * A0 + dH[3, j] * A1 for j in range(3)]
    step = se3.compose(se3.compose(se3.inv(se3.exp(xi1)), _pose12(D)),
                       se3.compose(se3.exp(xi0), se3.exp(omega)))
    cons = ca.vertcat(omega - magnus6(h, *Xg), se3.log(step))
    Mdm = ca.DM(metric.M)
    cost = 0
    for j in range(3):
        U = metric.covariant_acceleration(Xg[j], Ag[j])
        cost += h * _W[j] * (U.T @ Mdm @ U)
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", 12)
    hess = ca.triu(ca.hessian(sigma * cost + ca.dot(lam, cons), z)[0])
    return {
        "val": ca.Function("ocp_interval", [z, D, h], [cons, cost], ["z", "D", "h"],
                           ["cons", "cost"]),
        "grad": ca.Function("ocp_interval_grad", [z, D, h], [ca.gradient(cost, z)],
                            ["z", "D", "h"], ["grad"]),
        "jac": ca.Function("ocp_interval_jac", [z, D, h], [ca.jacobian(cons, z)],
                           ["z", "D", "h"], ["jac"]),
        "hess": ca.Function("ocp_interval_hess", [z, D, h, sigma, lam], [hess],
                            ["z", "D", "h", "sigma", "lam"], ["hess"]),
    }


@functools.cache
def _compiled_interval(M_bytes: bytes) -> dict:
    """:func:`_interval`'s functions generated to C and loaded (one library per metric, 1 MB of
    C; a quick build first, :func:`symse3.codegen.build`): the solve is three times faster than
    in CasADi's virtual machine, which serves, with a warning, where there is no C compiler."""
    functions = _interval(M_bytes)
    try:
        lib = codegen.build(list(functions.values()), "ocp_spline_interval", quick=True)
    except codegen.CompilerNotFound:
        warnings.warn("no C compiler: the spline problem runs in CasADi's virtual machine "
                      "(slower)", RuntimeWarning, stacklevel=4)
        return functions
    return {key: lib[f.name()] for key, f in functions.items()}


def _select(n_cols: int, cols) -> ca.DM:
    """The sparse 0/1 matrix S (len(cols) x n_cols) such that ``V @ S`` puts V's columns at
    positions ``cols`` (zeros elsewhere)."""
    cols = [int(c) for c in cols]
    return ca.DM(ca.Sparsity.triplet(len(cols), n_cols, list(range(len(cols))), cols), 1.0)


def _assemble(blocks: ca.MX, local: ca.Sparsity, rows: np.ndarray, cols: np.ndarray,
              shape, upper: bool = False) -> ca.MX:
    """The sparse global matrix that sums K local blocks.

    ``blocks`` are the mapped outputs (their nonzeros, block after block), each with sparsity
    ``local``; ``rows[i, k]`` / ``cols[j, k]`` give the global row / column of local row i / column
    j of block k (-1: not an unknown, dropped). With ``upper`` the entries are mirrored into the
    upper triangle (for the Lagrangian Hessian). Duplicates (shared node unknowns) add up.
    """
    K = rows.shape[1]
    li, lj = local.get_triplet()
    li, lj = np.asarray(li), np.asarray(lj)
    nnz = local.nnz()
    R, C = rows[li, :], cols[lj, :]                   # (nnz, K): global row/column of entries
    src = np.arange(nnz)[:, None] + nnz * np.arange(K)[None, :]
    ok = (R >= 0) & (C >= 0)
    R, C, src = R[ok], C[ok], src[ok]
    if upper:
        R, C = np.minimum(R, C), np.maximum(R, C)
    keys = C.astype(np.int64) * shape[0] + R
    uniq, pos = np.unique(keys, return_inverse=True)
    sp = ca.Sparsity.triplet(shape[0], shape[1], [int(r) for r in uniq % shape[0]],
                             [int(c) for c in uniq // shape[0]])
    S = ca.DM(ca.Sparsity.triplet(sp.nnz(), nnz * K, [int(p) for p in pos],
                                  [int(s) for s in src]), 1.0)
    return ca.MX(sp, S @ blocks.nz[:])


@dataclass
class _Problem:
    nlp: dict
    options: dict
    unpack: ca.Function
    n_seg: int
    N: int
    build_time: float = 0.0

    def __post_init__(self):
        # an IPOPT instance is not reentrant (a shared one crashes under threads), and its
        # stats() are those of its last call: one instance per thread
        self._solvers = PerThread(lambda: ca.nlpsol("acceleration_spline", "ipopt", self.nlp,
                                                    self.options))

    @property
    def solver(self) -> ca.Function:
        """This thread's IPOPT instance of the NLP."""
        return self._solvers.get()


@functools.cache
def _problem(n_seg: int, N: int, M_bytes: bytes, options: tuple = (),
             compiled: bool = True) -> _Problem:
    """The NLP for ``n_seg`` segments of N intervals each, built once and cached (its interval
    functions generated C, or, not ``compiled``, SX in CasADi's virtual machine).

    Parameters p = (X0, Xf, h_k for each interval, D_k for each interval). Variables w: the chart
    coordinates xi of the nodes that are not waypoints, the twists of the interior nodes, the
    accelerations A (two copies, left and right, at interior waypoints so that C^2 continuity is
    a result of the optimisation, not an assumption) and the Magnus steps Omega_k. Objective,
    constraints and their exact first and second derivatives are sums of per-interval blocks:
    one mapped function (generated C) evaluates the blocks, sparse 0/1 matrices scatter them
    into the global gradient, Jacobian and Lagrangian Hessian handed to IPOPT.
    """
    t0 = time.perf_counter()
    K = n_seg * N
    knots = np.arange(0, K + 1, N)
    free = np.setdiff1d(np.arange(K + 1), knots)
    inner_knots = knots[1:-1]
    n_a = K + 1 + len(inner_knots)      # A: one per node, a left copy at interior knots
    start_cols = np.arange(K)           # A at the start of interval k: node k (right value)
    end_cols = np.arange(1, K + 1)      # A at the end of interval k: node k+1 (left value)
    end_cols[inner_knots - 1] = K + 1 + np.arange(len(inner_knots))

    # global index of every local unknown (42 x K); -1 where it is data (knot chart, end twist)
    n_xi, n_X, n_A = 6 * len(free), 6 * (K - 1), 6 * n_a
    xi_index = -np.ones((6, K + 1), dtype=np.int64)
    xi_index[:, free] = np.arange(n_xi).reshape(len(free), 6).T
    X_index = -np.ones((6, K + 1), dtype=np.int64)
    X_index[:, 1:K] = n_xi + np.arange(n_X).reshape(K - 1, 6).T
    A_index = (n_xi + n_X + np.arange(n_A)).reshape(n_a, 6).T
    O_index = (n_xi + n_X + n_A + np.arange(6 * K)).reshape(K, 6).T
    idx = np.vstack([xi_index[:, :-1], xi_index[:, 1:], X_index[:, :-1], A_index[:, start_cols],
                     X_index[:, 1:], A_index[:, end_cols], O_index])
    n_w = n_xi + n_X + n_A + 6 * K
    con_index = np.arange(12 * K).reshape(K, 12).T

    w, p = ca.MX.sym("w", n_w), ca.MX.sym("p", 12 + 13 * K)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", 12 * K)
    X0, Xf, hs, Ds = p[:6], p[6:12], p[12:12 + K].T, ca.reshape(p[12 + K:], 12, K)
    XI = ca.reshape(w[:n_xi], 6, len(free))
    XX = ca.reshape(w[n_xi:n_xi + n_X], 6, K - 1)
    AA = ca.reshape(w[n_xi + n_X:n_xi + n_X + n_A], 6, n_a)
    OM = ca.reshape(w[n_xi + n_X + n_A:], 6, K)
    xi_all = XI @ _select(K + 1, free)
    X_all = (XX @ _select(K + 1, np.arange(1, K)) + X0 @ _select(K + 1, [0])
             + Xf @ _select(K + 1, [K]))
    A_start, A_end = AA @ _select(n_a, start_cols).T, AA @ _select(n_a, end_cols).T
    Z = ca.vertcat(xi_all[:, :-1], xi_all[:, 1:], X_all[:, :-1], A_start, X_all[:, 1:], A_end,
                   OM)

    F = _compiled_interval(M_bytes) if compiled else _interval(M_bytes)
    cons, cost = F["val"].map(K)(Z, Ds, hs)
    grad, jac = F["grad"].map(K)(Z, Ds, hs), F["jac"].map(K)(Z, Ds, hs)
    hess = F["hess"].map(K)(Z, Ds, hs, lam_f, ca.reshape(lam_g, 12, K))
    zero = np.zeros((1, K), dtype=np.int64)
    grad_f = _assemble(grad, F["grad"].sparsity_out(0), idx, zero, (n_w, 1))
    jac_g = _assemble(jac, F["jac"].sparsity_out(0), con_index, idx, (12 * K, n_w))
    hess_l = _assemble(hess, F["hess"].sparsity_out(0), idx, idx, (n_w, n_w), upper=True)

    f, g = ca.sum2(cost), ca.vec(cons)
    opts = {**_IPOPT, **dict(options)}
    opts["grad_f"] = ca.Function("grad_f", [w, p], [f, grad_f], ["x", "p"], ["f", "grad"])
    opts["jac_g"] = ca.Function("jac_g", [w, p], [g, jac_g], ["x", "p"], ["g", "jac"])
    opts["hess_lag"] = ca.Function("hess_lag", [w, p, lam_f, lam_g], [hess_l],
                                   ["x", "p", "lam_f", "lam_g"], ["hess"])
    unpack = ca.Function("unpack", [w, p], [xi_all, X_all, A_start, A_end],
                         ["w", "p"], ["xi", "X", "A_start", "A_end"])
    problem = _Problem({"x": w, "p": p, "f": f, "g": g}, opts, unpack, n_seg, N)
    problem.solver  # noqa: B018 (IPOPT's set-up is part of the build time)
    problem.build_time = time.perf_counter() - t0
    return problem
