"""Symbolic rigid-body algorithms on a serial chain, in CasADi SX, with body twists (omega, v).

The model is data (``chain.Chain``), each algorithm a function of it and of SX joint vectors
(Featherstone's style, "Rigid Body Dynamics Algorithms", 2008, written with our spatial algebra
of eq. 3). Body i moves relative to body i-1 by ``h_i = X_i exp(S_i q_i)`` (``X_i`` the constant
joint placement, ``S_i`` the joint screw); ``Ad(h_i^-1)`` maps the parent's body twist into body
i's, its transpose maps body i's wrench back to the parent. With twists (omega, v):

* velocity  ``V_i = Ad(h_i^-1) V_{i-1} + S_i dq_i``,
* acceleration ``A_i = Ad(h_i^-1) A_{i-1} + S_i ddq_i + ad(V_i) S_i dq_i``,
* Newton-Euler wrench (torque, force) ``F_i = I_i A_i - coad(V_i) I_i V_i`` (the Euler-Poincare
  equations of body i, eq. 11, with ``coad = ad^T``).

Gravity enters as the base acceleration ``A_0 = (0, -g)``. Each joint's armature (reflected motor
inertia) adds ``armature_i ddq_i`` to its torque, i.e. ``M += diag(armature)``, as in Pinocchio.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3 import se3, so3
from symse3.robot.chain import Chain, Joint

__all__ = ["joint_poses", "fk", "link_poses", "jacobian", "jacobian_dot_times_qdot", "rnea",
           "crba", "aba", "kinetic_energy", "potential_energy", "friction_torque",
           "FRICTION_SPEED"]

#: The speed (rad/s or m/s) over which the smooth Coulomb friction of :func:`friction_torque`
#: turns: ``tanh(dq / FRICTION_SPEED)`` is 0.76 of the full friction at it, 0.9999 at five times.
FRICTION_SPEED = 1e-2


def _dm(a) -> ca.DM:
    """A constant as a sparse DM: exact zeros stay structural, so products with them vanish."""
    return ca.sparsify(ca.DM(np.asarray(a, dtype=float)))


def _pose(R, p):
    return ca.vertcat(ca.horzcat(R, p), ca.DM([[0, 0, 0, 1]]))


def _joint_motion(joint: Joint, qi):
    """``exp(S q)``: a rotation about the axis through the joint origin, or a translation."""
    if joint.kind == "revolute":
        K = _dm(so3.hat(joint.axis))
        R = ca.DM.eye(3) + ca.sin(qi) * K + (1 - ca.cos(qi)) * (K @ K)
        return _pose(R, ca.DM.zeros(3, 1))
    return _pose(ca.DM.eye(3), _dm(joint.axis) * qi)


def _compose(g, h):
    return _pose(g[:3, :3] @ h[:3, :3], g[:3, :3] @ h[:3, 3] + g[:3, 3])


def _inv(g):
    R, p = g[:3, :3], g[:3, 3]
    return _pose(R.T, -R.T @ p)


def _Ad(g):
    """``se3.Ad`` of a pose, kept symbolic (SX) even when the pose is a constant."""
    return se3.Ad(ca.SX(g))


def joint_poses(chain: Chain, q) -> list:
    """``h_i = X_i exp(S_i q_i)``: the pose of body i in body i-1, for every joint (the
    product-of-exponentials factors of the forward kinematics, eq. 23)."""
    return [_compose(_dm(j.placement), _joint_motion(j, q[i])) for i, j in enumerate(chain.joints)]


def _transforms(hs) -> list:
    """``Ad(h_i^-1)``: parent body twist -> body i twist (transpose: wrench, body i -> parent)."""
    return [_Ad(_inv(h)) for h in hs]


def link_poses(chain: Chain, q) -> list:
    """The world poses of the bodies (joint frames after their motion), root first (the
    partial products of eq. 23)."""
    out, g = [], ca.DM.eye(4)
    for h in joint_poses(chain, q):
        g = _compose(g, h)
        out.append(g)
    return out


def fk(chain: Chain, q):
    """The 4x4 world pose of the tip frame, the forward kinematics map rho(q) of eq. (23): the
    product ``prod_i X_i exp(S_i q_i)`` along the chain, times the tip placement."""
    hs = joint_poses(chain, q)[: chain.tip_joint + 1]
    g = ca.DM.eye(4)
    for h in hs:
        g = _compose(g, h)
    return _compose(g, _dm(chain.tip_placement))


def jacobian(chain: Chain, q):
    """The 6 x n body Jacobian of the tip, rows (omega, v): ``g^-1 gdot = J(q) qdot`` (Section
    4.2; the J of eqs. 20, 21, 26).

    Column k is joint k's screw seen from the tip, ``Ad(g_tip^-1 g_k) S_k``; joints beyond the
    tip's body give zero columns.
    """
    hs = joint_poses(chain, q)
    cols = [ca.DM.zeros(6, 1)] * chain.n
    G = _inv(_dm(chain.tip_placement))  # g_tip^-1 g_k for k = tip joint
    for k in range(chain.tip_joint, -1, -1):
        cols[k] = _Ad(G) @ _dm(chain.joints[k].screw)
        G = _compose(G, _inv(hs[k]))
    return ca.horzcat(*cols)


def _velocities(chain: Chain, q, dq, ddq, a0):
    """Forward pass: body twists V_i, accelerations A_i (base acceleration a0) and transforms."""
    hs = joint_poses(chain, q)
    Xs = _transforms(hs)
    V, A = ca.SX.zeros(6, 1), a0
    Vs, As = [], []
    for i, j in enumerate(chain.joints):
        S = _dm(j.screw)
        V = Xs[i] @ V + S * dq[i]
        A = Xs[i] @ A + S * ddq[i] + se3.ad(V) @ S * dq[i]
        Vs.append(V)
        As.append(A)
    return Xs, Vs, As


def _gravity_acceleration(chain: Chain, gravity: bool):
    g = chain.gravity if gravity else np.zeros(3)
    return ca.SX(_dm(np.concatenate([np.zeros(3), -g])))


def jacobian_dot_times_qdot(chain: Chain, q, dq):
    """``d/dt(J(q)) qdot``: the tip's body acceleration ``d/dt(g^-1 gdot)`` at ``ddq = 0``
    (the velocity-product term of the pull-back of Section 4.2).

    The derivative of the body twist is the spatial acceleration in body coordinates (not the
    classical acceleration, which adds ``(0, omega x v)``), so ``Xdot = J ddq + Jdot qdot``.
    """
    if chain.tip_joint < 0:
        return ca.SX.zeros(6, 1)
    _, _, As = _velocities(chain, q, dq, ca.SX.zeros(chain.n, 1), ca.SX.zeros(6, 1))
    return _Ad(_inv(_dm(chain.tip_placement))) @ As[chain.tip_joint]


def rnea(chain: Chain, q, dq, ddq, gravity: bool = True):
    """Recursive Newton-Euler inverse dynamics ``tau = M(q) ddq + C(q, dq) dq + g(q)`` (eq. 22).

    Forward pass: body twists and accelerations; backward pass: body wrenches
    ``F_i = I_i A_i - coad(V_i) I_i V_i`` summed towards the root, ``tau_i = S_i^T F_i``.
    """
    Xs, Vs, As = _velocities(chain, q, dq, ddq, _gravity_acceleration(chain, gravity))
    Fs = [_dm(j.inertia) @ As[i] - se3.coad(Vs[i]) @ (_dm(j.inertia) @ Vs[i])
          for i, j in enumerate(chain.joints)]
    tau = [None] * chain.n
    for i in range(chain.n - 1, -1, -1):
        j = chain.joints[i]
        tau[i] = _dm(j.screw).T @ Fs[i] + j.armature * ddq[i]
        if i > 0:
            Fs[i - 1] = Fs[i - 1] + Xs[i].T @ Fs[i]
    return ca.vertcat(*tau)


def _symmetric(Mat):
    """The symmetric matrix with the upper triangle of Mat (the lower one is never computed)."""
    n = Mat.shape[0]
    rows = [[Mat[min(r, c), max(r, c)] for c in range(n)] for r in range(n)]
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


def crba(chain: Chain, q):
    """The joint-space mass matrix M(q) by the composite-rigid-body algorithm (eq. 22's M).

    Composite inertias ``Ic_{i-1} += Ad(h_i^-1)^T Ic_i Ad(h_i^-1)``; ``M_ii = S_i^T Ic_i S_i``
    plus the armature, and the wrench ``Ic_i S_i`` carried towards the root gives row i.
    """
    n = chain.n
    Xs = _transforms(joint_poses(chain, q))
    Ic = [_dm(j.inertia) for j in chain.joints]
    for i in range(n - 1, 0, -1):
        Ic[i - 1] = Ic[i - 1] + _symmetric(Xs[i].T @ Ic[i] @ Xs[i])
    M = ca.SX.zeros(n, n)
    for i in range(n):
        F = Ic[i] @ _dm(chain.joints[i].screw)
        M[i, i] = _dm(chain.joints[i].screw).T @ F + chain.joints[i].armature
        for k in range(i - 1, -1, -1):
            F = Xs[k + 1].T @ F
            M[k, i] = _dm(chain.joints[k].screw).T @ F
            M[i, k] = M[k, i]
    return M


def aba(chain: Chain, q, dq, tau, gravity: bool = True):
    """Forward dynamics ``ddq = M(q)^-1 (tau - C(q, dq) dq - g(q))`` by Featherstone's
    articulated-body algorithm (O(n), no mass matrix; eq. 22 solved for the acceleration).

    Three passes: (1) body twists, velocity-product accelerations ``c_i = ad(V_i) S_i dq_i`` and
    bias wrenches ``-coad(V_i) I_i V_i``; (2) articulated inertias and bias wrenches from the tip
    to the root, with ``D_i = S_i^T IA_i S_i + armature_i``; (3) accelerations from the root.
    """
    n = chain.n
    Xs = _transforms(joint_poses(chain, q))
    S = [_dm(j.screw) for j in chain.joints]
    V = ca.SX.zeros(6, 1)
    c, IA, pA = [], [], []
    for i, j in enumerate(chain.joints):
        V = Xs[i] @ V + S[i] * dq[i]
        c.append(se3.ad(V) @ S[i] * dq[i])
        I = _dm(j.inertia)
        IA.append(I)
        pA.append(-se3.coad(V) @ (I @ V))
    U, Dinv, u = [None] * n, [None] * n, [None] * n
    for i in range(n - 1, -1, -1):
        U[i] = IA[i] @ S[i]
        Dinv[i] = 1 / (S[i].T @ U[i] + chain.joints[i].armature)
        u[i] = tau[i] - S[i].T @ pA[i]
        if i > 0:
            Ia = _symmetric(IA[i] - (U[i] * Dinv[i]) @ U[i].T)
            pa = pA[i] + Ia @ c[i] + U[i] * (u[i] * Dinv[i])
            IA[i - 1] = IA[i - 1] + _symmetric(Xs[i].T @ Ia @ Xs[i])
            pA[i - 1] = pA[i - 1] + Xs[i].T @ pa
    A = _gravity_acceleration(chain, gravity)
    ddq = [None] * n
    for i in range(n):
        A = Xs[i] @ A + c[i]
        ddq[i] = (u[i] - U[i].T @ A) * Dinv[i]
        A = A + S[i] * ddq[i]
    return ca.vertcat(*ddq)


def kinetic_energy(chain: Chain, q, dq):
    """``T = sum_i V_i^T I_i V_i / 2 + sum_i armature_i dq_i^2 / 2`` (= dq^T M dq / 2, the
    kinetic energy of the metric M(q) of Section 5)."""
    _, Vs, _ = _velocities(chain, q, dq, ca.SX.zeros(chain.n, 1), ca.SX.zeros(6, 1))
    T = 0
    for i, j in enumerate(chain.joints):
        T = T + 0.5 * Vs[i].T @ _dm(j.inertia) @ Vs[i] + 0.5 * j.armature * dq[i] ** 2
    return T


def potential_energy(chain: Chain, q):
    """``U = -sum_i m_i g . c_i(q)`` with c_i the world position of body i's centre of mass
    (its gradient is the gravity torque of eq. 22)."""
    U = 0
    for g, j in zip(link_poses(chain, q), chain.joints, strict=True):
        c = g[:3, :3] @ _dm(j.com) + g[:3, 3]
        U = U - j.mass * (_dm(chain.gravity).T @ c)
    return U


def friction_torque(chain: Chain, dq):
    """The joint friction torque ``-b dq - Tc tanh(dq / v_s)``: viscous damping b and Coulomb
    friction Tc per joint (``Joint.damping``, ``Joint.friction``; a URDF's ``<dynamics damping
    friction>``), the sign function of the Coulomb term smoothed over :data:`FRICTION_SPEED`
    (the plant's ODE stays smooth; MuJoCo's ``frictionloss`` is the same force as a soft
    constraint instead). Not part of eq. (22): the paper's setting is frictionless."""
    b = ca.DM([j.damping for j in chain.joints])
    c = ca.DM([j.friction for j in chain.joints])
    return -b * dq - c * ca.tanh(dq / FRICTION_SPEED)
