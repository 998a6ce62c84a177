"""Stage-structured optimal control problems: derivative blocks, and the NLP they assemble into.

Every problem of :mod:`ocp` beyond the free-body spline has the multiple-shooting shape that
structure-exploiting solvers expect: variables ``w = (x_0, u_0, x_1, u_1, ..., x_N)``; per stage
k a cost ``l_k(x_k, u_k)``, dynamics ``x_{k+1} = f_k(x_k, u_k)`` and path constraints
``lo <= c_k(x_k, u_k) <= hi``; a terminal cost and constraints on ``x_N``. Constraint rows come
stage by stage, ``(gap_0, path_0, gap_1, path_1, ..., terminal)`` with ``gap = f - x_{k+1}``.

A :class:`Model` supplies, vectorised over the N stages (one column, or one block of columns,
per stage), the values and exact first and second derivatives of these functions. From them

* :func:`nlp` assembles the NLP and its gradient, Jacobian and Lagrangian Hessian for
  ``casadi.nlpsol`` (sparse 0/1 matrices scatter the blocks, as in :mod:`symse3.ocp.spline`), and
* :mod:`symse3.ocp.riccati` solves the Newton systems stage by stage.

:func:`sx_model` builds a Model from SX stage and terminal functions by automatic
differentiation; :mod:`symse3.ocp.robot` builds its own from compiled per-point functions.
"""

from __future__ import annotations

import abc
import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from symse3.ocp._kernels import kernel
from symse3.ocp.spline import _assemble as _scatter

#: The first-order stage blocks a Model returns (``nxu = nx + nu``): ``l`` (1, N) costs,
#: ``l_xu`` (nxu, N) their gradients, ``f`` (nx, N) dynamics, ``f_xu`` (nx, nxu N) their
#: Jacobians (one dense block per stage), ``c`` (ng, N) path constraints, ``c_xu`` (ng, nxu N).
#: The second-order block is ``H`` (nxu, nxu N): the Hessians of
#: ``sigma l + lam_f^T f + lam_c^T c``.
STAGE_BLOCKS = ("l", "l_xu", "f", "f_xu", "c", "c_xu")
#: The first-order terminal blocks: ``l``, ``l_x`` (nx,), ``c`` (nt,), ``c_x`` (nt, nx); the
#: second-order one is ``H`` (nx, nx).
TERMINAL_BLOCKS = ("l", "l_x", "c", "c_x")


