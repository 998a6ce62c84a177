"""Accuracy of exp, log and the Jacobians against an independent 50-digit mpmath reference.

The reference never uses our closed forms: exp is mpmath's ``expm`` of the 4x4 matrix, the
Jacobians are the series ``sum_k (-ad_xi)^k / (k+1)!`` (``J_l``: ``+ad``) and their mpmath
inverses, and the logarithm of a float matrix is found by Newton's method on ``expm`` (the
correction is the Mercator series of ``log(I + N)``), with ``v = J_l(omega)^-1 p``. At angle pi the
axis sign of the logarithm is ambiguous, so both signs are references there.

Every value is checked in four evaluations of the same expression: the numpy front door, a
``casadi.Function`` built from SX symbols, one built from MX symbols, and the generated C.
Derivatives (CasADi ``jacobian``/``hessian``) are checked at exactly zero rotation, where IPOPT
evaluates them at rest-to-rest boundary conditions.

``python tests/test_accuracy.py`` prints the table of worst errors per angle.
"""

from __future__ import annotations

import functools

import casadi as ca
import mpmath as mp
import numpy as np
import pytest
from conftest import C_FUNCTIONS

from symse3 import se3, so3

TOL = 1e-12
DPS = 50
I3 = np.eye(3)

# ---------------------------------------------------------------- high-precision reference


def _mat(a) -> mp.matrix:
    """An exact mpmath copy of a float array (vectors become columns)."""
    a = np.asarray(a, dtype=float)
    return mp.matrix(a.reshape(a.shape[0], -1).tolist())


def _np(m) -> np.ndarray:
    return np.array(m.tolist(), dtype=float).squeeze()


def _skew(w) -> mp.matrix:
    return mp.matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _hat(xi) -> mp.matrix:
    H = mp.zeros(4, 4)
    H[:3, :3] = _skew(xi[:3])
    H[:3, 3] = xi[3:]
    return H


def _vee(L) -> mp.matrix:
    """The twist of a 4x4 matrix (skew part of the rotation block, translation column)."""
    w = [(L[2, 1] - L[1, 2]) / 2, (L[0, 2] - L[2, 0]) / 2, (L[1, 0] - L[0, 1]) / 2]
    return mp.matrix(w + [L[0, 3], L[1, 3], L[2, 3]])


def _ad(xi) -> mp.matrix:
    A = mp.zeros(6, 6)
    A[:3, :3] = A[3:, 3:] = _skew(xi[:3])
    A[3:, :3] = _skew(xi[3:])
    return A


def _phi1(A) -> mp.matrix:
    """sum_k A^k / (k+1)! (the Jacobian series), summed until the terms are below 1e-45."""
    n = A.rows
    total, power = mp.zeros(n, n), mp.eye(n)
    for k in range(400):
        term = power / mp.factorial(k + 1)
        total += term
        if k > 3 and mp.mnorm(term, 1) < mp.mpf(10) ** -45:
            return total
        power = power * A
    raise RuntimeError("series did not converge")


def _log_near_identity(X) -> mp.matrix:
    """Mercator series log(I + N), N = X - I, for X near I (the translation column may be large:
    the powers of N then shrink with those of the rotation block)."""
    N = X - mp.eye(X.rows)
    total, power = mp.zeros(X.rows, X.rows), mp.eye(X.rows)
    for k in range(1, 400):
        power = power * N
        term = power * ((-1) ** (k + 1) / mp.mpf(k))
        total += term
        if k > 1 and mp.mnorm(term, 1) < mp.mpf(10) ** -45:
            return total
    raise RuntimeError("log series did not converge")


