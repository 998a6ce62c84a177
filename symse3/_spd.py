"""Small dense symmetric positive-definite systems as straight-line SX code.

An unrolled Cholesky factorisation (no pivoting and no branches, so it generates C without jumps;
NaN where the matrix is not positive definite), for the weighted pseudoinverses of the
pull-backs (eqs. 20-21) and of the IK (eq. 26), and for the Riccati recursion of the OCP.
"""

from __future__ import annotations

import casadi as ca


def cholesky(A) -> tuple[list, list]:
    """``(L, 1 / diag L)`` of a small SPD SX matrix ``A = L L^T``; L as a list of rows."""
    n = A.shape[0]
    L = [[ca.SX(0)] * n for _ in range(n)]
    inv_diag = [ca.SX(0)] * n
    for j in range(n):
        L[j][j] = ca.sqrt(A[j, j] - sum((L[j][k] ** 2 for k in range(j)), ca.SX(0)))
        inv_diag[j] = 1 / L[j][j]
        for i in range(j + 1, n):
            L[i][j] = (A[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) \
                * inv_diag[j]
    return L, inv_diag


def solve(A, B):
    """``A^-1 B`` for a small SPD SX matrix A: L Y = B, then L^T X = Y."""
    n, m = A.shape[0], B.shape[1]
    L, inv_diag = cholesky(A)
    Y = [None] * n
    for i in range(n):
        Y[i] = (B[i, :] - sum((L[i][k] * Y[k] for k in range(i)), ca.SX.zeros(1, m))) \
            * inv_diag[i]
    X = [None] * n
    for i in reversed(range(n)):
        X[i] = (Y[i] - sum((L[k][i] * X[k] for k in range(i + 1, n)), ca.SX.zeros(1, m))) \
            * inv_diag[i]
    return ca.vertcat(*X)


def inverse_det(A):
    """``(A^-1, det A)`` of a small SPD SX matrix, as ``L^-T L^-1`` and ``prod(diag L)^2``."""
    n = A.shape[0]
    L, inv_diag = cholesky(A)
    Li = [[ca.SX(0)] * n for _ in range(n)]           # columns of L^-1, forward substitution
    for c in range(n):
        for i in range(c, n):
            rhs = (1.0 if i == c else 0.0) - sum((L[i][k] * Li[k][c] for k in range(c, i)),
                                                ca.SX(0))
            Li[i][c] = rhs * inv_diag[i]
    Linv = ca.vertcat(*[ca.horzcat(*row) for row in Li])
    det = 1
    for i in range(n):
        det = det * L[i][i] ** 2
    return Linv.T @ Linv, det
