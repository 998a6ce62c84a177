"""SE(3): group and algebra identities, Jacobians vs finite differences, Pinocchio
cross-checks after the (omega, v) <-> (v, omega) conversion, bad input, project."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from conftest import central_differences, poses, rotvecs, translations, twists
from hypothesis import given, settings

from symse3 import se3, so3

I6 = np.eye(6)
FEW = settings(max_examples=30)


def _bracket(X, Y):
    """The matrix commutator of se(3) elements, as a twist: the definition of ad."""
    A, B = se3.hat(X), se3.hat(Y)
    return se3.vee(A @ B - B @ A)


# ---------------------------------------------------------------- hat, vee, conventions


@FEW
@given(xi=twists())
def test_hat_layout_and_vee_round_trip(xi):
    X = se3.hat(xi)
    np.testing.assert_array_equal(X[:3, :3], so3.hat(xi[:3]))
    np.testing.assert_array_equal(X[:3, 3], xi[3:])
    np.testing.assert_array_equal(X[3], np.zeros(4))
    np.testing.assert_array_equal(se3.vee(X), xi)


@FEW
@given(g=poses, xi=twists())
def test_Ad_is_conjugation(g, xi):
    """Ad_g X = (g X^ g^-1)^v with Ad_g = [[R, 0], [p^ R, R]] (eq. 3)."""
    np.testing.assert_allclose(se3.Ad(g) @ xi, se3.vee(g @ se3.hat(xi) @ np.linalg.inv(g)),
                               atol=1e-13)
    R, p = g[:3, :3], g[:3, 3]
    np.testing.assert_allclose(se3.Ad(g)[3:, :3], so3.hat(p) @ R, atol=1e-15)


@FEW
@given(X=twists(), Y=twists())
def test_ad_is_the_matrix_commutator(X, Y):
    """ad_X Y = [X, Y] = XY - YX with ad_X = [[omega^, 0], [v^, omega^]] (eq. 3)."""
    np.testing.assert_allclose(se3.ad(X) @ Y, _bracket(X, Y), atol=1e-13)


@FEW
@given(X=twists(), Y=twists(), Z=twists())
def test_jacobi_identity(X, Y, Z):
    ad = se3.ad
    total = ad(X) @ ad(Y) @ Z + ad(Y) @ ad(Z) @ X + ad(Z) @ ad(X) @ Y
    np.testing.assert_allclose(total, np.zeros(6), atol=1e-12)


@FEW
@given(g=poses, h=poses)
def test_Ad_is_a_homomorphism(g, h):
    np.testing.assert_allclose(se3.Ad(g @ h), se3.Ad(g) @ se3.Ad(h), atol=1e-13)
    np.testing.assert_allclose(se3.Ad(se3.inv(g)), np.linalg.inv(se3.Ad(g)), atol=1e-12)


@FEW
@given(g=poses, X=twists())
def test_Ad_ad_Ad_inverse_is_ad_of_Ad(g, X):
    A = se3.Ad(g)
    np.testing.assert_allclose(A @ se3.ad(X) @ np.linalg.inv(A), se3.ad(A @ X), atol=1e-12)


@FEW
@given(g=poses, X=twists())
def test_exp_of_Ad_is_conjugate_of_exp(g, X):
    np.testing.assert_allclose(se3.exp(se3.Ad(g) @ X), g @ se3.exp(X) @ se3.inv(g), atol=1e-12)


@FEW
@given(X=twists(), Y=twists(), eta=twists())
def test_coad_is_ad_transpose_and_the_dual_action(X, Y, eta):
    """coad(X) = ad_X^T: (Y ; coad(X) eta) = (ad_X Y ; eta), the pairing of eq. (9)."""
    np.testing.assert_array_equal(se3.coad(X), se3.ad(X).T)
    assert abs(Y @ (se3.coad(X) @ eta) - (se3.ad(X) @ Y) @ eta) < 1e-12


@FEW
@given(w=rotvecs(), v=translations)
def test_coad_signs_of_eq_11(w, v):
    """The matrix printed in eq. (11): [[-omega^, -v^], [0, -omega^]], and its two checks:
    coad(X) X = (0, v x omega) (after eq. 11, M_dg with alpha = beta = 1) and Euler's rigid-body
    equation I omegadot = (I omega) x omega for X = (omega, 0), M = diag(I, m)."""
    X = np.concatenate([w, v])
    W, V = so3.hat(w), so3.hat(v)
    np.testing.assert_array_equal(se3.coad(X), np.block([[-W, -V], [np.zeros((3, 3)), -W]]))
    np.testing.assert_allclose(se3.coad(X) @ X, np.concatenate([np.zeros(3), np.cross(v, w)]),
                               atol=1e-14)
    inertia = np.diag([0.3, 0.5, 0.9])
    M = np.block([[inertia, np.zeros((3, 3))], [np.zeros((3, 3)), 2.0 * np.eye(3)]])
    rhs = se3.coad(np.concatenate([w, np.zeros(3)])) @ M @ np.concatenate([w, np.zeros(3)])
    np.testing.assert_allclose(rhs[:3], np.cross(inertia @ w, w), atol=1e-14)


@FEW
@given(g=poses)
def test_coadjoint_of_eq_11(g):
    """Ad*_{g^-1} = Ad_g^-T = [[R, p^ R], [0, R]] (eq. 11)."""
    R, p = g[:3, :3], g[:3, 3]
    expected = np.block([[R, so3.hat(p) @ R], [np.zeros((3, 3)), R]])
    np.testing.assert_allclose(np.linalg.inv(se3.Ad(g)).T, expected, atol=1e-13)


# ---------------------------------------------------------------- group operations


@FEW
@given(g=poses, h=poses)
def test_inverse_and_compose(g, h):
    np.testing.assert_allclose(se3.inv(g), np.linalg.inv(g), atol=1e-13)
    np.testing.assert_allclose(se3.compose(g, se3.inv(g)), np.eye(4), atol=1e-14)
    np.testing.assert_allclose(se3.compose(g, h), g @ h, atol=1e-14)
    np.testing.assert_array_equal(se3.pose(se3.rotation(g), se3.translation(g)), g)


@FEW
@given(g=poses)
def test_exp_of_log_is_identity_also_at_pi(g):
    xi = se3.log(g)
    np.testing.assert_allclose(se3.exp(xi), g, atol=1e-12)
    assert np.linalg.norm(xi[:3]) <= np.pi + 4 * np.spacing(np.pi)


@FEW
@given(xi=twists(max_angle=np.pi - 1e-6))
def test_log_of_exp_is_identity_inside_injectivity_radius(xi):
    np.testing.assert_allclose(se3.log(se3.exp(xi)), xi, atol=1e-10)


@FEW
@given(xi=twists())
def test_exp_is_the_matrix_exponential(xi):
    """exp against the truncated power series of the 4x4 matrix (scaled and squared)."""
    X = se3.hat(xi) / 16
    E, term = np.eye(4), np.eye(4)
    for k in range(1, 20):
        term = term @ X / k
        E = E + term
    np.testing.assert_allclose(se3.exp(xi), np.linalg.matrix_power(E, 16), atol=1e-12)


# ---------------------------------------------------------------- Jacobians


@FEW
@given(xi=twists())
def test_right_jacobian_vs_finite_differences(xi):
    """exp(xi + d) = exp(xi) exp(J_r(xi) d) + O(|d|^2)."""
    g_inv = se3.inv(se3.exp(xi))
    J = central_differences(lambda x: se3.log(g_inv @ se3.exp(x)), xi)
    np.testing.assert_allclose(se3.right_jacobian(xi), J, atol=1e-8)


@FEW
@given(xi=twists(max_angle=np.pi - 1e-2))
def test_right_jacobian_inv_is_derivative_of_log(xi):
    """log(g exp(d)) = log(g) + J_r(log g)^-1 d + O(|d|^2)."""
    g = se3.exp(xi)
    J = central_differences(lambda d: se3.log(g @ se3.exp(d)), np.zeros(6))
    np.testing.assert_allclose(se3.right_jacobian_inv(se3.log(g)), J, atol=1e-8)


@FEW
@given(xi=twists())
def test_right_jacobian_is_the_ad_series_and_inverts(xi):
    """J_r(xi) = sum_k (-ad_xi)^k / (k+1)!, J_r J_r^-1 = I and J_r(xi) xi = xi."""
    A = -se3.ad(xi)
    series, term = np.zeros((6, 6)), np.eye(6)
    for k in range(60):
        series += term
        term = term @ A / (k + 2)
    J = se3.right_jacobian(xi)
    np.testing.assert_allclose(J, series, atol=1e-12)
    np.testing.assert_allclose(J @ se3.right_jacobian_inv(xi), I6, atol=1e-12)
    np.testing.assert_allclose(J @ xi, xi, atol=1e-13)


# ---------------------------------------------------------------- Pinocchio (v, omega) order


def _jr_series(xi) -> np.ndarray:
    """J_r(xi) = sum_k (-ad xi)^k / (k+1)!, summed in floats (40 terms: enough for |ad| < 10)."""
    series, term = np.zeros((6, 6)), np.eye(6)
    for k in range(40):
        series += term / np.prod(np.arange(1, k + 2, dtype=float))
        term = term @ (-se3.ad(xi))
    return series


@FEW
@given(xi=twists())
def test_exp_and_jexp_against_pinocchio(xi):
    nu = se3.to_pin(xi)
    np.testing.assert_allclose(se3.exp(xi), pin.exp6(nu).homogeneous, atol=1e-13)
    # Pinocchio's Jexp6 is itself inexact at small angles: 2.8e-5 off at omega = (0, 0, 1.5e-4),
    # v = (0, 0, 1) (cancellation just above its series switch), 1.1e-9 at |omega| = 2^-8.
    # So ours is held to the series, and to Pinocchio within Pinocchio's own error.
    ours, series = se3.right_jacobian(xi), _jr_series(xi)
    np.testing.assert_allclose(ours, series, atol=1e-13)
    pin_error = np.abs(pin.Jexp6(nu) - se3.operator_to_pin(series)).max()
    np.testing.assert_allclose(se3.operator_to_pin(ours), pin.Jexp6(nu), atol=1e-8 + pin_error)


def test_jlog_where_pinocchio_is_inexact_matches_the_series():
    """Found by hypothesis: Pinocchio's Jlog6 is 9.8e-9 off the series at |omega| = 2^-9."""
    xi = np.array([0.0, 0.0, 2.0 ** -9, 0.0, 0.0, 1.0])
    series = np.linalg.inv(_jr_series(xi))
    np.testing.assert_allclose(se3.right_jacobian_inv(xi), series, atol=1e-15)
    assert np.abs(pin.Jlog6(pin.SE3(se3.exp(xi))) - se3.operator_to_pin(series)).max() > 5e-9


