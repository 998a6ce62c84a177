"""The logarithm up to the half-turn: values, Jacobians and Hessians of ``log(g exp(d))`` at
d = 0 against mpmath finite differences (70-90 digits), at angles pi - 10^-k (k = 3 ... 12) and
at the rotations built from float pi, in SX and in generated C; values also from the numpy front
door.

Near pi the skew part of R, ``sin(theta) a``, is rounding noise of R's entries, so a logarithm
that takes ``sin(theta) = |vee(R)|`` has wrong derivatives there (the Hessian was O(1) off once
``1 + cos(theta)`` rounded to 0). The reference is the logarithm of the exact rotation
``expm(theta a)`` (its skew part is 1e-12 of entries of size 1 at pi - 1e-12: with 50 digits
the differences would be good to only 1e-8); ours is evaluated at its float rounding.
"""

from __future__ import annotations

import functools

import casadi as ca
import mpmath as mp
import numpy as np
import pytest

from symse3 import codegen, se3, so3

DPS = 70  # at least; more near pi (see _reference)
AXES = [np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0), np.array([0.0, -0.6, 0.8]),
        np.array([-0.7, 0.1, 0.7071067811865476])]
P = np.array([0.7, -1.2, 0.4])
COVEC = np.array([0.3, -1.1, 0.8, 0.5, 0.9, -0.4])
DISTANCES = [10.0 ** -k for k in range(3, 13)]
POINTS = [(f"pi-1e-{k}", np.pi - 10.0 ** -k) for k in range(3, 13)] + [("float-pi", np.pi)]


# ---------------------------------------------------------------- high-precision reference

def _skew(w):
    return mp.matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _log_so3(R):
    """The principal logarithm of a rotation R (mpmath; the angle strictly below pi)."""
    w = mp.matrix([(R[2, 1] - R[1, 2]) / 2, (R[0, 2] - R[2, 0]) / 2, (R[1, 0] - R[0, 1]) / 2])
    s, c = mp.norm(w), (R[0, 0] + R[1, 1] + R[2, 2] - 1) / 2
    return w * (mp.atan2(s, c) / s)


def _log_se3(g):
    w = _log_so3(g[:3, :3])
    th = mp.norm(w)
    W = _skew(w)
    D = 1 / th**2 - (1 + mp.cos(th)) / (2 * th * mp.sin(th))
    v = (mp.eye(3) - W / 2 + D * W * W) * g[:3, 3]
    return mp.matrix(list(w) + list(v))


def _hat(d):
    H = mp.zeros(4, 4)
    H[:3, :3] = _skew(d[:3])
    H[:3, 3] = d[3:]
    return H


@functools.cache
def _reference(group: str, theta: float, axis_index: int):
    """(value, Jacobian, Hessian of COVEC . value) of d -> log(g expm(d)) at d = 0, by central
    differences with a step h well inside the distance delta = pi - theta (beyond pi the
    principal logarithm jumps): h = min(1e-15, delta / 1e4), so the truncation is below 1e-30;
    the precision is raised until the rounding, 10^-dps / (delta h^2), is below 1e-30 too."""
    n = 3 if group == "so3" else 6
    with mp.workdps(30):
        delta = float(mp.pi - mp.mpf(theta))
    step = min(1e-15, delta * 1e-4)
    with mp.workdps(max(DPS, int(np.ceil(30 - np.log10(delta * step * step))))):
        a = mp.matrix(AXES[axis_index].tolist())
        a = a / mp.norm(a)
        R = mp.expm(_skew(a * mp.mpf(theta)))
        g = mp.eye(4)
        g[:3, :3] = R
        g[:3, 3] = mp.matrix(P.tolist())

        def F(d):
            if group == "so3":
                return _log_so3(R * mp.expm(_skew(d)))
            return _log_se3(g * mp.expm(_hat(d)))

        def scalar(d):
            return mp.fsum(c * v for c, v in zip(COVEC[:n], F(d), strict=True))

        h = mp.mpf(step)
        e = [mp.matrix([h if k == i else 0 for k in range(n)]) for i in range(n)]
        zero = mp.zeros(n, 1)
        value = F(zero)
        jac = np.array([[float(x) for x in (F(e[i]) - F(-e[i])) / (2 * h)] for i in range(n)]).T
        hess = np.zeros((n, n))
        for i in range(n):
            for j in range(i, n):
                d2 = (scalar(e[i] + e[j]) - scalar(e[i] - e[j]) - scalar(-e[i] + e[j])
                      + scalar(-e[i] - e[j])) / (4 * h * h)
                hess[i, j] = hess[j, i] = float(d2)
        base = np.array(R.tolist() if group == "so3" else g.tolist(), dtype=float)
        return base, np.array([float(x) for x in value]), jac, hess


# ---------------------------------------------------------------- ours: SX and generated C

