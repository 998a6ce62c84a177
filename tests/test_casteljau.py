"""De Casteljau splines on SE(3) (paper Section 3.2) and sample-and-hold (eqs. 24-25).

References: an independent numpy/scipy implementation (scipy.linalg.expm/logm) of the paper's
unrolled formula, central finite differences, closed-form special cases (collinear data, the
aligned case of Figure 2, the Bezier curve of the positions) and frame-change identities.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import expm, logm

from symse3 import casteljau as cj
from symse3 import codegen, se3, so3

STRUCTURES = cj.STRUCTURES


def random_data(seed, scale=1.0):
    rng = np.random.default_rng(seed)
    g0 = se3.exp(rng.normal(size=6) * 0.6 * scale)
    gf = se3.exp(rng.normal(size=6) * 0.8 * scale)
    X0 = rng.normal(size=6) * scale
    Xf = rng.normal(size=6) * scale
    return g0, X0, gf, Xf


# -- independent reference: scipy expm/logm of 4x4 and 3x3 matrices ---------------------------

def hat6(x):
    return np.block([[so3.hat(x[:3]), x[3:, None]], [np.zeros((1, 4))]])


def logm_real(A):
    return np.real(logm(A))


def vee6(V):
    return np.array([V[2, 1], V[0, 2], V[1, 0], *V[:3, 3]])


def pin_exp(xi):
    return pin.exp6(se3.to_pin(np.asarray(xi, dtype=float))).homogeneous


def pin_log(g):
    return se3.from_pin(pin.log6(pin.SE3(g)).vector)


def unrolled_screw(exp, log, g0, X0, gf, Xf, T, tau):
    """The paper's unrolled formula gamma = g0 e^{t V01} e^{t V02(t)} e^{t V03(t)}, with
    e^{V02} = e^{(1-t) V01} e^{t V11}, e^{V12} = e^{(1-t) V11} e^{t V21},
    e^{V03} = e^{(1-t) V02} e^{t V12}, with the given exp and log of twists."""
    V01, V21 = X0 * T / 3, Xf * T / 3
    g1, g2 = g0 @ exp(V01), gf @ exp(-V21)
    V11 = log(np.linalg.inv(g1) @ g2)
    V02 = log(exp((1 - tau) * V01) @ exp(tau * V11))
    V12 = log(exp((1 - tau) * V11) @ exp(tau * V21))
    V03 = log(exp((1 - tau) * V02) @ exp(tau * V12))
    return g0 @ exp(tau * V01) @ exp(tau * V02) @ exp(tau * V03)


def scipy_screw(*args):
    """The unrolled formula with matrix exponentials and logarithms (scipy)."""
    return unrolled_screw(lambda x: expm(hat6(x)), lambda g: vee6(logm_real(g)), *args)


def pin_screw(*args):
    """The same with Pinocchio's exp6/log6."""
    return unrolled_screw(pin_exp, pin_log, *args)


def bezier(points, tau):
    b = [(1 - tau) ** 3, 3 * tau * (1 - tau) ** 2, 3 * tau**2 * (1 - tau), tau**3]
    return sum(w * p for w, p in zip(b, points, strict=True))


# -- endpoints, boundary twists, derivatives --------------------------------------------------

@pytest.mark.parametrize("structure", STRUCTURES)
@pytest.mark.parametrize("seed", range(4))
def test_endpoints_and_boundary_twists(structure, seed):
    g0, X0, gf, Xf = random_data(seed)
    T = [1.0, 0.37, 2.5, 4.0][seed]
    c = cj.cubic(g0, X0, gf, Xf, structure, T)
    assert c.T == T and c.t0 == 0.0 and c.structure == structure
    assert np.abs(c.pose(0.0) - g0).max() < 1e-14
    assert np.abs(c.pose(T) - gf).max() < 1e-14
    assert np.abs(c.twist(0.0) - X0).max() < 1e-12
    assert np.abs(c.twist(T) - Xf).max() < 1e-12