@pytest.mark.parametrize("theta", [2.0 ** -8, 1.5e-4])
def test_jexp_where_pinocchio_is_inexact_matches_the_series(theta):
    xi = np.array([0.0, 0.0, theta, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(se3.right_jacobian(xi), _jr_series(xi), atol=1e-15)
    assert np.abs(pin.Jexp6(se3.to_pin(xi)) - se3.operator_to_pin(_jr_series(xi))).max() > 1e-9


@FEW
@given(g=poses)
def test_log_and_jlog_against_pinocchio(g):
    xi = se3.log(g)
    M = pin.SE3(g)
    if np.linalg.norm(xi[:3]) < np.pi - 1e-6:  # at pi the two logarithms may differ in sign
        np.testing.assert_allclose(se3.to_pin(xi), pin.log6(M).vector, atol=1e-11)
        # Pinocchio's Jlog6 is inexact at small angles too: 9.8e-9 off at omega = (0, 0, 2^-9),
        # v = (0, 0, 1). Ours is held to the inverse of the series, and to Pinocchio within
        # Pinocchio's own error.
        ours, series = se3.right_jacobian_inv(xi), np.linalg.inv(_jr_series(xi))
        np.testing.assert_allclose(ours, series, atol=1e-12)
        pin_error = np.abs(pin.Jlog6(M) - se3.operator_to_pin(series)).max()
        np.testing.assert_allclose(se3.operator_to_pin(ours), pin.Jlog6(M), atol=1e-9 + pin_error)
    else:  # Pinocchio's log is a logarithm too
        np.testing.assert_allclose(se3.exp(se3.from_pin(pin.log6(M).vector)), g, atol=1e-12)


@FEW
@given(g=poses, xi=twists())
def test_Ad_ad_coad_against_pinocchio(g, xi):
    """Pinocchio's SE3.action is Ad, Motion.action is ad, and its dual action (ad*) is
    -ad^T = -coad: our coad is the matrix printed in eq. (11), not its label."""
    m = pin.Motion(se3.to_pin(xi))
    np.testing.assert_allclose(se3.operator_to_pin(se3.Ad(g)), pin.SE3(g).action, atol=1e-14)
    np.testing.assert_allclose(se3.operator_to_pin(se3.ad(xi)), m.action, atol=1e-14)
    np.testing.assert_allclose(se3.operator_to_pin(se3.coad(xi)), -m.dualAction, atol=1e-14)


def test_order_conversions():
    xi = np.arange(6.0)
    np.testing.assert_array_equal(se3.to_pin(xi), [3, 4, 5, 0, 1, 2])
    np.testing.assert_array_equal(se3.from_pin(se3.to_pin(xi)), xi)
    J = np.arange(18.0).reshape(6, 3)  # a (6, n) Jacobian: rows permuted
    np.testing.assert_array_equal(se3.to_pin(J), np.vstack([J[3:], J[:3]]))
    A = np.arange(36.0).reshape(6, 6)
    np.testing.assert_array_equal(se3.operator_from_pin(se3.operator_to_pin(A)), A)
    np.testing.assert_array_equal(se3.operator_to_pin(A) @ se3.to_pin(xi), se3.to_pin(A @ xi))
    x = ca.SX.sym("x", 6)
    assert ca.Function("f", [x], [se3.to_pin(x)])(xi).full().ravel().tolist() == [3, 4, 5, 0, 1, 2]
    with pytest.raises(ValueError, match="6 rows"):
        se3.to_pin(np.zeros(5))
    with pytest.raises(ValueError, match="6 rows"):
        se3.from_pin(np.array([np.nan] * 6))
    with pytest.raises(ValueError, match="6x6"):
        se3.operator_to_pin(np.zeros((6, 5)))


# ---------------------------------------------------------------- symbolic front door


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_symbolic_inputs_give_expressions_equal_to_numbers(sym):
    xi = np.array([0.3, -1.2, 0.5, 1.0, -0.4, 2.0])
    g, h = se3.exp(xi), se3.exp(-0.7 * xi[::-1])
    x, G, K = sym.sym("x", 6), sym.sym("G", 4, 4), sym.sym("K", 4, 4)
    for fun in (se3.hat, se3.exp, se3.ad, se3.coad, se3.right_jacobian, se3.right_jacobian_inv):
        expr = fun(x)
        assert isinstance(expr, sym)
        np.testing.assert_allclose(ca.Function("f", [x], [expr])(xi).full(), fun(xi), atol=1e-15)
    for fun in (se3.log, se3.inv, se3.Ad, se3.rotation, se3.translation):
        got = ca.Function("f", [G], [fun(G)])(g).full().squeeze()
        np.testing.assert_allclose(got, fun(g), atol=1e-15)
    got = ca.Function("f", [G, K], [se3.compose(G, K)])(g, h).full()
    np.testing.assert_allclose(got, se3.compose(g, h), atol=1e-15)
    # mixed numeric and symbolic arguments
    got = ca.Function("f", [K], [se3.compose(g, K)])(h).full()
    np.testing.assert_allclose(got, g @ h, atol=1e-14)


# ---------------------------------------------------------------- bad input


def _pose_with(**change):
    g = se3.exp([0.3, -0.2, 0.1, 1.0, 2.0, 3.0])
    for key, value in change.items():
        if key == "last_row":
            g[3] = value
        if key == "R":
            g[:3, :3] = value
    return g


@pytest.mark.parametrize("fun, arg, expected", [
    (se3.exp, np.zeros(5), "twist \\(omega, v\\) of shape \\(6,\\)"),
    (se3.exp, np.zeros((6, 5)), "twist"),  # (6, 6) is a batch of six
    (se3.ad, np.zeros(3), "twist"),
    (se3.right_jacobian, [0.0] * 7, "twist"),
    (se3.log, np.eye(3), "4x4 homogeneous pose"),
    (se3.Ad, np.eye(4)[:3], "4x4 homogeneous pose"),
    (se3.exp, [0, 0, 0, np.nan, 0, 0], "finite"),
    (se3.right_jacobian_inv, [0, 0, np.inf, 0, 0, 0], "finite"),
    (se3.log, _pose_with(last_row=[0, 0, 0, 2.0]), "last row of a pose must be \\[0, 0, 0, 1\\]"),
    (se3.inv, _pose_with(last_row=[0, 1e-6, 0, 1.0]), "last row"),
    (se3.log, _pose_with(R=np.diag([1.0, -1.0, 1.0])), "det R = \\+1"),
    (se3.log, _pose_with(R=1.01 * np.eye(3)), "rotation block"),
    (se3.Ad, _pose_with(R=so3.exp([0.1, 0.2, 0.3]) + 1e-7), "R\\^T R = I"),
    (se3.vee, np.diag([1.0, 0, 0, 0]), "skew-symmetric"),
    (se3.vee, np.eye(4), "last row of an se\\(3\\) matrix must be 0"),
])
def test_bad_numeric_input_raises_value_error(fun, arg, expected):
    with pytest.raises(ValueError, match=expected):
        fun(arg)


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_bad_symbolic_shape_raises_value_error(sym):
    with pytest.raises(ValueError, match="twist"):
        se3.exp(sym.sym("x", 3))
    with pytest.raises(ValueError, match="pose"):
        se3.log(sym.sym("g", 3, 3))
    with pytest.raises(ValueError, match="pose"):
        se3.compose(sym.sym("g", 4, 4), sym.sym("h", 4, 3))


@FEW
@given(g=poses)
def test_project_repairs_drifted_poses(g):
    drifted = g.copy()
    drifted[:3, :3] += 1e-6 * np.cos(np.arange(9.0)).reshape(3, 3)
    drifted[3] = [0, 0, 0, 1.0 + 1e-6]
    with pytest.raises(ValueError):
        se3.log(drifted)
    P = se3.project(drifted)
    np.testing.assert_array_equal(P[3], [0, 0, 0, 1])
    np.testing.assert_array_equal(P[:3, 3], g[:3, 3])
    assert np.max(np.abs(P - g)) < 1e-5
    np.testing.assert_allclose(se3.exp(se3.log(P)), P, atol=1e-12)  # accepted now
    with pytest.raises(ValueError, match="4x4"):
        se3.project(np.eye(3))
