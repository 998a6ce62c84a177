"""The workspace controller of Prop. 3 (symse3.control) on the fully actuated unit-inertia body.

Plant (M = I, docs/conventions.md): ``gdot = g X``, ``Xdot = coad(X) X + f``,
``f = f_FF + f_PD``.
The closed loop is integrated with RKMK4 (classical RK4 on ``(Theta, X)``, ``Theta' =
J_r(Theta)^-1 X``, reconstruction ``g exp(Theta)``), one ``casadi.Function`` per step, a whole run
by ``mapaccum`` (and ``map`` over initial conditions).

Independent references: the Koszul formula for the Levi-Civita connection (built from matrix
commutators only, not from the ad/coad matrices), CasADi AD and finite differences for the time
derivatives, Floquet multipliers of the linearised error dynamics for the convergence rate, and
the closed-form eigenvalues of ``s'' + K_D s' + K s = 0`` for a stationary reference.
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
import pytest
from _rkmk import rkmk4
from hypothesis import given, settings
from hypothesis import strategies as st

from symse3 import control, se3, so3

# anisotropic gains: the slowest mode (translation axis 1: s'' + 4 s' + s = 0, rate 2 - sqrt 3)
# is well separated from the next one (rate 0.655), so the measured rate is unambiguous.
K1 = np.diag([3.0, 4.0, 6.0])
K2 = np.diag([1.0, 4.0, 5.0])
KD = np.diag([4.0, 5.0, 6.0, 4.0, 5.0, 6.0])
GAINS = (K1, K2, KD)

PERIOD = 2 * np.pi  # the body twist of the analytic reference is 2 pi-periodic
XI1 = np.array([0.4, -0.3, 0.6, 0.5, 0.2, -0.1])
XI2 = np.array([0.8, 0.5, -0.4, -0.3, 0.6, 0.2])
G0 = se3.exp(np.array([0.3, -0.2, 0.5, 0.1, 0.4, -0.3]))


# ---------------------------------------------------------------------------------------------
# references, plant, integrator
# ---------------------------------------------------------------------------------------------

def _twist_of(pose, t):
    """Body twist vee(g^-1 dg/dt) of a pose expression in t, by AD."""
    dg = ca.reshape(ca.jacobian(ca.vec(pose), t), 4, 4)
    return se3.vee(se3.inv(pose) @ dg)


@functools.cache
def analytic_reference() -> ca.Function:
    """t -> (gr, Xr, dXr) of gr(t) = g0 exp(t xi1) exp(sin(t) xi2); Xr, dXr exact by AD."""
    t = ca.SX.sym("t")
    gr = ca.DM(G0) @ se3.exp(t * ca.DM(XI1)) @ se3.exp(ca.sin(t) * ca.DM(XI2))
    Xr = _twist_of(gr, t)
    return ca.Function("ref", [t], [gr, Xr, ca.jacobian(Xr, t)])


@functools.cache
def stationary_reference() -> ca.Function:
    t = ca.SX.sym("t")
    return ca.Function("ref0", [t], [ca.DM(G0) + 0 * t, ca.DM.zeros(6), ca.DM.zeros(6)])


def _paper_eq11_wrench(g, X, gr, Xr, dXr, k1, k2, kd):
    """f_FF + f_PD with ad* read as the *label* of eq. (11), ad* = -ad^T (a slip)."""
    Yr = se3.Ad(se3.inv(control.group_error(g, gr))) @ Xr
    ff = (-0.5 * (se3.ad(X) @ Yr - se3.coad(X) @ Yr - se3.coad(Yr) @ X)
          + se3.Ad(se3.inv(control.group_error(g, gr))) @ dXr)
    return ff + control.workspace_feedback(g, X, gr, Xr, k1, k2, kd)


def _paper_eq19_eta(g, gr, k1, k2):
    """eta as printed in eq. (19) and its proof: [(skew(K1 Re)^T)^vee ; R_r^T K2 p_e], with
    skew(A) = A - A^T."""
    e = control.group_error(g, gr)
    Re, pe, Rr = e[:3, :3], e[:3, 3], gr[:3, :3]
    A = (k1 @ Re - (k1 @ Re).T).T
    return ca.vertcat(ca.vertcat(A[2, 1], A[0, 2], A[1, 0]), Rr.T @ (k2 @ pe))


def _paper_eq19_wrench(g, X, gr, Xr, dXr, k1, k2, kd):
    """f_FF - eta_printed - K_D X_e: eq. (19) read literally."""
    return (control.workspace_feedforward(g, X, gr, Xr, dXr) - _paper_eq19_eta(g, gr, k1, k2)
            - kd @ control.velocity_error(g, X, gr, Xr))


WRENCHES = {"design": control.workspace_wrench, "eq11_label": _paper_eq11_wrench,
            "eq19_printed": _paper_eq19_wrench}


def _syms():
    return ca.SX.sym("K1", 3, 3), ca.SX.sym("K2", 3, 3), ca.SX.sym("KD", 6, 6)


def _plant_rhs(ref, wrench, g, X, t, gains):
    """Xdot = coad(X) X + f (Euler-Poincare, M = I, docs/conventions.md)."""
    gr, Xr, dXr = ref(t)
    return se3.coad(X) @ X + wrench(g, X, gr, Xr, dXr, *gains)


@functools.cache
def step_function(ref: ca.Function, dt: float, wrench: str = "design") -> ca.Function:
    """One RKMK4 step (x, t, K1, K2, KD) -> x_next of the closed loop; x = (vec(g), X)."""
    x, t = ca.SX.sym("x", 22), ca.SX.sym("t")
    gains = _syms()
    g, X = ca.reshape(x[:16], 4, 4), x[16:]

    def F(theta, V, tt):
        return se3.right_jacobian_inv(theta) @ V, _plant_rhs(
            ref, WRENCHES[wrench], g @ se3.exp(theta), V, tt, gains)

    theta, Xn = rkmk4(F, X, t, dt)
    return ca.Function("step", [x, t, *gains], [ca.vertcat(ca.vec(g @ se3.exp(theta)), Xn)])


@functools.cache
def error_function(ref: ca.Function) -> ca.Function:
    """(x, t, K1, K2) -> (log gamma_e, X_e, V)."""
    x, t = ca.SX.sym("x", 22), ca.SX.sym("t")
    k1, k2, _ = _syms()
    g, X = ca.reshape(x[:16], 4, 4), x[16:]
    gr, Xr, _ = ref(t)
    return ca.Function("err", [x, t, k1, k2], [
        ca.vertcat(se3.log(control.group_error(g, gr)), control.velocity_error(g, X, gr, Xr)),
        control.lyapunov_function(g, X, gr, Xr, k1, k2)])


def simulate(ref, x0, dt, n, gains=GAINS, wrench="design"):
    """Closed loop from the columns of x0 (22 x m): times (n,), errors (m, 12, n), V (m, n)."""
    x0 = np.atleast_2d(np.asarray(x0, dtype=float).T).T
    m = x0.shape[1]
    ts = dt * np.arange(n).reshape(1, -1)
    run = step_function(ref, dt, wrench).mapaccum("run", n).map(m)
    xs = np.array(run(x0, ts, *gains))                       # 22 x (m n)
    err = error_function(ref).map(n * m)
    E, V = err(xs, np.tile(ts + dt, m), *gains[:2])
    E = np.array(E).reshape(12, m, n).transpose(1, 0, 2)
    return (ts.ravel() + dt), E, np.array(V).reshape(m, n), xs


def initial_state(ref, ge0, Xe0=None):
    """State at t = 0 with group error ge0 and velocity error Xe0 (default: X(0) = Xr(0))."""
    gr0, Xr0, _ = (np.array(v) for v in ref(0.0))
    g = gr0 @ ge0
    X = Xr0.ravel() if Xe0 is None else control.transported_reference(g, gr0, Xr0) + Xe0
    return np.concatenate([g.ravel(order="F"), X])


def large_errors(m, angle_deg=170.0, dist=0.5, seed=3):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(m):
        a, b = rng.normal(size=3), rng.normal(size=3)
        out.append(se3.pose(so3.exp(np.deg2rad(angle_deg) * a / np.linalg.norm(a)),
                            dist * b / np.linalg.norm(b)))
    return out


def fitted_rate(t, e, window):
    """-slope of log e over the last `window` seconds (least squares)."""
    m = t > t[-1] - window - 1e-9
    return -np.polyfit(t[m], np.log(e[m]), 1)[0]


# ---------------------------------------------------------------------------------------------
# errors and phi (eqs. 15-17)
# ---------------------------------------------------------------------------------------------

def _rand_pose(rng, angle=None):
    a = rng.normal(size=3)
    th = rng.uniform(0, np.pi) if angle is None else angle
    return se3.pose(so3.exp(th * a / np.linalg.norm(a)), rng.normal(size=3))


def test_group_error_is_right_error_and_velocity_error_is_its_body_velocity():
    rng = np.random.default_rng(0)
    for _ in range(5):
        g, gr = _rand_pose(rng), _rand_pose(rng)
        ge = control.group_error(g, gr)
        R, p, Rr, pr = g[:3, :3], g[:3, 3], gr[:3, :3], gr[:3, 3]
        assert np.allclose(ge, np.linalg.inv(gr) @ g, atol=1e-14)
        assert np.allclose(ge[:3, :3], Rr.T @ R, atol=1e-14)          # not R_r R (eq. 17 slip)
        assert np.allclose(ge[:3, 3], Rr.T @ (p - pr), atol=1e-14)
    # eq. (16): d/dt gamma_e = gamma_e X_e along gamma = g exp(t A + t^2 B), gamma_r likewise
    t = ca.SX.sym("t")
    A, B, C, D = (rng.normal(size=6) for _ in range(4))
    gam = ca.DM(g) @ se3.exp(t * A + t**2 * B)
    gamr = ca.DM(gr) @ se3.exp(t * C + t**2 * D)
    Xe_ad = _twist_of(control.group_error(gam, gamr), t)
    Xe = control.velocity_error(gam, _twist_of(gam, t), gamr, _twist_of(gamr, t))
    f = ca.Function("f", [t], [Xe_ad - Xe])
    for tv in (0.0, 0.3, -0.7):
        assert np.abs(np.array(f(tv))).max() < 1e-12


def test_phi_closed_form_and_gain_condition_is_sharp():
    rng = np.random.default_rng(1)
    for _ in range(5):
        th = rng.uniform(0, np.pi)
        ge = _rand_pose(rng, th)
        gr = _rand_pose(rng)
        g = gr @ ge
        phi = control.error_function(g, gr, 2.5 * np.eye(3), K2)
        assert phi == pytest.approx(2.5 * (1 - np.cos(th)) + 0.5 * ge[:3, 3] @ K2 @ ge[:3, 3],
                                    rel=1e-13, abs=1e-14)
    # k_i + k_j > 0 (i != j), K1 indefinite: phi > 0 for every R != I (here on 2000 samples)
    axes = rng.normal(size=(2000, 3))
    angles = rng.uniform(1e-3, np.pi, 2000)
    Rs = [so3.exp(th * a / np.linalg.norm(a)) for th, a in zip(angles, axes, strict=True)]
    phi_rot = ca.Function("phi", [K := ca.SX.sym("K", 3, 3), Rm := ca.SX.sym("R", 3, 3)],
                          [0.5 * ca.trace(K @ (ca.DM.eye(3) - Rm))])
    ok = np.diag([-0.4, 0.5, 2.0])
    control.check_gains(K1=ok)
    assert min(float(phi_rot(ok, R)) for R in Rs) > 0
    # k_1 + k_2 < 0: the gain check refuses it, and indeed phi < 0 for a rotation about e_3
    bad = np.diag([-0.6, 0.5, 2.0])
    with pytest.raises(ValueError, match="k_i \\+ k_j"):
        control.check_gains(K1=bad)
    assert float(phi_rot(bad, so3.exp([0, 0, 1.0]))) < 0


def _curve_points(g, A, B, s):
    return g @ se3.exp(s * A + 0.5 * s**2 * B)


@settings(max_examples=40)
@given(seed=st.integers(0, 2**32 - 1),
       angle=st.one_of(st.sampled_from([0.0, 1e-9, np.deg2rad(170), np.pi - 1e-6, np.pi]),
                       st.floats(0.0, np.pi)))
def test_phi_rate_is_eta_dot_velocity_error(seed, angle):
    """d/dt phi = eta . X_e (finite differences along random curves through any error)."""
    rng = np.random.default_rng(seed)
    gr = _rand_pose(rng)
    g = gr @ _rand_pose(rng, angle)
    A, B, C, D = (rng.normal(size=6) for _ in range(4))
    h = 1e-3

    def phi(s):
        return control.error_function(_curve_points(g, A, B, s), _curve_points(gr, C, D, s),
                                      K1, K2)

    # 6th-order central difference: truncation ~h^6, rounding ~1e-16 / h
    dphi = (phi(3 * h) - 9 * phi(2 * h) + 45 * phi(h) - 45 * phi(-h) + 9 * phi(-2 * h)
            - phi(-3 * h)) / (60 * h)
    Xe = control.velocity_error(g, A, gr, C)
    eta = control.phi_gradient(g, gr, K1, K2)
    assert dphi == pytest.approx(eta @ Xe, abs=1e-10 * (1 + np.abs(eta).sum() * np.abs(Xe).max()))


def test_phi_gradient_printed_in_eq19_is_not_the_gradient():
    """The literal eq. (19) covector fails d/dt phi = eta . X_e (sign, factor 2, R_r for R_e)."""
    rng = np.random.default_rng(7)
    g, gr, X, Xr = _rand_pose(rng), _rand_pose(rng), rng.normal(size=6), rng.normal(size=6)
    Xe = control.velocity_error(g, X, gr, Xr)
    ours = control.phi_gradient(g, gr, K1, K2)
    gs, grs = ca.SX.sym("g", 4, 4), ca.SX.sym("gr", 4, 4)
    printed = np.array(ca.Function("e", [gs, grs], [_paper_eq19_eta(gs, grs, K1, K2)])(g, gr))
    printed = printed.ravel()
    assert np.allclose(printed[:3], -2 * ours[:3], atol=1e-13)   # sign and factor of skew(A)
    assert abs(printed[3:] @ Xe[3:] - ours[3:] @ Xe[3:]) > 1e-3   # R_r instead of R_e


# ---------------------------------------------------------------------------------------------
# the controller (eqs. 18-19)
# ---------------------------------------------------------------------------------------------

def _bracket(X, Y):
    """[X, Y] from the matrix commutator of hat(X), hat(Y) (independent of the ad matrix)."""
    hx, hy = se3.hat(X), se3.hat(Y)
    return se3.vee(hx @ hy - hy @ hx)


def _koszul(X, Y):
    """Levi-Civita of M = I on left-invariant fields: 2<nabla_X Y, Z> = <[X,Y],Z> - <[Y,Z],X>
    + <[Z,X],Y>, solved on the basis Z = e_k."""
    E = np.eye(6)
    return np.array([0.5 * (_bracket(X, Y)[k] - _bracket(Y, E[k]) @ X + _bracket(E[k], X) @ Y)
                     for k in range(6)])


def test_feedforward_is_covariant_derivative_of_transported_reference():
    """f_FF = dY_r/dt + nabla_X Y_r (eq. 13) with Y_r = Ad_{gamma_e^-1} X_r, dY_r/dt by AD along
    random motions, nabla by the Koszul formula."""
    rng = np.random.default_rng(2)
    t = ca.SX.sym("t")
    for _ in range(4):
        g, gr = _rand_pose(rng), _rand_pose(rng)
        A, B, C, D = (rng.normal(size=6) for _ in range(4))
        gam, gamr = _curve_points(g, A, B, t), _curve_points(gr, C, D, t)
        Xr = _twist_of(gamr, t)
        Yr = control.transported_reference(gam, gamr, Xr)
        dYr = np.array(ca.Function("d", [t], [ca.jacobian(Yr, t)])(0.0)).ravel()
        dXr = np.array(ca.Function("d", [t], [ca.jacobian(Xr, t)])(0.0)).ravel()
        Yr0 = control.transported_reference(g, gr, C)
        ff = control.workspace_feedforward(g, A, gr, C, dXr)
        assert np.allclose(ff, dYr + _koszul(A, Yr0), atol=1e-12)
        # the closed form used in the derivation: dY_r/dt = [Y_r, X] + Ad_{gamma_e^-1} dX_r
        Ad_inv = se3.Ad(se3.inv(control.group_error(g, gr)))
        assert np.allclose(dYr, _bracket(Yr0, A) + Ad_inv @ dXr, atol=1e-12)


@functools.cache
def _dV_function(wrench: str) -> ca.Function:
    """(g, X, t) -> (dV/dt along the closed loop by AD, -X_e^T K_D X_e) for the analytic ref."""
    ref = analytic_reference()
    g, X, t, s = ca.SX.sym("g", 4, 4), ca.SX.sym("X", 6), ca.SX.sym("t"), ca.SX.sym("s")
    Xdot = _plant_rhs(ref, WRENCHES[wrench], g, X, t, GAINS)
    gs, Xs, ts = g @ se3.exp(s * X), X + s * Xdot, t + s
    grs, Xrs, _ = ref(ts)
    V = control.lyapunov_function(gs, Xs, grs, Xrs, K1, K2)
    gr, Xr, _ = ref(t)
    Xe = control.velocity_error(g, X, gr, Xr)
    dV = ca.substitute(ca.jacobian(V, s), s, 0)
    return ca.Function("dV", [g, X, t], [dV, -Xe.T @ KD @ Xe])


def test_lyapunov_derivative_is_minus_damping_everywhere():
    """dV/dt = -X_e^T K_D X_e exactly, at random states with large errors (V = phi + |X_e|^2/2)."""
    rng = np.random.default_rng(4)
    f = _dV_function("design")
    for _ in range(20):
        g, X, t = _rand_pose(rng), 2 * rng.normal(size=6), rng.uniform(0, 10)
        dV, want = (float(v) for v in f(g, X, t))
        assert dV == pytest.approx(want, rel=1e-11, abs=1e-11)


@pytest.mark.parametrize("variant", ["eq11_label", "eq19_printed"])
def test_paper_literal_readings_break_the_lyapunov_identity(variant):
    rng = np.random.default_rng(5)
    f = _dV_function(variant)
    worst = max(abs(float(a) - float(b)) for a, b in
                (f(_rand_pose(rng), rng.normal(size=6), rng.uniform(0, 10)) for _ in range(10)))
    assert worst > 1e-2


# ---------------------------------------------------------------------------------------------
# closed loop: invariance, convergence, monotone V
# ---------------------------------------------------------------------------------------------

def _casteljau_reference():
    casteljau = pytest.importorskip("symse3.casteljau")
    c = casteljau.cubic(np.eye(4), np.array([0.5, -0.3, 0.8, 1.0, 0.2, -0.4]),
                        se3.exp([1.0, -0.5, 1.2, 0.5, 1.0, 0.3]),
                        np.array([-0.4, 0.6, 0.3, 0.2, -0.5, 0.8]), "screw", 4.0)
    return c.function, 4.0


@pytest.mark.parametrize("which", ["analytic", "casteljau"])
@pytest.mark.parametrize("wrench", ["design", "eq11_label"])
def test_exact_reference_is_invariant(which, wrench):
    """Zero initial error stays below 1e-9 over the whole horizon (RKMK4, dt = 5 ms); with ad*
    read as the eq. (11) label the reference is not a solution."""
    ref, T = (analytic_reference(), 10.0) if which == "analytic" else _casteljau_reference()
    dt = 0.005
    n = round(T / dt)
    _, E, _, _ = simulate(ref, initial_state(ref, np.eye(4)), dt, n, wrench=wrench)
    err = np.abs(E[0]).max()
    if wrench == "design":
        assert err < 1e-9
        # feedforward alone also keeps it (the feedback is not masking a wrong f_FF)
        _, E0, _, _ = simulate(ref, initial_state(ref, np.eye(4)), dt, n,
                               gains=(1e-12 * np.eye(3), 1e-12 * np.eye(3), 1e-12 * np.eye(6)))
        assert np.abs(E0[0]).max() < 1e-9
    else:
        assert err > 1e-3


def _slowest_rate(k1, k2, kd):
    """Slowest decay rate of the linearisation at rest: s'' + d s' + k s = 0 per axis, with the
    rotational stiffness (tr K1 I - K1)/2 (diagonal gains)."""
    stiff = np.concatenate([0.5 * (np.trace(k1) - np.diag(k1)), np.diag(k2)])
    return min(-np.roots([1.0, d, s]).real.max() for s, d in zip(stiff, np.diag(kd),
                                                                   strict=True))


def test_convergence_stationary_reference_at_closed_form_rate():
    ref = stationary_reference()
    dt, n = 0.01, 4000
    ges = large_errors(4) + large_errors(2, 90.0, 0.2, seed=11)
    t, E, V, _ = simulate(ref, np.stack([initial_state(ref, ge) for ge in ges], 1), dt, n)
    want = _slowest_rate(*GAINS)
    assert want == pytest.approx(2 - np.sqrt(3))
    for Ei, Vi in zip(E, V, strict=True):
        e = np.linalg.norm(Ei, axis=0)
        assert e[-1] < 1e-4 * e[0]
        assert fitted_rate(t, e, 10.0) == pytest.approx(want, rel=1e-2)
        assert np.diff(Vi).max() <= 1e-12


@functools.cache
def floquet_rate(steps_per_period: int = 600) -> float:
    """Slowest decay rate of the error dynamics linearised along the analytic reference:
    -log(spectral radius of the monodromy M) / period. M = de_N/dx_N (prod_k J_k) dx_0/deps,
    with J_k the Jacobian of the RKMK4 step at the reference (products by mapaccum), eps the
    12 error coordinates (gamma_e = exp(eps_1:6), X_e = eps_7:12) and e_N = (log gamma_e, X_e)."""
    ref = analytic_reference()
    n = steps_per_period
    dt = PERIOD / n
    x, t, P = ca.SX.sym("x", 22), ca.SX.sym("t"), ca.SX.sym("P", 22, 12)
    JP = ca.jtimes(step_function(ref, dt)(x, t, *GAINS), x, P)
    prod = ca.Function("JP", [P, x, t], [JP]).mapaccum("prod", n)
    ts = dt * np.arange(n + 1).reshape(1, -1)
    gr, Xr, _ = (np.array(v) for v in ref.map(n + 1)(ts))
    xs = np.vstack([gr.reshape(4, n + 1, 4).transpose(0, 2, 1).reshape(16, n + 1, order="F"), Xr])
    eps = ca.SX.sym("eps", 12)
    g0 = ca.DM(xs[:16, 0].reshape(4, 4, order="F")) @ se3.exp(eps[:6])
    X0 = se3.Ad(se3.inv(se3.exp(eps[:6]))) @ xs[16:, 0] + eps[6:]
    P0 = ca.Function("P0", [eps], [ca.jacobian(ca.vertcat(ca.vec(g0), X0), eps)])(np.zeros(12))
    PN = np.array(prod(P0, xs[:, :-1], ts[:, :-1]))[:, -12:]
    de = ca.Function("de", [x], [ca.jacobian(error_function(ref)(x, PERIOD, K1, K2)[0], x)])
    M = np.array(de(xs[:, -1])) @ PN
    return -np.log(np.abs(np.linalg.eigvals(M)).max()) / PERIOD


def test_convergence_from_large_errors_along_moving_reference():
    """From 170 deg / 0.5 m (and 90 deg / 0.2 m) the error along the moving reference decays
    exponentially at the Floquet rate of the linearisation; V decreases monotonically and
    dV/dt = -X_e^T K_D X_e along the computed trajectories."""
    ref = analytic_reference()
    dt = PERIOD / 600
    n = 6 * 600
    ges = large_errors(4) + large_errors(2, 90.0, 0.2, seed=11)
    x0 = np.stack([initial_state(ref, ge) for ge in ges], 1)
    t, E, V, xs = simulate(ref, x0, dt, n)
    rate = floquet_rate()
    assert 0.2 < rate < 0.3
    for i, (Ei, Vi) in enumerate(zip(E, V, strict=True)):
        e = np.linalg.norm(Ei, axis=0)
        assert np.linalg.norm(Ei[:3, 0]) > 0.9 * np.pi or i >= 4
        assert e[-1] < 1e-4 * e[0]
        assert fitted_rate(t, e, 2 * PERIOD) == pytest.approx(rate, rel=1e-2)
        assert np.diff(Vi).max() <= 1e-12
        # dV/dt from the sampled V (central differences, O(dt^2)) against -X_e^T K_D X_e
        Xe = Ei[6:]
        damp = -np.einsum("in,ij,jn->n", Xe, KD, Xe)
        dV = (-Vi[4:] + 8 * Vi[3:-1] - 8 * Vi[1:-3] + Vi[:-4]) / (12 * dt)   # O(dt^4)
        assert np.abs(dV - damp[2:-2]).max() < 1e-5 * np.abs(damp).max()


def test_free_plant_conserves_spatial_momentum():
    """Sanity of the plant sign Xdot = coad(X) X: with f = 0 (zero reference wrench and gains ~0
    on a stationary reference far away) Ad_g^-T X is conserved (Noether)."""
    x = ca.SX.sym("x", 22)
    g, X = ca.reshape(x[:16], 4, 4), x[16:]
    mom = ca.Function("mom", [x], [ca.inv(se3.Ad(g)).T @ X])
    step = step_function(stationary_reference(), 0.005)
    zero = (np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((6, 6)))
    x0 = np.concatenate([se3.exp([0.2, 0.1, -0.3, 1, 0, 0]).ravel(order="F"),
                         [0.5, -1.0, 2.0, 0.3, 0.7, -0.2]])
    xs = np.array(step.mapaccum("run", 1000)(x0, 0.005 * np.arange(1000).reshape(1, -1), *zero))
    m = np.array(mom.map(1000)(xs))
    assert np.abs(m - np.array(mom(x0))).max() < 1e-8


# ---------------------------------------------------------------------------------------------
# gains, numeric vs symbolic
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kw, match", [
    ({"K1": np.array([[1.0, 0.1, 0], [0, 1, 0], [0, 0, 1]])}, "K1: expected a symmetric"),
    ({"K1": np.diag([-1.0, 1.0, 3.0])}, "k_i \\+ k_j"),
    ({"K1": np.eye(2)}, "K1: expected a 3x3"),
    ({"K1": np.diag([1.0, np.nan, 1.0])}, "finite"),
    ({"K2": np.diag([1.0, 0.0, 1.0])}, "K2: expected a positive definite"),
    ({"K2": np.diag([1.0, -1.0, 1.0])}, "K2: expected a positive definite"),
    ({"KD": np.diag([1.0, 1, 1, 1, 1, -1e-3])}, "KD: expected a positive definite"),
    ({"KD": np.eye(6) + np.triu(np.ones((6, 6)), 1)}, "KD: expected a symmetric"),
])
def test_gain_checks(kw, match):
    with pytest.raises(ValueError, match=match):
        control.check_gains(**kw)
    k1, k2, kd = kw.get("K1", K1), kw.get("K2", K2), kw.get("KD", KD)
    g, X = se3.exp([0.1, 0.2, 0.3, 0, 0, 1]), np.ones(6)
    with pytest.raises(ValueError, match=match):
        control.workspace_wrench(g, X, np.eye(4), X, X, k1, k2, kd)
    with pytest.raises(ValueError, match=match):   # numeric gains are checked on symbols too
        control.workspace_wrench(ca.SX.sym("g", 4, 4), X, np.eye(4), X, X, k1, k2, kd)


def test_bad_poses_raise():
    with pytest.raises(ValueError, match="rotation"):
        control.error_function(np.diag([1.0, 1.0, 2.0, 1.0]), np.eye(4), K1, K2)
    with pytest.raises(ValueError, match="finite"):
        control.velocity_error(np.eye(4), [np.nan] * 6, np.eye(4), np.zeros(6))


CASES = {
    "group_error": (control.group_error, ["pose", "pose"]),
    "transported_reference": (control.transported_reference, ["pose", "pose", "vec6"]),
    "velocity_error": (control.velocity_error, ["pose", "vec6", "pose", "vec6"]),
    "error_function": (control.error_function, ["pose", "pose", "K1", "K2"]),
    "phi_gradient": (control.phi_gradient, ["pose", "pose", "K1", "K2"]),
    "workspace_feedforward": (control.workspace_feedforward,
                              ["pose", "vec6", "pose", "vec6", "vec6"]),
    "workspace_feedback": (control.workspace_feedback,
                           ["pose", "vec6", "pose", "vec6", "K1", "K2", "KD"]),
    "workspace_wrench": (control.workspace_wrench,
                         ["pose", "vec6", "pose", "vec6", "vec6", "K1", "K2", "KD"]),
    "lyapunov_function": (control.lyapunov_function,
                          ["pose", "vec6", "pose", "vec6", "K1", "K2"]),
}


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
@pytest.mark.parametrize("name", list(CASES))
def test_numeric_and_symbolic_paths_agree(name, sym):
    fn, kinds = CASES[name]
    rng = np.random.default_rng(6)
    shapes = {"pose": (4, 4), "vec6": (6, 1), "K1": (3, 3), "K2": (3, 3), "KD": (6, 6)}
    values = {"pose": lambda: _rand_pose(rng), "vec6": lambda: rng.normal(size=6),
              "K1": lambda: K1, "K2": lambda: K2, "KD": lambda: KD}
    args = [values[k]() for k in kinds]
    syms = [sym.sym(f"a{i}", *shapes[k]) for i, k in enumerate(kinds)]
    expr = fn(*syms)
    symbolic = np.array(ca.Function("f", syms, [expr])(*args)).squeeze()
    numeric = np.asarray(fn(*args)).squeeze()
    assert np.allclose(symbolic, numeric, rtol=1e-14, atol=1e-14)
    # the numeric front door runs generated C of the same expression (FMA: last bits differ)
    assert np.allclose(np.array(fn.function()(*args)).squeeze(), numeric, rtol=1e-14, atol=1e-14)


def test_wrench_is_feedforward_plus_feedback():
    rng = np.random.default_rng(8)
    g, gr, X, Xr, dXr = _rand_pose(rng), _rand_pose(rng), *rng.normal(size=(3, 6))
    f = control.workspace_wrench(g, X, gr, Xr, dXr, *GAINS)
    assert np.allclose(f, control.workspace_feedforward(g, X, gr, Xr, dXr)
                       + control.workspace_feedback(g, X, gr, Xr, *GAINS), atol=1e-13)
    assert np.allclose(control.workspace_feedback(g, X, gr, Xr, *GAINS),
                       -control.phi_gradient(g, gr, K1, K2)
                       - KD @ control.velocity_error(g, X, gr, Xr), atol=1e-13)


# ---------------------------------------------------------------------------------------------
# the controller on the robot: one casadi.Function, generated to C
# ---------------------------------------------------------------------------------------------

def test_robot_controller_functions_and_their_generated_c():
    """workspace_controller (both pull-backs) and joint_controller: the outputs f_ff, f_pd, phi
    are Prop. 3's at g = fk(q), X = J(q) dq; the generated C equals the SX Function (1e-12)."""
    from symse3 import codegen
    from symse3.robot import mobile_manipulator

    robot = mobile_manipulator()
    fns = [control.workspace_controller(robot, p, "inertia_diagonal") for p in control.PULLBACKS]
    fns.append(control.joint_controller(robot))
    assert fns[0].name_in() == list(control.WORKSPACE_INPUTS)
    lib = codegen.build(fns, "test_control_robot")
    rng = np.random.default_rng(12)
    for _ in range(5):
        q = np.array([0, 0, 0, 0, 0.6, -3.0, 0.3, 1.0, 0.2]) + rng.normal(0, 0.2, 9)
        dq = rng.normal(0, 0.5, 9)
        g, X = robot.fk(q), robot.jacobian(q) @ dq
        gr, Xr, dXr = g @ _rand_pose(rng, 0.2), rng.normal(size=6), rng.normal(size=6)
        lim = control.Limits(tau_max=rng.uniform(1, 20, 9)).vectors(robot)  # some clip
        args = [q, dq, gr, Xr, dXr, K1, K2, KD, rng.uniform(0.5, 2, 9), rng.uniform(0, 2, 9),
                rng.uniform(0, 3, 9), q + 0.1, *lim.values()]
        for f in fns[:2]:
            sx = [np.array(v).ravel() for v in f(*args)]
            c = [np.array(v).ravel() for v in lib[f.name()](*args)]
            assert all(np.abs(a - b).max() <= 1e-12 * (1 + np.abs(a).max())
                       for a, b in zip(sx, c, strict=True))
            assert np.array_equal(sx[0], np.clip(sx[4], -lim["tau_max"], lim["tau_max"]))
            assert np.allclose(sx[1], control.workspace_feedforward(g, X, gr, Xr, dXr),
                               atol=1e-12)
            assert np.allclose(sx[2], control.workspace_feedback(g, X, gr, Xr, K1, K2, KD),
                               atol=1e-12)
            assert np.isclose(sx[3][0], control.error_function(g, gr, K1, K2), atol=1e-12)
        jargs = [q, dq, q + 0.01, dq + 0.1, rng.normal(size=9), rng.uniform(0, 50, 9),
                 rng.uniform(0, 5, 9), lim["tau_max"]]
        a, b = np.array(fns[2](*jargs)), np.array(lib[fns[2].name()](*jargs))
        tmax = lim["tau_max"][:, None]
        assert np.array_equal(a[0], np.clip(a[1], -tmax, tmax))
        assert np.abs(a - b).max() <= 1e-12 * (1 + np.abs(a).max())