@pytest.mark.parametrize("structure", STRUCTURES)
def test_twist_and_acceleration_match_finite_differences(structure):
    g0, X0, gf, Xf = random_data(11)
    T = 1.3
    c = cj.cubic(g0, X0, gf, Xf, structure, T)
    ts = np.array([0.1, 0.45, 0.8, 1.2])
    h = 1e-5
    P, V, A = c.pose(ts), c.twist(ts), c.acceleration(ts)
    dP = (c.pose(ts + h) - c.pose(ts - h)) / (2 * h)
    V_fd = np.array([se3.vee(np.linalg.inv(P[i]) @ dP[i]) for i in range(len(ts))])
    A_fd = (c.twist(ts + h) - c.twist(ts - h)) / (2 * h)
    assert np.abs(V - V_fd).max() < 1e-8
    assert np.abs(A - A_fd).max() < 1e-7


@pytest.mark.parametrize("structure", STRUCTURES)
@pytest.mark.parametrize("case", ["random", "rest", "translation"])
def test_twist_equals_ad_of_the_pose_expression(structure, case):
    """The chain-rule twist equals vee(g^-1 dg/dt) with dg/dt from CasADi AD (jtimes) of the
    pose expression, also where every leg has rotation angle 0."""
    g0, X0, gf, Xf = random_data(12)
    if case == "rest":
        gf, X0, Xf = g0, np.zeros(6), np.zeros(6)
    elif case == "translation":
        gf = se3.pose(g0[:3, :3], [1.0, -2.0, 0.5])
        X0, Xf = np.array([0, 0, 0, 0.3, 0, 0.1]), np.array([0, 0, 0, 0, 0.4, 0])
    T = 1.6
    c = cj.cubic(g0, X0, gf, Xf, structure, T)
    t = ca.SX.sym("t")
    g = c.pose(t)
    dg = ca.reshape(ca.jtimes(ca.vec(g), t, 1), 4, 4)
    R = g[:3, :3]
    X_ad = ca.vertcat(so3.vee(R.T @ dg[:3, :3]), R.T @ dg[:3, 3])
    f = ca.Function("f", [t], [X_ad, ca.jtimes(X_ad, t, 1)])
    for tk in np.linspace(0, T, 7):
        X, A = (np.array(v).ravel() for v in f(tk))
        assert np.abs(X - c.twist(tk)).max() < 1e-13
        assert np.abs(A - c.acceleration(tk)).max() < 1e-12


def test_screw_matches_unrolled_formula():
    """The nested geodesic interpolation equals the paper's g0 e^{tV01} e^{tV02} e^{tV03}
    (Pinocchio exp6/log6 on several data sets, scipy expm/logm on one)."""
    for seed in range(4):
        g0, X0, gf, Xf = random_data(20 + seed)
        T = 1.7
        c = cj.cubic(g0, X0, gf, Xf, "screw", T)
        ts = np.linspace(0, T, 9)
        for t, g in zip(ts, c.pose(ts), strict=True):
            assert np.abs(g - pin_screw(g0, X0, gf, Xf, T, t / T)).max() < 1e-11
        if seed == 0:
            for t, g in zip(ts[1:-1:3], c.pose(ts[1:-1:3]), strict=True):
                assert np.abs(g - scipy_screw(g0, X0, gf, Xf, T, t / T)).max() < 1e-10