def ref_log_so3(R, omega0) -> mp.matrix:
    """The rotation vector omega near omega0 with expm(omega^) = R (Newton, 50 digits)."""
    R, w = _mat(R), _mat(omega0)
    for _ in range(20):
        L = _log_near_identity(mp.expm(-_skew(w)) * R)  # R = exp(w) exp(dw)
        dw = mp.matrix([(L[2, 1] - L[1, 2]) / 2, (L[0, 2] - L[2, 0]) / 2, (L[1, 0] - L[0, 1]) / 2])
        w = w + mp.inverse(_phi1(-_skew(w))) * dw  # exp(w + J_r^-1 dw) = exp(w) exp(dw)
        if mp.norm(dw) < mp.mpf(10) ** -40:
            return w
    raise RuntimeError("Newton did not converge")


def ref_log_se3(g, omega0) -> mp.matrix:
    """The twist (omega, v) with expm(hat) = g, omega near omega0: v = J_l(omega)^-1 p."""
    w = ref_log_so3(np.asarray(g)[:3, :3], omega0)
    v = mp.lu_solve(_phi1(_skew(w)), _mat(np.asarray(g)[:3, 3]))
    return mp.matrix(list(w) + list(v))


# ---------------------------------------------------------------- the test points

ANGLES = [("0", 0.0), ("1e-12", 1e-12), ("1e-8", 1e-8), ("1e-4", 1e-4), ("0.5", 0.5),
          ("3.0", 3.0), ("pi-1e-6", np.pi - 1e-6), ("pi", np.pi), ("half-turn", None)]
# just below and above the switch points of the series (symse3._series: theta^2 = 0.01 and 0.25)
# and of the logarithm's series (sin^2 theta = 0.01), where the closed forms cancel most; and
# 2 pi/3, where an earlier logarithm switched to its near-pi branch
SWITCHES = [(f"{name}{sign}1e-9", value + float(sign + "1e-9"))
            for name, value in (("0.1", 0.1), ("asin(0.1)", np.arcsin(0.1)), ("0.5", 0.5),
                                ("2pi/3", 2 * np.pi / 3)) for sign in "-+"]
AXES = [np.array([1.0, 0.0, 0.0]), np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0),
        np.array([-0.3, 0.8, -0.52]) / np.linalg.norm([-0.3, 0.8, -0.52])]
TRANSLATIONS = [np.array([0.7, -1.2, 0.4]), np.array([-1.0, 0.3, 2.0])]


@functools.cache
def cases() -> list[dict]:
    """Every (angle, axis, translation): the inputs and their references (computed once)."""
    out = []
    with mp.workdps(DPS):
        for label, theta in ANGLES:
            for axis in AXES:
                for p in TRANSLATIONS:
                    out.append(_case(label, theta, axis, p))
        for label, theta in SWITCHES:
            for axis in AXES[1:]:
                out.append(_case(label, theta, axis, TRANSLATIONS[1]))
    return out


def _case(label, theta, axis, p) -> dict:
    c = {"label": label}
    if theta is None:  # the exact half-turn R = 2 a a^T - I: a logarithm test only
        g = np.eye(4)
        g[:3, :3] = 2 * np.outer(axis, axis) - I3
        g[:3, 3] = p
        omega0 = [np.pi * axis, -np.pi * axis]
    else:
        xi = np.concatenate([theta * axis, p])
        X = _mat(xi)
        W = _skew(X[:3])
        Jr3, Jr6 = _phi1(-W), _phi1(-_ad(X))
        E = mp.expm(_hat(X))
        c["xi"] = xi
        c["ref"] = {
            "so3_exp": _np(mp.expm(W)), "se3_exp": _np(E),
            "so3_right_jacobian": _np(Jr3), "so3_right_jacobian_inv": _np(mp.inverse(Jr3)),
            "so3_left_jacobian": _np(_phi1(W)), "so3_left_jacobian_inv": _np(mp.inverse(_phi1(W))),
            "se3_right_jacobian": _np(Jr6), "se3_right_jacobian_inv": _np(mp.inverse(Jr6)),
        }
        g = _np(E)
        omega0 = [xi[:3], -xi[:3]] if label == "pi" else [xi[:3]]
    c["g"] = g
    # the logarithm of the float matrix g (two references at pi, one elsewhere)
    c["log_refs"] = [_np(ref_log_se3(g, w0)) for w0 in omega0]
    return c


