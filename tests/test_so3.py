"""SO(3): identities, Jacobians vs finite differences, Pinocchio cross-checks, bad input."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from conftest import central_differences, rotvecs, unit_axes
from hypothesis import example, given, settings
from hypothesis import strategies as st

from symse3 import se3, so3

I3 = np.eye(3)
FEW = settings(max_examples=30)


def _is_rotation(R, tol=1e-14):
    return np.max(np.abs(R.T @ R - I3)) < tol and abs(np.linalg.det(R) - 1) < tol


# ---------------------------------------------------------------- identities


@FEW
@given(w=rotvecs(), s=rotvecs())
def test_hat_is_cross_product_and_vee_inverts_it(w, s):
    np.testing.assert_allclose(so3.hat(w) @ s, np.cross(w, s), atol=1e-15)
    np.testing.assert_array_equal(so3.vee(so3.hat(w)), w)
    np.testing.assert_array_equal(so3.hat(w), -so3.hat(w).T)


@FEW
@given(w=rotvecs())
def test_exp_is_a_rotation_and_exp_of_minus_is_transpose(w):
    R = so3.exp(w)
    assert _is_rotation(R)
    np.testing.assert_allclose(so3.exp(-w), R.T, atol=1e-15)
    np.testing.assert_allclose(R @ w, w, atol=1e-14)  # the axis is fixed


@FEW
@given(w=rotvecs())
def test_exp_of_log_is_identity_also_at_pi(w):
    R = so3.exp(w)
    np.testing.assert_allclose(so3.exp(so3.log(R)), R, atol=1e-14)
    assert np.linalg.norm(so3.log(R)) <= np.pi + 4 * np.spacing(np.pi)


@FEW
@given(w=rotvecs(max_angle=np.pi - 1e-6))
def test_log_of_exp_is_identity_inside_injectivity_radius(w):
    np.testing.assert_allclose(so3.log(so3.exp(w)), w, atol=1e-12)
    assert abs(so3.angle(so3.exp(w)) - np.linalg.norm(w)) < 1e-12


@FEW
@given(a=unit_axes, theta=st.floats(np.pi + 1e-3, 2 * np.pi - 1e-3))
def test_log_returns_principal_branch_beyond_pi(a, theta):
    """exp(theta a) with theta > pi is the rotation by 2 pi - theta about -a."""
    np.testing.assert_allclose(so3.log(so3.exp(theta * a)), -(2 * np.pi - theta) * a, atol=1e-12)


@FEW
@given(w=rotvecs(), u=rotvecs())
def test_conjugation(w, u):
    """R exp(u) R^T = exp(R u): the adjoint of SO(3) is the rotation itself."""
    R = so3.exp(w)
    np.testing.assert_allclose(R @ so3.exp(u) @ R.T, so3.exp(R @ u), atol=1e-14)
    np.testing.assert_allclose(R @ so3.hat(u) @ R.T, so3.hat(R @ u), atol=1e-14)


# ---------------------------------------------------------------- Jacobians


@FEW
@given(w=rotvecs())
def test_right_and_left_jacobians_vs_finite_differences(w):
    R = so3.exp(w)
    # exp(w + d) = exp(w) exp(J_r d) = exp(J_l d) exp(w)
    Jr = central_differences(lambda x: so3.log(R.T @ so3.exp(x)), w)
    Jl = central_differences(lambda x: so3.log(so3.exp(x) @ R.T), w)
    np.testing.assert_allclose(so3.right_jacobian(w), Jr, atol=1e-8)
    np.testing.assert_allclose(so3.left_jacobian(w), Jl, atol=1e-8)


@FEW
@given(w=rotvecs(max_angle=np.pi - 1e-2))
def test_right_jacobian_inv_is_derivative_of_log(w):
    R = so3.exp(w)
    J = central_differences(lambda d: so3.log(R @ so3.exp(d)), np.zeros(3))
    np.testing.assert_allclose(so3.right_jacobian_inv(w), J, atol=1e-8)
    Jl = central_differences(lambda d: so3.log(so3.exp(d) @ R), np.zeros(3))
    np.testing.assert_allclose(so3.left_jacobian_inv(w), Jl, atol=1e-8)


@FEW
@given(w=rotvecs())
def test_jacobian_relations(w):
    Jr, Jl = so3.right_jacobian(w), so3.left_jacobian(w)
    np.testing.assert_allclose(Jr @ so3.right_jacobian_inv(w), I3, atol=1e-13)
    np.testing.assert_allclose(Jl @ so3.left_jacobian_inv(w), I3, atol=1e-13)
    np.testing.assert_allclose(Jl, Jr.T, atol=1e-15)
    np.testing.assert_allclose(Jl, so3.exp(w) @ Jr, atol=1e-14)  # J_l = R J_r
    np.testing.assert_allclose(so3.right_jacobian(-w), Jl, atol=1e-15)


# ---------------------------------------------------------------- Pinocchio


@FEW
@given(w=rotvecs())
@example(w=np.array([0.0, 3.8936e-4, 3.8936e-4]))
def test_against_pinocchio(w):
    R = so3.exp(w)
    np.testing.assert_allclose(R, pin.exp3(w), atol=1e-14)
    np.testing.assert_allclose(so3.right_jacobian(w), pin.Jexp3(w), atol=1e-13)
    if np.linalg.norm(w) < np.pi - 1e-6:  # at pi the two logarithms may differ in sign
        np.testing.assert_allclose(so3.log(R), pin.log3(R), atol=1e-12)
        # Pinocchio's Jlog3 of R loses up to 2e-10 near 5e-4 rad: at the example, entry (1, 2)
        # is 1.2633434197174797e-08 here, 1.2451e-08 there; 50-digit mpmath: 1.26334341971748e-08
        # (test_accuracy checks ours against mpmath to 1e-15)
        np.testing.assert_allclose(so3.right_jacobian_inv(so3.log(R)), pin.Jlog3(R), atol=1e-9)


# ---------------------------------------------------------------- symbolic front door


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_symbolic_inputs_give_expressions_equal_to_numbers(sym):
    w = np.array([0.3, -1.2, 0.5])
    x = sym.sym("x", 3)
    R = sym.sym("R", 3, 3)
    for fun in (so3.hat, so3.exp, so3.right_jacobian, so3.right_jacobian_inv,
                so3.left_jacobian, so3.left_jacobian_inv):
        expr = fun(x)
        assert isinstance(expr, sym)
        np.testing.assert_allclose(ca.Function("f", [x], [expr])(w).full(), fun(w), atol=1e-15)
    for fun in (so3.log, so3.angle, so3.vee):
        got = ca.Function("f", [R], [fun(R)])(so3.exp(w)).full().squeeze()
        np.testing.assert_allclose(got, fun(so3.exp(w)), atol=1e-15)
    # a row vector is taken as a column
    assert so3.exp(sym.sym("r", 1, 3)).shape == (3, 3)


def test_vector_layouts_accepted():
    """(3,), (3, 1), tuples and DM columns are one vector; (1, 3) is a batch of one."""
    w = [0.1, 0.2, 0.3]
    for layout in (np.array(w), np.array([w]).T, tuple(w), ca.DM(w)):
        np.testing.assert_array_equal(so3.exp(layout), so3.exp(w))
    np.testing.assert_array_equal(so3.exp(np.array([w])), so3.exp(w)[None])


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize("fun, arg, expected", [
    (so3.exp, np.zeros(4), "3-vector"),
    (so3.exp, np.zeros((3, 2)), "3-vector"),  # (3, 3) is a batch of three
    (so3.exp, 1.0, "3-vector"),
    (so3.hat, np.zeros(2), "3-vector"),
    (so3.right_jacobian, np.zeros((1, 4)), "3-vector"),
    (so3.log, np.eye(4), "3x3 rotation"),
    (so3.log, np.eye(3)[:2], "3x3 rotation"),
    (so3.vee, np.zeros(3), "3x3 matrix"),
    (so3.exp, [0.0, np.nan, 0.0], "finite"),
    (so3.exp, [np.inf, 0.0, 0.0], "finite"),
    (so3.log, np.diag([1.0, 1.0, np.nan]), "finite"),
    (so3.exp, ["a", "b", "c"], "3-vector"),
])
def test_bad_numeric_input_raises_value_error(fun, arg, expected):
    with pytest.raises(ValueError, match=expected):
        fun(arg)


@pytest.mark.parametrize("fun, n", [(so3.exp, 3), (so3.right_jacobian, 3),
                                    (so3.left_jacobian_inv, 3), (se3.exp, 6),
                                    (se3.right_jacobian_inv, 6)])
def test_angles_beyond_the_exact_reduction_are_refused_not_wrong(fun, n):
    """Past MAX_ANGLE (5.3e7 rad) the reduction by 2 pi loses the angle: numbers get a
    ValueError, symbolic evaluation (and so generated C) NaN, never a wrong rotation. Just
    below, the result still agrees with numpy's sin/cos."""
    from symse3._series import MAX_ANGLE

    x = np.zeros(n)
    x[2] = 2 * MAX_ANGLE
    with pytest.raises(ValueError, match="beyond 5.27e\\+07.*reduce it first"):
        fun(x)
    assert np.isnan(fun.function()(x).full()).any()
    x[2] = 0.99 * MAX_ANGLE
    c, s = np.cos(x[2]), np.sin(x[2])
    np.testing.assert_allclose(so3.exp(x[:3])[:2, :2], [[c, -s], [s, c]], rtol=0, atol=1e-8)