def test_large_rotations_below_pi_stay_continuous():
    """Control legs rotating by up to ~3 rad: the intermediate legs stay below pi (triangle
    inequality), so the curve is continuous and still equals the unrolled formula."""
    rng = np.random.default_rng(5)
    for _ in range(3):
        axes = rng.normal(size=(2, 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        X0 = np.concatenate([3 * 3.0 * axes[0], rng.normal(size=3)])
        Xf = np.concatenate([3 * 2.9 * axes[1], rng.normal(size=3)])
        g0, gf = se3.exp(rng.normal(size=6)), se3.exp(rng.normal(size=6))
        for structure in STRUCTURES:
            c = cj.cubic(g0, X0, gf, Xf, structure)
            ts = np.linspace(0, 1, 2001)
            P = c.pose(ts)
            speed = np.abs(c.twist(ts)).max() * (1 + np.abs(P[:, :3, 3]).max())
            assert np.abs(np.diff(P, axis=0)).max() < 2 * speed * (ts[1] - ts[0])
        for t in (0.3, 0.5, 0.8):
            assert np.abs(cj.cubic(g0, X0, gf, Xf, "screw").pose(t)
                          - pin_screw(g0, X0, gf, Xf, 1.0, t)).max() < 1e-10


@pytest.mark.parametrize("seed", range(3))
def test_double_geodesic_is_bezier_of_positions_and_screw_rotation(seed):
    g0, X0, gf, Xf = random_data(30 + seed)
    T = 0.8
    dg = cj.cubic(g0, X0, gf, Xf, "double_geodesic", T)
    sc = cj.cubic(g0, X0, gf, Xf, "screw", T)
    ts = np.linspace(0, T, 11)
    R0, p0, Rf, pf = g0[:3, :3], g0[:3, 3], gf[:3, :3], gf[:3, 3]
    ctrl = [p0, p0 + T * R0 @ X0[3:] / 3, pf - T * Rf @ Xf[3:] / 3, pf]
    expected = np.array([bezier(ctrl, t / T) for t in ts])
    assert np.abs(dg.pose(ts)[:, :3, 3] - expected).max() < 1e-13
    # both structures share the rotation part: the SO(3) De Casteljau curve
    assert np.abs(dg.pose(ts)[:, :3, :3] - sc.pose(ts)[:, :3, :3]).max() < 1e-12
    # and it is the SO(3) version of the paper's formula
    # (Pinocchio's exp3/log3 as the reference)
    w0, wf = X0[:3] * T / 3, Xf[:3] * T / 3
    R1, R2 = R0 @ pin.exp3(w0), Rf @ pin.exp3(-wf)
    w1 = pin.log3(R1.T @ R2)
    for t, g in zip(ts[1:-1], dg.pose(ts)[1:-1], strict=True):
        u = t / T
        W2 = pin.log3(pin.exp3((1 - u) * w0) @ pin.exp3(u * w1))
        W2b = pin.log3(pin.exp3((1 - u) * w1) @ pin.exp3(u * wf))
        W3 = pin.log3(pin.exp3((1 - u) * W2) @ pin.exp3(u * W2b))
        expected = R0 @ pin.exp3(u * w0) @ pin.exp3(u * W2) @ pin.exp3(u * W3)
        assert np.abs(g[:3, :3] - expected).max() < 1e-12


def hermite(a, b, tau):
    """Cubic with s(0) = 0, s(1) = 1, s'(0) = a, s'(1) = b, and its first two derivatives."""
    c2, c3 = 3 - 2 * a - b, a + b - 2
    return (a * tau + c2 * tau**2 + c3 * tau**3, a + 2 * c2 * tau + 3 * c3 * tau**2,
            2 * c2 + 6 * c3 * tau)


@pytest.mark.parametrize("xi, a, b", [
    (np.array([0.3, -0.5, 0.8, 1.0, 0.2, -0.4]), 0.7, 1.6),
    (np.array([0.0, 0.0, 0.0, 1.0, -2.0, 0.5]), 0.0, 0.0),      # pure translation, rest to rest
    (np.array([0.0, 0.0, 0.0, 0.3, 0.1, 0.2]), 2.0, -0.5),      # pure translation, moving
    (np.array([1.2, 0.4, -0.9, 0.0, 0.0, 0.0]), 0.5, 0.5),      # pure rotation
])
def test_collinear_data_give_hermite_screw(xi, a, b):
    """gf = g0 exp(xi), X0 = a xi, Xf = b xi: gamma = g0 exp(s(t) xi), s cubic Hermite;
    with exact derivatives X = s' xi, Xdot = s'' xi (also at rotation angle 0)."""
    g0 = se3.exp([0.4, -0.2, 0.9, 0.5, 1.0, -1.5])
    c = cj.cubic(g0, a * xi, g0 @ se3.exp(xi), b * xi, "screw")
    taus = np.linspace(0, 1, 13)
    s, ds, dds = hermite(a, b, taus)
    P, V, A = c.pose(taus), c.twist(taus), c.acceleration(taus)
    for i in range(len(taus)):
        assert np.abs(P[i] - g0 @ expm(hat6(s[i] * xi))).max() < 1e-12
    assert np.all(np.isfinite(V)) and np.all(np.isfinite(A))
    assert np.abs(V - ds[:, None] * xi).max() < 1e-12
    assert np.abs(A - dds[:, None] * xi).max() < 1e-11


@pytest.mark.parametrize("structure", STRUCTURES)
def test_rest_to_rest_identical_poses(structure):
    """g0 = gf, X0 = Xf = 0: the curve stays at g0 with zero twist and acceleration, exactly."""
    g0 = se3.exp([0.2, 0.1, -0.3, 1.0, 2.0, 3.0])
    c = cj.cubic(g0, np.zeros(6), g0, np.zeros(6), structure, 2.0)
    ts = np.linspace(0, 2.0, 7)
    assert np.abs(c.pose(ts) - g0).max() < 1e-15
    assert np.abs(c.twist(ts)).max() < 1e-15
    assert np.abs(c.acceleration(ts)).max() < 1e-15


@pytest.mark.parametrize("structure", STRUCTURES)
def test_pure_translation_derivatives_at_angle_zero(structure):
    """Identical rotations, translational motion: angle 0 on every leg; derivatives exact."""
    R = so3.exp([0.3, -1.0, 0.5])
    g0, gf = se3.pose(R, [0.0, 0.0, 0.0]), se3.pose(R, [1.0, 2.0, -1.0])
    X0, Xf = np.array([0, 0, 0, 0.5, 0.0, 0.2]), np.array([0, 0, 0, -0.3, 0.4, 0.0])
    T = 1.5
    c = cj.cubic(g0, X0, gf, Xf, structure, T)
    ts = np.linspace(0, T, 9)
    P, V, A = c.pose(ts), c.twist(ts), c.acceleration(ts)
    assert np.abs(P[:, :3, :3] - R).max() < 1e-15
    assert np.abs(V[:, :3]).max() == 0 and np.abs(A[:, :3]).max() == 0
    # double geodesic: Bezier of positions; the spatial velocity is its derivative
    ctrl = [g0[:3, 3], g0[:3, 3] + T * R @ X0[3:] / 3, gf[:3, 3] - T * R @ Xf[3:] / 3, gf[:3, 3]]
    u = ts / T
    dB = 3 * ((1 - u) ** 2)[:, None] * (ctrl[1] - ctrl[0]) \
        + 6 * (u * (1 - u))[:, None] * (ctrl[2] - ctrl[1]) \
        + 3 * (u**2)[:, None] * (ctrl[3] - ctrl[2])
    ddB = 6 * (1 - u)[:, None] * (ctrl[2] - 2 * ctrl[1] + ctrl[0]) \
        + 6 * u[:, None] * (ctrl[3] - 2 * ctrl[2] + ctrl[1])
    if structure == "double_geodesic":
        assert np.abs(V[:, 3:] - dB @ R / T).max() < 1e-13
        assert np.abs(A[:, 3:] - ddB @ R / T**2).max() < 1e-12
    else:  # pure translations commute: the screw curve is the same Bezier curve
        assert np.abs(P[:, :3, 3] - np.array([bezier(ctrl, x) for x in u])).max() < 1e-13
        assert np.abs(V[:, 3:] - dB @ R / T).max() < 1e-13


# -- frame invariance -------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(3))
def test_screw_invariant_under_inertial_and_body_frame_changes(seed):
    g0, X0, gf, Xf = random_data(40 + seed)
    rng = np.random.default_rng(100 + seed)
    h, k = se3.exp(rng.normal(size=6)), se3.exp(rng.normal(size=6))
    Adk = se3.Ad(np.linalg.inv(k))
    T = 1.4
    c = cj.cubic(g0, X0, gf, Xf, "screw", T)
    ck = cj.cubic(h @ g0 @ k, Adk @ X0, h @ gf @ k, Adk @ Xf, "screw", T)
    ts = np.linspace(0, T, 11)
    assert np.abs(ck.pose(ts) - h @ c.pose(ts) @ k).max() < 1e-12
    assert np.abs(ck.twist(ts) - c.twist(ts) @ Adk.T).max() < 1e-11


@pytest.mark.parametrize("seed", range(3))
def test_double_geodesic_invariant_under_inertial_frame_only(seed):
    g0, X0, gf, Xf = random_data(50 + seed)
    rng = np.random.default_rng(200 + seed)
    h = se3.exp(rng.normal(size=6))
    k = se3.exp(np.concatenate([rng.normal(size=3) * 0.5, [0.6, -0.4, 0.5]]))  # body offset
    T = 1.4
    ts = np.linspace(0, T, 11)
    c = cj.cubic(g0, X0, gf, Xf, "double_geodesic", T)
    ch = cj.cubic(h @ g0, X0, h @ gf, Xf, "double_geodesic", T)
    assert np.abs(ch.pose(ts) - h @ c.pose(ts)).max() < 1e-12
    Adk = se3.Ad(np.linalg.inv(k))
    ck = cj.cubic(g0 @ k, Adk @ X0, gf @ k, Adk @ Xf, "double_geodesic", T)
    # same boundary data of the moved body frame, but the curve is not c(t) k
    assert np.abs(ck.pose(0.0) - g0 @ k).max() < 1e-14
    assert np.abs(ck.pose(T) - gf @ k).max() < 1e-14
    gap = np.abs(ck.pose(ts) - c.pose(ts) @ k).max()
    assert gap > 1e-2
    # the rotation part is bi-invariant; only the position moves
    assert np.abs(ck.pose(ts)[:, :3, :3] - c.pose(ts)[:, :3, :3] @ k[:3, :3]).max() < 1e-12


# -- Figure 2: translation aligned with the translational boundary velocities -----------------

def test_aligned_case_straight_line_for_double_geodesic_only():
    """pf - p0 parallel to R0 v0 and Rf vf: a straight line for "double_geodesic" whatever the
    rotation, not for "screw" (Section 6.2.1, Figure 2)."""
    d = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    for omega in ([0.0, 0.0, 0.5], [1.5, -0.7, 1.0], [0.3, 2.2, -0.4]):
        R0, Rf = so3.exp([0.2, 0.4, -0.1]), so3.exp(omega)
        g0, gf = se3.pose(R0, [0.1, 0.2, 0.3]), se3.pose(Rf, [0.1, 0.2, 0.3] + 2.0 * d)
        X0 = np.concatenate([[0.5, -1.0, 0.3], R0.T @ (1.5 * d)])
        Xf = np.concatenate([[0.2, 0.6, -0.8], Rf.T @ (0.8 * d)])
        ts = np.linspace(0, 1, 41)
        off = {}
        for structure in STRUCTURES:
            p = cj.cubic(g0, X0, gf, Xf, structure).pose(ts)[:, :3, 3] - g0[:3, 3]
            off[structure] = np.linalg.norm(p - np.outer(p @ d, d), axis=1).max()
        assert off["double_geodesic"] < 1e-13
        assert off["screw"] > 1e-2


# -- splines ----------------------------------------------------------------------------------

@pytest.mark.parametrize("structure", STRUCTURES)
def test_spline_is_c1_and_matches_its_cubics(structure):
    rng = np.random.default_rng(7)
    times = np.array([0.5, 1.2, 2.0, 3.5])
    poses = [se3.exp(rng.normal(size=6) * 0.7) for _ in times]
    twists = [rng.normal(size=6) for _ in times]
    s = cj.spline(poses, twists, times, structure)
    assert s.t0 == 0.5 and s.T == pytest.approx(3.0)
    eps = 1e-7
    for i, t in enumerate(times):
        assert np.abs(s.pose(t) - poses[i]).max() < 1e-14
        assert np.abs(s.twist(t) - twists[i]).max() < 1e-12
        if 0 < i < len(times) - 1:  # continuity across the knot (pose and twist)
            assert np.abs(s.pose(t - eps) - s.pose(t + eps)).max() < 1e-5
            assert np.abs(s.twist(t - eps) - s.twist(t + eps)).max() < 1e-5
    for i in range(len(times) - 1):  # left limit of segment i = right value of segment i + 1
        c = cj.cubic(poses[i], twists[i], poses[i + 1], twists[i + 1], structure,
                     times[i + 1] - times[i])
        u = np.linspace(0, c.T, 6)[:-1]
        assert np.abs(s.pose(times[i] + u) - c.pose(u)).max() < 1e-13
        assert np.abs(c.twist(c.T) - twists[i + 1]).max() < 1e-12
        assert np.abs(s.acceleration(times[i] + u) - c.acceleration(u)).max() < 1e-11


# -- sample and hold --------------------------------------------------------------------------

def test_sample_and_hold_reproduces_samples_and_is_piecewise_screw():
    g0, X0, gf, Xf = random_data(60)
    c = cj.cubic(g0, X0, gf, Xf, "double_geodesic", 2.0)
    sh = cj.sample_and_hold(c, 0.3)  # 2.0 / 0.3 is not an integer: a short last step
    assert np.allclose(sh.times, [0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8, 2.0])
    assert sh.poses.shape == (8, 4, 4) and sh.twists.shape == (7, 6)
    assert np.abs(sh.poses - c.pose(sh.times)).max() == 0
    assert np.abs(sh.pose(sh.times) - sh.poses).max() < 1e-14
    dts = np.diff(sh.times)
    for k in range(7):  # eq. (24) with scipy logm, eq. (25) with scipy expm
        Vk = logm_real(np.linalg.inv(sh.poses[k]) @ sh.poses[k + 1]) / dts[k]
        assert np.abs(hat6(sh.twists[k]) - Vk).max() < 1e-12
        for s in (0.25, 0.5, 0.9):
            t = sh.times[k] + s * dts[k]
            expected = sh.poses[k] @ expm(s * dts[k] * Vk)
            assert np.abs(sh.pose(t) - expected).max() < 1e-12
            assert np.abs(sh.twist(t) - sh.twists[k]).max() == 0


@pytest.mark.parametrize("structure", STRUCTURES)
def test_sample_and_hold_error_is_second_order(structure):
    g0, X0, gf, Xf = random_data(61)
    c = cj.cubic(g0, X0, gf, Xf, structure, 1.0)
    ts = np.linspace(0, 1, 801)
    ref = c.pose(ts)
    errs = []
    for dt in (1 / 10, 1 / 20, 1 / 40):
        errs.append(np.abs(cj.sample_and_hold(c, dt).pose(ts) - ref).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 1.85) & (orders < 2.15)), orders


# -- symbolic use and code generation ---------------------------------------------------------

def test_symbolic_time_and_boundary_data():
    g0, X0, gf, Xf = random_data(70)
    c = cj.cubic(g0, X0, gf, Xf, "screw", 1.5)
    t = ca.SX.sym("t")
    assert isinstance(c.pose(t), ca.SX) and c.pose(t).shape == (4, 4)
    assert c.twist(t).shape == (6, 1) and c.acceleration(t).shape == (6, 1)
    assert np.abs(np.array(ca.Function("f", [t], [c.pose(t)])(0.4)) - c.pose(0.4)).max() < 1e-15
    for sym in (ca.SX, ca.MX):
        Xs, Ts, ts = sym.sym("X0", 6), sym.sym("T"), sym.sym("t")
        cs = cj.cubic(g0, Xs, gf, Xf, "screw", Ts)
        f = ca.Function("f", [ts, Xs, Ts], [cs.pose(ts), cs.twist(ts)])
        g, X = f(0.9, X0, 1.5)
        assert np.abs(np.array(g) - c.pose(0.9)).max() < 1e-14
        assert np.abs(np.array(X).ravel() - c.twist(0.9)).max() < 1e-13
        with pytest.raises(ValueError, match="symbolic"):
            cs.pose(0.3)
    F = cj.cubic_function("double_geodesic")
    d = cj.cubic(g0, X0, gf, Xf, "double_geodesic", 1.5)
    g, X, A = F(1.1, g0, X0, gf, Xf, 1.5)
    assert np.abs(np.array(g) - d.pose(1.1)).max() < 1e-14
    assert np.abs(np.array(A).ravel() - d.acceleration(1.1)).max() < 1e-12


def test_generated_c_matches():
    g0, X0, gf, Xf = random_data(71)
    c = cj.cubic(g0, X0, gf, Xf, "double_geodesic", 1.5)
    lib = codegen.build([c.function], "test_casteljau_curve")
    ts = np.linspace(0, 1.5, 5)
    for t in ts:
        g, X, A = lib["curve"](t)
        assert np.abs(np.array(g) - c.pose(t)).max() < 1e-14
        assert np.abs(np.array(X).ravel() - c.twist(t)).max() < 1e-13
        assert np.abs(np.array(A).ravel() - c.acceleration(t)).max() < 1e-12


# -- bad input --------------------------------------------------------------------------------

def test_bad_input_raises_value_error():
    g0, X0, gf, Xf = random_data(80)
    bad_R = g0.copy()
    bad_R[:3, :3] *= 1.01
    cases = [
        lambda: cj.cubic(bad_R, X0, gf, Xf, "screw"),
        lambda: cj.cubic(g0, X0[:5], gf, Xf, "screw"),
        lambda: cj.cubic(g0, X0, gf[:3], Xf, "screw"),
        lambda: cj.cubic(g0, X0, gf, np.full(6, np.nan), "screw"),
        lambda: cj.cubic(g0, X0, gf, Xf, "geodesic"),
        lambda: cj.cubic(g0, X0, gf, Xf, "screw", T=0.0),
        lambda: cj.cubic(g0, X0, gf, Xf, "screw", T=-1.0),
        lambda: cj.cubic(g0, X0, gf, Xf, "screw", T=np.inf),
        lambda: cj.cubic(g0, [0, 0, 12.0, 0, 0, 0], gf, Xf, "screw"),  # leg rotates > pi
        lambda: cj.spline([g0, gf], [X0, Xf], [0.0, 0.0], "screw"),
        lambda: cj.spline([g0, gf, g0], [X0, Xf, X0], [0.0, 2.0, 1.0], "screw"),
        lambda: cj.spline([g0, gf], [X0, Xf, X0], [0.0, 1.0], "screw"),
        lambda: cj.spline([g0, bad_R], [X0, Xf], [0.0, 1.0], "double_geodesic"),
        lambda: cj.spline([g0], [X0], [0.0], "screw"),
        lambda: cj.spline([g0, gf], [X0, Xf], [[0.0, 1.0]], "screw"),
        lambda: cj.spline([g0, gf], [X0, Xf], [0.0, 1.0], "bezier"),
    ]
    not_raised = []
    for i, case in enumerate(cases):
        try:
            case()
            not_raised.append(i)
        except ValueError:
            pass
    assert not not_raised, f"no ValueError for cases {not_raised}"
    c = cj.cubic(g0, X0, gf, Xf, "screw", 2.0)
    for bad_t in (-0.1, 2.1, np.nan, "x", np.array([[1.0, np.inf]])):
        with pytest.raises(ValueError):
            c.pose(bad_t)
    assert c.pose(np.ones((2, 2))).shape == (2, 2, 4, 4)  # times of any shape: a batch
    for bad_dt in (0.0, -0.1, np.nan, "x"):
        with pytest.raises(ValueError):
            cj.sample_and_hold(c, bad_dt)
    with pytest.raises(ValueError):
        cj.sample_and_hold("not a curve", 0.1)
    with pytest.raises(ValueError):
        cj.sample_and_hold(c, 0.5).pose(2.5)