# ---------------------------------------------------------------- the four evaluations

def _input_shape(name):
    return C_FUNCTIONS[name].function().size_in(0)


@functools.cache
def _symbolic(name: str, sym) -> ca.Function:
    x = sym.sym("x", *_input_shape(name))
    return ca.Function(name, [x], [C_FUNCTIONS[name](x)])


def evaluate(backend: str, name: str, x, clib=None) -> np.ndarray:
    """``name`` (a key of C_FUNCTIONS) at x through numpy, SX, MX or the generated C."""
    if backend == "numpy":
        return np.asarray(C_FUNCTIONS[name](x))
    x = ca.DM(np.asarray(x, dtype=float).reshape(_input_shape(name), order="C"))
    if backend == "SX":
        return _symbolic(name, ca.SX)(x).full().squeeze()
    if backend == "MX":
        return _symbolic(name, ca.MX)(x).full().squeeze()
    return clib[name](x).full().squeeze()


BACKENDS = ["numpy", "SX", "MX", "C"]
VALUE_FUNCTIONS = ["so3_exp", "se3_exp"]
JACOBIANS = ["so3_right_jacobian", "so3_right_jacobian_inv", "so3_left_jacobian",
             "so3_left_jacobian_inv", "se3_right_jacobian", "se3_right_jacobian_inv"]


def value_errors(backend, name, clib=None) -> list[tuple[str, float]]:
    """(angle label, max abs error) of exp or a Jacobian at every case."""
    out = []
    for c in cases():
        if "xi" in c:
            x = c["xi"][:3] if name.startswith("so3") else c["xi"]
            err = np.max(np.abs(evaluate(backend, name, x, clib) - c["ref"][name]))
            out.append((c["label"], err))
    return out


def log_errors(backend, group, clib=None) -> list[tuple[str, float, float, float]]:
    """(label, error vs the nearest reference, |exp(log g) - g|, |omega| - pi) per case."""
    out = []
    for c in cases():
        g = c["g"] if group == "se3" else c["g"][:3, :3]
        refs = [r if group == "se3" else r[:3] for r in c["log_refs"]]
        xi = evaluate(backend, f"{group}_log", g, clib)
        err = min(np.max(np.abs(xi - r)) for r in refs)
        roundtrip = np.max(np.abs(evaluate(backend, f"{group}_exp", xi, clib) - g))
        out.append((c["label"], err, roundtrip, np.linalg.norm(xi[:3]) - np.pi))
    return out


# ---------------------------------------------------------------- tests: values


def test_reference_log_agrees_with_mpmath_logm():
    """The Newton reference is mpmath's own matrix logarithm where that is real (angle <= 3), up
    to the 1e-16 ambiguity of the log of a float matrix that is not exactly in SE(3)."""
    with mp.workdps(DPS):
        for c in cases()[::3]:
            if c["label"] in ("1e-8", "0.5", "3.0"):
                ref = _np(_vee(mp.logm(_mat(c["g"]))))
                assert np.max(np.abs(ref - c["log_refs"][0])) < 1e-15


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", VALUE_FUNCTIONS + JACOBIANS)
def test_exp_and_jacobians_match_reference(backend, name, clib):
    errs = value_errors(backend, name, clib)
    worst = max(errs, key=lambda e: e[1])
    assert worst[1] <= TOL, f"{name} via {backend}: error {worst[1]:.3g} at angle {worst[0]}"


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("group", ["so3", "se3"])
def test_log_matches_reference_and_inverts_exp(backend, group, clib):
    for label, err, roundtrip, excess in log_errors(backend, group, clib):
        assert err <= TOL, f"{group}.log via {backend} at angle {label}: error {err:.3g}"
        assert roundtrip <= TOL, f"exp(log g) != g at angle {label}: {roundtrip:.3g}"
        # principal branch, up to the rounding of |theta * axis| (a few ulp of pi)
        assert excess <= 4 * np.spacing(np.pi), f"|omega| - pi = {excess:.3g} at angle {label}"