@functools.cache
def _derivatives(group: str) -> ca.Function:
    """(base, d) -> (log, Jacobian, Hessian of COVEC . log) of log(base exp(d))."""
    n = 3 if group == "so3" else 6
    d = ca.SX.sym("d", n)
    if group == "so3":
        base = ca.SX.sym("R", 3, 3)
        value = so3.log(base @ so3.exp(d))
    else:
        base = ca.SX.sym("g", 4, 4)
        value = se3.log(se3.compose(base, se3.exp(d)))
    H, _ = ca.hessian(ca.dot(COVEC[:n], value), d)
    return ca.Function(f"log_near_pi_{group}", [base, d], [value, ca.jacobian(value, d), H])


@functools.cache
def _compiled(group: str) -> ca.Function:
    f = _derivatives(group)
    return codegen.build([f], f.name())[f.name()]


@pytest.mark.parametrize("backend", ["sx", "c"])
@pytest.mark.parametrize("group", ["so3", "se3"])
@pytest.mark.parametrize("label,theta", POINTS, ids=[p[0] for p in POINTS])
def test_log_and_its_derivatives_near_pi(label, theta, group, backend):
    f = _derivatives(group) if backend == "sx" else _compiled(group)
    n = 3 if group == "so3" else 6
    for i in range(len(AXES)):
        base, value, jac, hess = _reference(group, theta, i)
        got = [np.array(x) for x in f(base, np.zeros(n))]
        scale = max(1.0, np.abs(hess).max())
        np.testing.assert_allclose(got[0].ravel(), value, rtol=0, atol=4e-15,
                                   err_msg=f"log at {label}")
        np.testing.assert_allclose(got[1], jac, rtol=0, atol=1e-12, err_msg=f"Jacobian at {label}")
        np.testing.assert_allclose(got[2], hess, rtol=0, atol=1e-10 * scale,
                                   err_msg=f"Hessian at {label}")
        # the numpy front door gives the same value
        front = so3.log(base) if group == "so3" else se3.log(base)
        np.testing.assert_allclose(front, value, rtol=0, atol=4e-15)


def test_jacobian_of_log_at_float_pi_is_right_jacobian_inv():
    """d/dd log(g exp(d)) = J_r(log g)^-1 at a rotation built from float pi (was 3e-3 off)."""
    for axis in AXES:
        g = se3.exp(np.concatenate([np.pi * axis, P]))
        J = np.array(_derivatives("se3")(g, np.zeros(6))[1])
        np.testing.assert_allclose(J, se3.right_jacobian_inv(se3.log(g)), rtol=0, atol=1e-12)


def test_derivatives_at_the_exact_half_turn_are_the_one_sided_limit():
    """At R = 2 a a^T - I (skew part exactly 0) log jumps between +-pi a; the value is the branch
    with a_0 > 0, and its derivatives are the limits from below pi on that branch (finite, no
    NaN): the derivatives at pi - 1e-9 about the same axis agree to 1e-8."""
    for axis in AXES:
        a = axis if axis[0] > 0 or (axis[0] == 0 and axis[1] > 0) else -axis
        R = 2 * np.outer(a, a) - np.eye(3)
        g = se3.pose(R, P)
        near = se3.exp(np.concatenate([(np.pi - 1e-9) * a, np.zeros(3)]))
        near[:3, 3] = P
        for group, at, below in (("so3", R, near[:3, :3]), ("se3", g, near)):
            n = 3 if group == "so3" else 6
            exact = [np.array(x) for x in _derivatives(group)(at, np.zeros(n))]
            limit = [np.array(x) for x in _derivatives(group)(below, np.zeros(n))]
            for x in exact:
                assert np.all(np.isfinite(x))
            np.testing.assert_allclose(exact[0][:3].ravel(), np.pi * a, rtol=0, atol=1e-15)
            for x, y in zip(exact[1:], limit[1:], strict=True):
                np.testing.assert_allclose(x, y, rtol=0, atol=1e-8)


def test_log_near_a_half_turn_over_random_axes():
    """What docs/conventions.md says of log(exp(s pi a)) with float pi: a principal logarithm,
    +-pi a with the sign of the rounding of R's skew part, for either s."""
    rng = np.random.default_rng(2024)
    axes = rng.normal(size=(2000, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    signs = np.where(rng.uniform(size=(2000, 1)) < 0.5, -1.0, 1.0)
    w = signs * np.pi * axes
    R = so3.exp(w)
    logs = so3.log(R)
    np.testing.assert_allclose(np.linalg.norm(logs, axis=1), np.pi, rtol=0, atol=2e-15)
    np.testing.assert_allclose(so3.exp(logs), R, rtol=0, atol=2e-15)
    same = np.max(np.abs(logs - w), axis=1) <= 4e-15
    flipped = np.max(np.abs(logs + w), axis=1) <= 4e-15
    assert np.all(same | flipped)
    # the sign is the skew part's (where that is not exactly zero)
    skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]],
                    axis=1)
    along = np.einsum("ij,ij->i", skew, logs)
    assert np.all(along[np.any(skew != 0, axis=1)] >= 0)
    assert 0.05 < flipped.mean() < 0.5  # the rounding decides, often against s