@dataclass(frozen=True)
class Layout:
    """Sizes and global indices of a stage problem."""

    N: int
    nx: int
    nu: int
    ng: int     # path rows per stage
    nt: int     # terminal rows
    nps: int    # parameters per stage
    npt: int    # terminal parameters

    @property
    def nxu(self) -> int:
        return self.nx + self.nu

    @property
    def n_w(self) -> int:
        return self.N * self.nxu + self.nx

    @property
    def n_g(self) -> int:
        return self.N * (self.nx + self.ng) + self.nt

    @property
    def n_p(self) -> int:
        return self.N * self.nps + self.npt

    def x_index(self) -> np.ndarray:
        """(N + 1, nx): global index of every state component."""
        return (np.arange(self.N + 1) * self.nxu)[:, None] + np.arange(self.nx)[None, :]

    def u_index(self) -> np.ndarray:
        """(N, nu): global index of every control component."""
        return (np.arange(self.N) * self.nxu + self.nx)[:, None] + np.arange(self.nu)[None, :]

    def gap_rows(self) -> np.ndarray:
        """(N, nx): rows of the dynamics gaps."""
        return (np.arange(self.N) * (self.nx + self.ng))[:, None] + np.arange(self.nx)[None, :]

    def path_rows(self) -> np.ndarray:
        """(N, ng): rows of the path constraints."""
        return (np.arange(self.N) * (self.nx + self.ng) + self.nx)[:, None] + \
            np.arange(self.ng)[None, :]

    def terminal_rows(self) -> np.ndarray:
        return self.N * (self.nx + self.ng) + np.arange(self.nt)

    def pack(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """w from states (N + 1, nx) and controls (N, nu)."""
        w = np.empty(self.n_w)
        w[self.x_index()], w[self.u_index()] = x, u
        return w

    def unpack(self, w) -> tuple[np.ndarray, np.ndarray]:
        """States (N + 1, nx) and controls (N, nu) from w."""
        w = np.asarray(w, dtype=float).ravel()
        return w[self.x_index()], w[self.u_index()]

    def split_parameters(self, p):
        """(stage parameters (nps, N), terminal parameters) of p (an MX or a numpy vector)."""
        n = self.N * self.nps
        return ca.reshape(p[:n], self.nps, self.N), p[n:]


class Model(abc.ABC):
    """A stage problem's derivative blocks (module docstring), on MX arguments: the interface
    that :class:`SXModel` and the robot's model implement."""

    layout: Layout

    @abc.abstractmethod
    def stage(self, x, u, p) -> dict:
        """The :data:`STAGE_BLOCKS` of all stages: x, u (nx | nu, N), p (nps, N)."""

    def stage_values(self, x, u, p) -> dict:
        """``l``, ``f`` and ``c`` of all stages (a line search needs no derivatives; a model
        with cheaper values than :meth:`stage` overrides this)."""
        S = self.stage(x, u, p)
        return {k: S[k] for k in ("l", "f", "c")}

    @abc.abstractmethod
    def stage_hessian(self, x, u, p, lam_f, lam_c, sigma):
        """H (nxu, nxu N) of ``sigma l + lam_f^T f + lam_c^T c`` for multipliers lam_f
        (nx, N), lam_c (ng, N)."""

    @abc.abstractmethod
    def terminal(self, x, p) -> dict:
        """The :data:`TERMINAL_BLOCKS` at x_N."""

    @abc.abstractmethod
    def terminal_hessian(self, x, p, lam, sigma):
        """H (nx, nx) of ``sigma l + lam^T c`` at x_N."""


@dataclass(frozen=True)
class StageNLP:
    """The NLP ``{x, p, f, g}`` and its exact derivatives (nlpsol options ``grad_f``, ``jac_g``,
    ``hess_lag``) of a stage problem."""

    layout: Layout
    nlp: dict
    derivatives: dict


def nlp(model: Model) -> StageNLP:
    """The NLP of a stage problem, with its derivatives assembled from the model's blocks."""
    L = model.layout
    xi, ui = L.x_index(), L.u_index()
    idx = np.hstack([xi[:-1], ui]).T                          # (nxu, N): (x_k, u_k)
    w, p = ca.MX.sym("w", L.n_w), ca.MX.sym("p", L.n_p)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", L.n_g)
    X, U = ca.reshape(w[xi[:-1].ravel()], L.nx, L.N), ca.reshape(w[ui.ravel()], L.nu, L.N)
    Xn, xN = ca.reshape(w[xi[1:].ravel()], L.nx, L.N), w[xi[-1]]
    P, pt = L.split_parameters(p)
    S, T = model.stage(X, U, P), model.terminal(xN, pt)
    f = ca.sum2(S["l"]) + T["l"]
    g = ca.vertcat(ca.vec(ca.vertcat(S["f"] - Xn, S["c"])), T["c"])

    one, last = np.zeros((1, L.N), dtype=np.int64), xi[-1][:, None]
    gap_rows, shape, t_rows = L.gap_rows().T, (L.n_g, L.n_w), L.terminal_rows()[:, None]
    grad = (_assemble(*blocks(S["l_xu"], 1, L.N), idx, one, (L.n_w, 1))
            + _assemble(*blocks(T["l_x"], 1, 1), last, one[:, :1], (L.n_w, 1)))
    jac = (_assemble(*blocks(S["f_xu"], L.nxu, L.N), gap_rows, idx, shape)
           + _assemble(ca.MX(ca.DM(-np.ones(L.nx * L.N))), ca.Sparsity.diag(L.nx), gap_rows,
                       xi[1:].T, shape)
           + _assemble(*blocks(T["c_x"], L.nx, 1), t_rows, last, shape))
    if L.ng:
        jac += _assemble(*blocks(S["c_xu"], L.nxu, L.N), L.path_rows().T, idx, shape)
    lg = ca.reshape(lam_g[L.gap_rows().ravel()], L.nx, L.N)
    lc = ca.reshape(lam_g[L.path_rows().ravel()], L.ng, L.N)
    H = model.stage_hessian(X, U, P, lg, lc, lam_f)
    HN = model.terminal_hessian(xN, pt, lam_g[L.terminal_rows()], lam_f)
    hess = (_assemble(*blocks(H, L.nxu, L.N, upper=True), idx, idx, (L.n_w, L.n_w), upper=True)
            + _assemble(*blocks(HN, L.nx, 1, upper=True), last, last, (L.n_w, L.n_w),
                        upper=True))
    derivatives = {
        "grad_f": ca.Function("grad_f", [w, p], [f, grad], ["x", "p"], ["f", "grad"]),
        "jac_g": ca.Function("jac_g", [w, p], [g, jac], ["x", "p"], ["g", "jac"]),
        "hess_lag": ca.Function("hess_lag", [w, p, lam_f, lam_g], [hess],
                                ["x", "p", "lam_f", "lam_g"], ["hess"]),
    }
    return StageNLP(L, {"x": w, "p": p, "f": f, "g": g}, derivatives)


def _assemble(nonzeros, local: ca.Sparsity, rows, cols, shape, upper: bool = False):
    """:func:`symse3.ocp.spline._assemble` of block nonzeros; an all-zero block pattern gives an
    empty matrix."""
    if local.nnz() == 0:
        return ca.MX(*shape)
    return _scatter(nonzeros, local, rows, cols, shape, upper)


def blocks(M, width: int, K: int, upper: bool = False):
    """(nonzeros, local sparsity) of K side-by-side blocks of ``width`` columns with the same
    sparsity (the outputs of a mapped function), block after block, as :func:`_assemble` takes
    them; ``upper``: the upper triangles of square blocks."""
    local = ca.DM(M.sparsity(), 1)[:, :width]
    if upper:
        local = ca.triu(local)
    local = local.sparsity()
    full = ca.horzcat(*[ca.DM(local, 1)] * K).sparsity()
    return ca.project(M, full).nz[:], local


# ----------------------------------------------------------------------------- SX models


class SXModel(Model):
    """A Model from SX functions ``stage(x, u, p) -> (f, c, l)`` and
    ``terminal(x, p) -> (c, l)``, differentiated by CasADi and mapped over the stages.
    ``stage_hessian``: a function ``(x, u, p, lam_f, lam_c, sigma) -> H`` to use instead of
    CasADi's Hessian of the stage Lagrangian (e.g. one that applies the chain rule)."""

    def __init__(self, stage: ca.Function, terminal: ca.Function, layout: Layout,
                 stage_hessian: ca.Function | None = None):
        self.layout = L = layout
        x, u, p = ca.SX.sym("x", L.nx), ca.SX.sym("u", L.nu), ca.SX.sym("p", L.nps)
        lf, lc, sigma = ca.SX.sym("lf", L.nx), ca.SX.sym("lc", L.ng), ca.SX.sym("sigma")
        f, c, l = stage(x, u, p)
        xu = ca.vertcat(x, u)
        name = stage.name()
        self._stage = ca.Function(f"{name}_blocks", [x, u, p], [
            l, ca.gradient(l, xu), f, ca.jacobian(f, xu), c, ca.jacobian(c, xu)])
        lag = sigma * l + ca.dot(lf, f) + ca.dot(lc, c)
        self._stage_h = stage_hessian or ca.Function(
            f"{name}_hessian", [x, u, p, lf, lc, sigma], [ca.hessian(lag, xu)[0]])
        self._terminal, self._terminal_h = terminal_blocks(terminal, L.nx, L.npt, L.nt)

    def stage(self, x, u, p) -> dict:
        stage = kernel(self._stage).map(self.layout.N)
        return dict(zip(STAGE_BLOCKS, stage(x, u, p), strict=True))

    def stage_hessian(self, x, u, p, lam_f, lam_c, sigma):
        return kernel(self._stage_h).map(self.layout.N)(x, u, p, lam_f, lam_c, sigma)

    def terminal(self, x, p) -> dict:
        return dict(zip(TERMINAL_BLOCKS, self._terminal(x, p), strict=True))

    def terminal_hessian(self, x, p, lam, sigma):
        return self._terminal_h(x, p, lam, sigma)


def terminal_blocks(terminal: ca.Function, nx: int, npt: int, nt: int):
    """The first-order blocks ``(x, p) -> (l, l_x, c, c_x)`` and the Hessian
    ``(x, p, lam, sigma) -> H`` of an SX function ``terminal(x, p) -> (c, l)``."""
    x, p, lam, sigma = ca.SX.sym("x", nx), ca.SX.sym("p", npt), ca.SX.sym("lam", nt), \
        ca.SX.sym("sigma")
    c, l = terminal(x, p)
    name = terminal.name()
    return (ca.Function(f"{name}_blocks", [x, p], [l, ca.gradient(l, x), c, ca.jacobian(c, x)]),
            ca.Function(f"{name}_hessian", [x, p, lam, sigma],
                        [ca.hessian(sigma * l + ca.dot(lam, c), x)[0]]))


@functools.cache
def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the n-point Gauss-Legendre rule on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1) / 2, w / 2