# beyond the principal range: exp reduces the angle by multiples of 2 pi before its polynomials
LARGE_ANGLES = [3.5, 2 * np.pi - 1e-6, 2 * np.pi, 2 * np.pi + 1e-6, 10.0, 100.0, 1e4]


@functools.cache
def large_angle_cases():
    axis, p = AXES[1], TRANSLATIONS[1]
    with mp.workdps(120):  # expm of a 1e4 rad twist needs the extra digits
        return [(theta, np.concatenate([theta * axis, p]),
                 _np(mp.expm(_hat(_mat(np.concatenate([theta * axis, p]))))))
                for theta in LARGE_ANGLES]


@pytest.mark.parametrize("backend", BACKENDS)
def test_exp_beyond_pi_matches_reference(backend, clib):
    for theta, xi, ref in large_angle_cases():
        for name, x, r in (("se3_exp", xi, ref), ("so3_exp", xi[:3], ref[:3, :3])):
            err = np.max(np.abs(evaluate(backend, name, x, clib) - r))
            assert err <= TOL, f"{name} via {backend} at angle {theta:g}: error {err:.3g}"


@pytest.mark.parametrize("backend", BACKENDS)
def test_jacobians_beyond_pi_match_reference(backend, clib):
    """The Jacobians (not their inverses, singular at 2 pi) up to 10 rad."""
    for theta, xi, _ in large_angle_cases():
        if theta > 10:
            continue
        with mp.workdps(DPS):
            X = _mat(xi)
            refs = {"se3_right_jacobian": _np(_phi1(-_ad(X))),
                    "so3_right_jacobian": _np(_phi1(-_skew(X[:3]))),
                    "so3_left_jacobian": _np(_phi1(_skew(X[:3])))}
        for name, r in refs.items():
            x = xi if name.startswith("se3") else xi[:3]
            err = np.max(np.abs(evaluate(backend, name, x, clib) - r))
            assert err <= TOL, f"{name} via {backend} at angle {theta:g}: error {err:.3g}"


def test_half_angle_sincos_is_accurate_relative_to_the_result():
    """The polynomial sin/cos of the half angle (no libm in the generated C), with one common
    sign: up to pi within a few ulp relative to the true values, also where those are tiny (so
    the tiny skew part of exp(float pi a) is right); beyond pi, after the reduction by 2 pi,
    within a few ulp of 1."""
    from symse3._series import half_angle_sincos

    th = ca.SX.sym("th")
    f = ca.Function("f", [th], [*half_angle_sincos(th)])
    angles = np.concatenate([np.random.default_rng(3).uniform(0, np.pi, 300),
                             np.random.default_rng(4).uniform(np.pi, 100, 300),
                             [0.0, 1e-300, 1e-8, np.pi, np.nextafter(np.pi, 4), 2 * np.pi,
                              3 * np.pi, 1e4]])
    sh, ch = (out.full().ravel() for out in f.map(len(angles))(angles))
    with mp.workdps(DPS):
        for x, s, c in zip(angles, sh, ch, strict=True):
            ref_s, ref_c = mp.sin(mp.mpf(x) / 2), mp.cos(mp.mpf(x) / 2)
            sign = 1 if s * ref_s + c * ref_c > 0 else -1
            for got, ref in ((s, ref_s), (c, ref_c)):
                scale = abs(ref) if x <= np.pi else 1
                assert abs(sign * got - ref) <= 4 * 2.0 ** -52 * scale + 1e-300, (x, got, ref)


