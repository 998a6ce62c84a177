"""Newton steps of stage problems by a Riccati recursion, as generated C functions.

For the stage problems of :mod:`symse3.ocp._stages` the Newton (SQP) step is the
equality-constrained linear-quadratic problem

    min  sum_k 1/2 [dx; du]^T H_k [dx; du] + g_k^T [dx; du] + 1/2 dx_N^T H_N dx_N + g_N^T dx_N
    s.t. dx_{k+1} = A_k dx_k + B_k du_k + d_k,   C dx_N + c = 0,   dx_0[i] = 0 (i fixed),

with ``[A_k B_k] = f_xu``, ``d_k = f_k - x_{k+1}`` (the gaps) and the terminal constraints C, c.
It is solved stage by stage in O(N (nx + nu)^3), the structure that HPIPM, fatrop and acados
exploit:

* backward: the cost-to-go ``V_k(dx) = 1/2 dx^T P_k dx + (p_k + G_k nu)^T dx`` is propagated
  from ``P_N = H_N + rho C^T C``, ``p_N = g_N + rho C^T c``, ``G_N = C^T``, with the feedback
  ``du_k = K_k dx_k + k_k + Kn_k nu`` (Cholesky factorisation of ``R_k + B_k^T P_{k+1} B_k``).
  The terminal multiplier nu enters linearly; the term ``rho/2 |C dx_N + c|^2`` vanishes on the
  constraint, so it changes nothing but the convexity of the recursion along the constrained
  directions (an augmented Lagrangian);
* the free components of dx_0 minimise V_0; forward, ``dx_k = xi_k + Xi_k nu`` is affine in nu,
  and ``C (xi_N + Xi_N nu) + c = 0`` (nt x nt) gives nu;
* the multipliers of the dynamics are the cost-to-go gradients, ``lam_k = P_k dx_k + p_k +
  G_k nu`` (the gap of stage k - 1 into x_k), those of the terminal constraints nu.

:func:`factor_function` does all this and also returns the factorisation (the matrices that do
not depend on g, d, c). :func:`resolve_function` reuses it for new right-hand sides: a pass of
matrix-vector products only, a few per cent of the cost. With the matrices of a previous point
and the residuals of the current one (the gradient corrected by the change of the Jacobians
times the multipliers, so that its fixed point is the exact KKT point), this is the frozen
Newton (chord) iteration of real-time optimal control: linear convergence at a rate set by how
much the matrices changed.

The passes are ``mapaccum`` of small SX stage functions in which the structural zeros of
``[A B]`` are skipped, so the generated C is short loops whatever N.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from symse3 import _spd, codegen
from symse3.ocp._kernels import kernel

__all__ = ["factor_function", "resolve_function", "compiled", "FACTORS"]

#: Names of the factorisation outputs of :func:`factor_function` (inputs of the re-solve).
FACTORS = ("K", "Qi", "Pn", "Gn", "Xi", "Xiu", "P0i", "Si")


@functools.cache
def _cholesky_solve(n: int, m: int) -> ca.Function:
    """``(A, B) -> A^-1 B`` for a dense SPD n x n A by an unrolled Cholesky factorisation (NaN
    when A is not positive definite)."""
    A, B = ca.SX.sym("A", n, n), ca.SX.sym("B", n, m)
    return ca.Function(f"cholesky_solve_{n}_{m}", [A, B], [_spd.solve(A, B)])


def _split(F, nx):
    return F[:, :nx], F[:, nx:]


def _cost_to_go(acc, nx, nt):
    P = ca.reshape(acc[:nx * nx], nx, nx)
    return P, acc[nx * nx:nx * nx + nx], ca.reshape(acc[nx * nx + nx:], nx, nt)


def _backward_step(nx: int, nu: int, nt: int, F_sp: ca.Sparsity) -> ca.Function:
    """One backward step: (P, p, G) at k + 1 and stage k's data -> (P, p, G) at k and the
    feedback K, k, Kn, Quu^-1."""
    nxu = nx + nu
    acc = ca.SX.sym("acc", nx * nx + nx + nx * nt)
    H, g = ca.SX.sym("H", nxu, nxu), ca.SX.sym("g", nxu)
    F, d = ca.SX.sym("F", F_sp), ca.SX.sym("d", nx)
    P, p, G = _cost_to_go(acc, nx, nt)
    A, B = _split(F, nx)
    PA, PB = P @ A, P @ B
    Qxx, Qux, Quu = H[:nx, :nx] + A.T @ PA, H[nx:, :nx] + B.T @ PA, H[nx:, nx:] + B.T @ PB
    Pd = P @ d + p
    qx, qu = g[:nx] + A.T @ Pd, g[nx:] + B.T @ Pd
    Gx, Gu = A.T @ G, B.T @ G
    sol = _cholesky_solve(nu, nx + 1 + nt + nu)(Quu, ca.horzcat(Qux, qu, Gu, ca.SX.eye(nu)))
    K, k, Kn, Qi = -sol[:, :nx], -sol[:, nx], -sol[:, nx + 1:nx + 1 + nt], sol[:, nx + 1 + nt:]
    d_ = ca.densify
    out = d_(ca.vertcat(ca.vec(symmetric(Qxx + Qux.T @ K)), qx + Qux.T @ k,
                        ca.vec(Gx + Qux.T @ Kn)))
    return ca.Function("riccati_backward", [acc, H, g, F, d],
                       [out, d_(ca.vec(K)), d_(k), d_(ca.vec(Kn)), d_(ca.vec(Qi))])


def symmetric(S):
    """The symmetric matrix of the upper triangle of S: the lower triangle's expressions are
    never used, so the generated code computes only half of a symmetric product."""
    upper = ca.triu(S)
    return upper + ca.triu(S, False).T


def _forward_step(nx: int, nu: int, nt: int, F_sp: ca.Sparsity) -> ca.Function:
    """One forward step: (xi, Xi) at k -> at k + 1, and (xi_u, Xi_u) of du_k."""
    acc = ca.SX.sym("acc", nx + nx * nt)
    K, k, Kn = ca.SX.sym("K", nu * nx), ca.SX.sym("k", nu), ca.SX.sym("Kn", nu * nt)
    F, d = ca.SX.sym("F", F_sp), ca.SX.sym("d", nx)
    xi, Xi = acc[:nx], ca.reshape(acc[nx:], nx, nt)
    Km, Knm = ca.reshape(K, nu, nx), ca.reshape(Kn, nu, nt)
    xu, Xu = Km @ xi + k, Km @ Xi + Knm
    A, B = _split(F, nx)
    out = ca.densify(ca.vertcat(A @ xi + B @ xu + d, ca.vec(A @ Xi + B @ Xu)))
    return ca.Function("riccati_forward", [acc, K, k, Kn, F, d],
                       [out, ca.densify(xu), ca.densify(ca.vec(Xu))])


def _affine(n: int, nt: int) -> ca.Function:
    """``xi + Xi nu``: a step that is affine in the terminal multiplier."""
    xi, Xi, nu = ca.SX.sym("xi", n), ca.SX.sym("Xi", n * nt), ca.SX.sym("nu", nt)
    return ca.Function(f"riccati_affine_{n}", [xi, Xi, nu], [xi + ca.reshape(Xi, n, nt) @ nu])


def _gradient(nx: int, nt: int) -> ca.Function:
    """``lam = P dx + p + G nu``."""
    P, p, G = ca.SX.sym("P", nx * nx), ca.SX.sym("p", nx), ca.SX.sym("G", nx * nt)
    dx, nu = ca.SX.sym("dx", nx), ca.SX.sym("nu", nt)
    return ca.Function("riccati_gradient", [P, p, G, dx, nu],
                       [ca.reshape(P, nx, nx) @ dx + p + ca.reshape(G, nx, nt) @ nu])


@functools.cache
def _small_solve(n: int, m: int) -> ca.Function:
    A, B = ca.SX.sym("A", n, n), ca.SX.sym("B", n, m)
    return ca.Function(f"qr_solve_{n}_{m}", [A, B], [ca.solve(A, B)])


def _inputs(nx, nu, nt, N, F_sp):
    """The symbols of the right-hand side and of the problem data."""
    nxu = nx + nu
    F = ca.MX.sym("F", ca.horzcat(*[ca.DM(F_sp, 1)] * N).sparsity())
    return {"g": ca.MX.sym("g", nxu, N), "F": F, "d": ca.MX.sym("d", nx, N),
            "gN": ca.MX.sym("gN", nx), "C": ca.MX.sym("C", nt, nx), "c": ca.MX.sym("c", nt),
            "free": ca.MX.sym("free", nx), "rho": ca.MX.sym("rho")}


def _finish(nx, nu, nt, N, xi, Xi, xu, Xu, nu_, P, p, G):
    """dx, du and the multipliers from the nu-affine paths (all nodes / stages)."""
    dx = kernel(_affine(nx, nt)).map(N + 1)(xi, Xi, nu_)
    du = kernel(_affine(nu, nt)).map(N)(xu, Xu, nu_)
    lam = kernel(_gradient(nx, nt)).map(N)(P[:, 1:], p[:, 1:], G[:, 1:], dx[:, 1:], nu_)
    return dx, du, lam


def _columns(N, width):
    """Column indices of N blocks of ``width`` in reverse stage order."""
    return [j for k in range(N - 1, -1, -1) for j in range(k * width, (k + 1) * width)]


def _factor_function(nx: int, nu: int, nt: int, N: int, F_key: str) -> ca.Function:
    F_sp = ca.Sparsity.deserialize(F_key)
    nxu = nx + nu
    a = _inputs(nx, nu, nt, N, F_sp)
    H, HN = ca.MX.sym("H", nxu, nxu * N), ca.MX.sym("HN", nx, nx)
    C, c, rho, free = a["C"], a["c"], a["rho"], a["free"]
    back = list(range(N - 1, -1, -1))
    acc0 = ca.vertcat(ca.vec(HN + rho * C.T @ C), a["gN"] + rho * C.T @ c, ca.vec(C.T))
    backward = kernel(_backward_step(nx, nu, nt, F_sp)).mapaccum("riccati_backward_pass", N)
    accs, K, k, Kn, Qi = backward(
        acc0, H[:, _columns(N, nxu)], a["g"][:, back], a["F"][:, _columns(N, nxu)],
        a["d"][:, back])
    # back to stage order: accs[:, i] is the cost-to-go at node N - 1 - i
    K, k, Kn, Qi = K[:, back], k[:, back], Kn[:, back], Qi[:, back]
    nodes = ca.horzcat(accs[:, back], acc0)                     # cost-to-go at nodes 0..N
    P, p, G = nodes[:nx * nx, :], nodes[nx * nx:nx * nx + nx, :], nodes[nx * nx + nx:, :]
    P0, p0, G0 = _cost_to_go(nodes[:, 0], nx, nt)
    # the free components of dx_0 minimise V_0, the fixed ones stay 0
    Pm = ca.diag(free) @ P0 @ ca.diag(free) + ca.diag(1 - free)
    P0i = _cholesky_solve(nx, nx)(Pm, ca.MX.eye(nx))      # once per step: no kernel
    start = -P0i @ ca.diag(free) @ ca.horzcat(p0, G0)
    acc = ca.vertcat(start[:, 0], ca.vec(start[:, 1:]))
    fwd, xu, Xu = kernel(_forward_step(nx, nu, nt, F_sp)).mapaccum("riccati_forward_pass", N)(
        acc, K, k, Kn, a["F"], a["d"])
    paths = ca.horzcat(acc, fwd)                                 # (nx + nx nt, N + 1)
    xi, Xi = paths[:nx, :], paths[nx:, :]
    CXi = C @ ca.reshape(Xi[:, N], nx, nt)
    Si = _small_solve(nt, nt)(CXi, ca.MX.eye(nt))
    nu_ = -Si @ (C @ xi[:, N] + c)
    dx, du, lam = _finish(nx, nu, nt, N, xi, Xi, xu, Xu, nu_, P, p, G)
    names = ["H", "g", "F", "d", "HN", "gN", "C", "c", "free", "rho"]
    ins = [H, a["g"], a["F"], a["d"], HN, a["gN"], C, c, free, rho]
    outs = [dx, du, lam, nu_, K, Qi, P, G, Xi, Xu, P0i, Si]
    return ca.Function(f"riccati_factor_{nx}_{nu}_{nt}_{N}", ins, outs, names,
                       ["dx", "du", "lam", "nu", *FACTORS])


def _vector_backward(nx: int, nu: int, F_sp: ca.Sparsity) -> ca.Function:
    """The backward pass for a new right-hand side: p at k + 1 -> p and k_k at k."""
    p, g, d = ca.SX.sym("p", nx), ca.SX.sym("g", nx + nu), ca.SX.sym("d", nx)
    F, P = ca.SX.sym("F", F_sp), ca.SX.sym("P", nx * nx)
    K, Qi = ca.SX.sym("K", nu * nx), ca.SX.sym("Qi", nu * nu)
    A, B = _split(F, nx)
    Pd = ca.reshape(P, nx, nx) @ d + p
    qx, qu = g[:nx] + A.T @ Pd, g[nx:] + B.T @ Pd
    return ca.Function("riccati_vector_backward", [p, g, d, F, P, K, Qi],
                       [ca.densify(qx + ca.reshape(K, nu, nx).T @ qu),
                        ca.densify(-ca.reshape(Qi, nu, nu) @ qu)])


def _vector_forward(nx: int, nu: int, F_sp: ca.Sparsity) -> ca.Function:
    xi, K, k = ca.SX.sym("xi", nx), ca.SX.sym("K", nu * nx), ca.SX.sym("k", nu)
    F, d = ca.SX.sym("F", F_sp), ca.SX.sym("d", nx)
    A, B = _split(F, nx)
    xu = ca.reshape(K, nu, nx) @ xi + k
    return ca.Function("riccati_vector_forward", [xi, K, k, F, d],
                       [ca.densify(A @ xi + B @ xu + d), ca.densify(xu)])


def _resolve_function(nx: int, nu: int, nt: int, N: int, F_key: str) -> ca.Function:
    F_sp = ca.Sparsity.deserialize(F_key)
    nxu = nx + nu
    a = _inputs(nx, nu, nt, N, F_sp)
    f = {name: ca.MX.sym(name, *shape) for name, shape in (
        ("K", (nu * nx, N)), ("Qi", (nu * nu, N)), ("Pn", (nx * nx, N + 1)),
        ("Gn", (nx * nt, N + 1)), ("Xi", (nx * nt, N + 1)), ("Xiu", (nu * nt, N)),
        ("P0i", (nx, nx)), ("Si", (nt, nt)))}
    C, c, rho, free = a["C"], a["c"], a["rho"], a["free"]
    back = list(range(N - 1, -1, -1))
    pN = a["gN"] + rho * C.T @ c
    ps, ks = kernel(_vector_backward(nx, nu, F_sp)).mapaccum("riccati_vector_backward_pass", N)(
        pN, a["g"][:, back], a["d"][:, back], a["F"][:, _columns(N, nxu)],
        f["Pn"][:, [b + 1 for b in back]], f["K"][:, back], f["Qi"][:, back])
    p = ca.horzcat(ps[:, back], pN)
    ks = ks[:, back]
    xi0 = -f["P0i"] @ (free * p[:, 0])
    fwd, xu = kernel(_vector_forward(nx, nu, F_sp)).mapaccum("riccati_vector_forward_pass", N)(
        xi0, f["K"], ks, a["F"], a["d"])
    xi = ca.horzcat(xi0, fwd)
    nu_ = -f["Si"] @ (C @ xi[:, N] + c)
    dx, du, lam = _finish(nx, nu, nt, N, xi, f["Xi"], xu, f["Xiu"], nu_, f["Pn"], p, f["Gn"])
    names = ["g", "F", "d", "gN", "C", "c", "free", "rho", *FACTORS]
    ins = [a["g"], a["F"], a["d"], a["gN"], C, c, free, rho, *[f[n] for n in FACTORS]]
    return ca.Function(f"riccati_resolve_{nx}_{nu}_{nt}_{N}", ins, [dx, du, lam, nu_], names,
                       ["dx", "du", "lam", "nu"])


def _key(nx, nu, F_sparsity) -> str:
    F_sp = ca.Sparsity.dense(nx, nx + nu) if F_sparsity is None else F_sparsity
    return F_sp.serialize()


def factor_function(nx: int, nu: int, nt: int, N: int, F_sparsity=None) -> ca.Function:
    """The Newton step of the module docstring and its factorisation, one casadi.Function::

        factor(H, g, F, d, HN, gN, C, c, free, rho) -> (dx, du, lam, nu, *FACTORS)

    H (nxu, nxu N) and g (nxu, N) the stage Hessians and gradients, F (nx, nxu N) = [A_k B_k]
    (each block with the sparsity ``F_sparsity``, default dense), d (nx, N) the gaps, HN
    (nx, nx), gN (nx), C (nt, nx), c (nt) the terminal blocks, free (nx) 1 for the components
    of x_0 that may move, 0 for fixed ones, rho > 0 the weight of the augmented term. Returns
    dx (nx, N + 1), du (nu, N), lam (nx, N) the multipliers of the gaps, nu (nt), and the
    factorisation (:data:`FACTORS`) for :func:`resolve_function`.
    """
    return _factor_function(nx, nu, nt, N, _key(nx, nu, F_sparsity))


def resolve_function(nx: int, nu: int, nt: int, N: int, F_sparsity=None) -> ca.Function:
    """The step for a new right-hand side with the factorisation of :func:`factor_function`::

        resolve(g, F, d, gN, C, c, free, rho, *FACTORS) -> (dx, du, lam, nu)

    (F, C, free, rho: those of the factorisation)."""
    return _resolve_function(nx, nu, nt, N, _key(nx, nu, F_sparsity))


def compiled(functions: list[ca.Function], name: str) -> list:
    """The functions generated to C in one library (cached on disk by content) and called with
    numpy arrays (:class:`symse3.codegen.CFunction`: dense inputs and outputs); without a C
    compiler, CasADi's virtual machine with numpy outputs."""
    try:
        lib = codegen.build(functions, name)
    except codegen.CompilerNotFound:
        return [_numpy_outputs(f) for f in functions]
    return [codegen.CFunction(lib.library, f) for f in functions]


def _numpy_outputs(f: ca.Function):
    def call(*args):
        return [np.array(v) for v in f(*args)]
    call.function = f
    return call