@pytest.mark.parametrize("R, why", [
    (np.diag([1.0, 1.0, -1.0]), "det"),  # a reflection
    (-np.eye(3), "det"),
    (1.001 * np.eye(3), "R\\^T R = I"),
    (so3.exp([0.3, 0.1, -0.2]) + 1e-7, "R\\^T R = I"),
    (np.array([[1.0, 1e-3, 0], [0, 1, 0], [0, 0, 1]]), "R\\^T R = I"),
], ids=["reflection", "minus-identity", "scaled", "drift-1e-7", "sheared"])
def test_non_rotations_are_rejected_with_advice(R, why):
    with pytest.raises(ValueError, match=why) as err:
        so3.log(R)
    assert "1e-09" in str(err.value) and "project" in str(err.value)


def test_rotation_tolerance_is_1e_9():
    R = so3.exp([0.3, 0.1, -0.2])
    so3.log(R + 2e-10 * np.outer([1, 0, 0], [0, 1, 0]))  # inside the tolerance: accepted
    with pytest.raises(ValueError):
        so3.log(R + 2e-9 * np.outer([1, 0, 0], [0, 1, 0]))


@pytest.mark.parametrize("sym", [ca.SX, ca.MX])
def test_bad_symbolic_shape_raises_value_error(sym):
    with pytest.raises(ValueError, match="3-vector"):
        so3.exp(sym.sym("x", 4))
    with pytest.raises(ValueError, match="rotation"):
        so3.log(sym.sym("R", 4, 4))


def test_wrong_argument_count_raises_type_error():
    with pytest.raises(TypeError):
        so3.exp([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])


# ---------------------------------------------------------------- project


@FEW
@given(w=rotvecs(), seed=st.integers(0, 2**32 - 1))
def test_project_repairs_drifted_rotations(w, seed):
    R = so3.exp(w)
    drifted = R + 1e-6 * np.random.default_rng(seed).normal(size=(3, 3))
    with pytest.raises(ValueError):
        so3.log(drifted)
    P = so3.project(drifted)
    assert _is_rotation(P, 4e-15)  # SVD rounding
    assert np.max(np.abs(P - R)) < 1e-5
    so3.log(P)  # accepted now
    np.testing.assert_allclose(so3.project(R), R, atol=1e-15)  # a rotation is left alone


def test_project_fixes_a_reflection_and_rejects_bad_shapes():
    assert _is_rotation(so3.project(np.diag([1.0, 1.0, -1.0])), 4e-15)
    with pytest.raises(ValueError, match="3x3"):
        so3.project(np.eye(4))
    with pytest.raises(ValueError, match="finite"):
        so3.project(np.full((3, 3), np.nan))