def test_quadrant_angle_matches_atan2():
    """The polynomial atan2 of the logarithm (first quadrant): within a few ulp relative to the
    angle near 0 and of pi/2 elsewhere, on both sides of its sector boundaries pi/8, 3 pi/8,
    and at the axes."""
    from symse3._series import quadrant_angle

    y, x = ca.SX.sym("y"), ca.SX.sym("x")
    f = ca.Function("f", [y, x], [quadrant_angle(y, x)])
    phi = np.concatenate([np.random.default_rng(5).uniform(0, np.pi / 2, 400),
                          [0.0, 1e-300, 1e-12, np.pi / 8, 3 * np.pi / 8, np.pi / 2],
                          np.pi / 8 + np.array([-1e-15, 1e-15]),
                          3 * np.pi / 8 + np.array([-1e-15, 1e-15])])
    ys, xs = np.sin(phi) * 1.7, np.cos(phi) * 1.7  # any length
    got = f.map(len(phi))(ys, xs).full().ravel()
    with mp.workdps(DPS):
        for yy, xx, g in zip(ys, xs, got, strict=True):
            ref = mp.atan2(mp.mpf(yy), mp.mpf(xx))
            assert abs(g - ref) <= 4 * 2.0 ** -52 * min(abs(ref), 1) + 1e-300, (yy, xx, g, ref)


def test_log_at_pi_is_principal_with_positive_skew_sign():
    """At an exact half-turn the skew part vanishes; the branch is still |omega| = pi."""
    for axis in AXES + [np.array([0.6, -0.8, 0.0]), np.array([-0.36, 0.48, 0.8])]:
        R = 2 * np.outer(axis, axis) - I3
        w = so3.log(R)
        assert abs(np.linalg.norm(w) - np.pi) < 1e-15
        assert min(np.max(np.abs(w - np.pi * axis)), np.max(np.abs(w + np.pi * axis))) < 1e-15
        # documented branch choice: the first axis component is positive (where it is not zero
        # to rounding; every axis here has a_0 != 0)
        assert w[0] > 0
        # float pi is just below pi: the skew part then fixes the sign, for both signs
        for sign in (1, -1):
            np.testing.assert_allclose(so3.log(so3.exp(sign * np.pi * axis)), sign * np.pi * axis,
                                       rtol=0, atol=1e-15)


# ---------------------------------------------------------------- tests: derivatives

ZERO_ROTATION = [np.zeros(6), np.array([0, 0, 0, 0.7, -1.2, 0.4])]
WEIGHTS = np.random.default_rng(7).normal(size=(4, 4))
COVEC = np.array([0.3, -1.1, 0.8, 0.5, 0.9, -0.4])


def _mp_hessian(fun, x0):
    """Gradient and Hessian of a scalar mpmath function by central differences (50 digits):
    the truncation error is O(h^2) = 1e-30, the rounding error 1e-50 / h^2 = 1e-20."""
    n, h = len(x0), mp.mpf(10) ** -15
    e = [mp.matrix([h if k == i else 0 for k in range(n)]) for i in range(n)]
    x0 = _mat(x0)
    grad = [(fun(x0 + e[i]) - fun(x0 - e[i])) / (2 * h) for i in range(n)]
    hess = np.zeros((n, n))
    for i in range(n):
        for j in range(i, n):
            d = (fun(x0 + e[i] + e[j]) - fun(x0 + e[i] - e[j]) - fun(x0 - e[i] + e[j])
                 + fun(x0 - e[i] - e[j])) / (4 * h * h)
            hess[i, j] = hess[j, i] = float(d)
    return np.array([float(g) for g in grad]), hess


def _ad_hessian(expr_of, n=6, sym=ca.SX):
    x = sym.sym("x", n)
    s = expr_of(x)
    H, g = ca.hessian(s, x)
    return ca.Function("h", [x], [s, g, H])


@pytest.mark.parametrize("xi0", ZERO_ROTATION, ids=["identity", "pure-translation"])
def test_hessian_of_exp_at_zero_rotation(xi0):
    f = _ad_hessian(lambda x: ca.sum1(ca.sum2(WEIGHTS * se3.exp(x))))
    _, g, H = (v.full() for v in f(xi0))
    with mp.workdps(DPS):
        g_ref, H_ref = _mp_hessian(
            lambda x: mp.fsum(WEIGHTS[i, j] * v for (i, j), v in np.ndenumerate(
                np.array(mp.expm(_hat(x)).tolist()))), xi0)
    assert np.all(np.isfinite(H))
    np.testing.assert_allclose(g.ravel(), g_ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(H, H_ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("p", [np.zeros(3), np.array([0.7, -1.2, 0.4])], ids=["I", "(I, p)"])
def test_hessian_of_log_at_zero_rotation(p):
    """d^2/dd^2 of c . log(g exp(d)) at d = 0 for g = (I, p): AD vs 50-digit differences."""
    g = np.eye(4)
    g[:3, 3] = p
    f = _ad_hessian(lambda d: ca.dot(COVEC, se3.log(se3.compose(g, se3.exp(d)))))
    _, grad, H = (v.full() for v in f(np.zeros(6)))
    with mp.workdps(DPS):
        gm = _mat(g)
        g_ref, H_ref = _mp_hessian(
            lambda d: mp.fsum(c * v for c, v in zip(
                COVEC, _vee(_log_near_identity(gm * mp.expm(_hat(d)))), strict=True)),
            np.zeros(6))
    assert np.all(np.isfinite(H))
    np.testing.assert_allclose(grad.ravel(), g_ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(H, H_ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
@pytest.mark.parametrize("xi0", ZERO_ROTATION, ids=["identity", "pure-translation"])
def test_hessian_of_log_exp_is_exact_at_zero_rotation(xi0, sym):
    """|log(exp(x))|^2 = |x|^2 near zero rotation: gradient 2x, Hessian 2I exactly (known value),
    through SX and through MX (IPOPT problems are often built from MX)."""
    f = _ad_hessian(lambda x: ca.sumsqr(se3.log(se3.exp(x))), sym=sym)
    s, g, H = (v.full() for v in f(xi0))
    assert abs(s.item() - xi0 @ xi0) < 1e-15
    np.testing.assert_allclose(g.ravel(), 2 * xi0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(H, 2 * np.eye(6), rtol=0, atol=1e-14)
    f3 = _ad_hessian(lambda w: ca.sumsqr(so3.log(so3.exp(w))), n=3, sym=sym)
    _, g3, H3 = (v.full() for v in f3(np.zeros(3)))
    np.testing.assert_allclose(H3, 2 * I3, rtol=0, atol=1e-14)


@pytest.mark.parametrize("label", ["0", "1e-8", "1e-4", "0.5", "3.0", "pi-1e-6", "pi"])
def test_derivatives_finite_at_every_test_angle(label):
    """jacobian and hessian of scalars of every function are finite (never NaN) at each angle."""
    c = next(c for c in cases() if c["label"] == label)
    x = ca.SX.sym("x", 6)
    s = (ca.sum1(ca.sum2(WEIGHTS * se3.exp(x))) + ca.sum1(ca.sum2(se3.right_jacobian(x)))
         + ca.sum1(ca.sum2(se3.right_jacobian_inv(x))))
    H, g = ca.hessian(s, x)
    G = ca.SX.sym("G", 4, 4)
    sl = ca.dot(COVEC, se3.log(G))
    Hl, gl = ca.hessian(sl, ca.vec(G))
    vals = [ca.Function("f", [x], [H, g])(c["xi"]), ca.Function("f", [G], [Hl, gl])(c["g"])]
    for out in vals:
        for v in out:
            assert np.all(np.isfinite(v.full())), f"non-finite derivative at angle {label}"


LOG_POINTS = [np.array([0, 0, 0, 0.7, -1.2, 0.4]), np.zeros(6), np.array([1e-9, 0, 0, 1, 1, 1]),
              np.concatenate([0.5 * AXES[1], [1, -2, 0.5]]),
              np.concatenate([3.0 * AXES[2], [0.3, 0.2, -1]]),
              np.concatenate([(np.pi - 1e-6) * AXES[1], [0.7, -1.2, 0.4]])]


@pytest.mark.parametrize("xi", LOG_POINTS, ids=lambda x: f"angle={np.linalg.norm(x[:3]):.3g}")
def test_ad_jacobian_of_log_is_right_jacobian_inv(xi):
    """d/dd log(g exp(d)) at d = 0 is J_r(log g)^-1 (AD vs ours vs the mpmath series)."""
    g = se3.exp(xi)
    d = ca.SX.sym("d", 6)
    J = ca.Function("J", [d], [ca.jacobian(se3.log(se3.compose(g, se3.exp(d))), d)])(0).full()
    with mp.workdps(DPS):
        ref = _np(mp.inverse(_phi1(-_ad(ref_log_se3(g, xi[:3])))))
    np.testing.assert_allclose(J, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(J, se3.right_jacobian_inv(se3.log(g)), rtol=0, atol=1e-12)
    # the same on SO(3)
    w = ca.SX.sym("w", 3)
    R = g[:3, :3]
    J3 = ca.Function("J", [w], [ca.jacobian(so3.log(R @ so3.exp(w)), w)])(0).full()
    np.testing.assert_allclose(J3, ref[:3, :3], rtol=0, atol=1e-12)


@pytest.mark.parametrize("xi", LOG_POINTS + [np.concatenate([np.pi * AXES[0], [1, 2, 3]])],
                         ids=lambda x: f"angle={np.linalg.norm(x[:3]):.3g}")
def test_ad_jacobian_of_exp_is_right_jacobian(xi):
    """d/dd exp(xi + d) at d = 0 is exp(xi) hat(J_r(xi) e_i), column by column."""
    d = ca.SX.sym("d", 6)
    J = ca.Function("J", [d], [ca.jacobian(ca.vec(se3.exp(xi + d)), d)])(0).full()
    with mp.workdps(DPS):
        X = _mat(xi)
        E, Jr = mp.expm(_hat(X)), _phi1(-_ad(X))
        cols = [_np(E * _hat(Jr[:, i])).ravel(order="F") for i in range(6)]
    np.testing.assert_allclose(J, np.array(cols).T, rtol=0, atol=1e-12)
    # and J_r from the lead's closed form gives the same columns
    g, Jr_ours = se3.exp(xi), se3.right_jacobian(xi)
    ours = np.array([(g @ se3.hat(Jr_ours[:, i])).ravel(order="F") for i in range(6)]).T
    np.testing.assert_allclose(J, ours, rtol=0, atol=1e-12)


# ---------------------------------------------------------------- the report table


def error_table(clib) -> str:
    """Markdown table: worst value and Jacobian error per angle and evaluation."""
    worst: dict[tuple[str, str, str], float] = {}

    def note(label, backend, what, err):
        key = (label, backend, what)
        worst[key] = max(worst.get(key, 0.0), float(err))

    for backend in BACKENDS:
        for name in VALUE_FUNCTIONS:
            for label, err in value_errors(backend, name, clib):
                note(label, backend, "value", err)
        for group in ("so3", "se3"):
            for label, err, roundtrip, _ in log_errors(backend, group, clib):
                note(label, backend, "value", max(err, roundtrip))
        for name in JACOBIANS:
            for label, err in value_errors(backend, name, clib):
                note(label, backend, "jacobian", err)
    head = " | ".join(f"{b} value | {b} Jac." for b in BACKENDS)
    lines = [f"| angle | {head} |", "|---" * (1 + 2 * len(BACKENDS)) + "|"]
    for label, _ in ANGLES + SWITCHES:
        cells = []
        for b in BACKENDS:
            for what in ("value", "jacobian"):
                e = worst.get((label, b, what))
                cells.append("—" if e is None else f"{e:.1e}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    import tempfile

    from symse3 import codegen

    with tempfile.TemporaryDirectory() as tmp:
        lib = codegen.build([f.function() for f in C_FUNCTIONS.values()], "accuracy_table",
                            directory=tmp)
        print("Worst absolute error vs the 50-digit mpmath reference (exp and log values incl.")
        print("exp(log g) - g; right/left Jacobians and inverses), over 3 axes x 2 translations")
        print("(2 axes x 1 translation at the switch points):")
        print(error_table(lib))
