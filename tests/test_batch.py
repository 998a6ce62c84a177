"""The numeric front door takes batches: leading dimensions, broadcasting of a single argument,
one generated-C (or virtual-machine) call, results equal to the per-item calls bit for bit; bad
items are named; singular inputs of the inverse Jacobians are refused near and at 2 pi k.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import mpmath as mp
import numpy as np
import pytest

from symse3 import casteljau, control, se3, so3
from symse3 import metric as _metric
from symse3.robot import mobile_manipulator

RNG = np.random.default_rng(11)
N = 7


def _rotvecs(n):
    a = RNG.normal(size=(n, 3))
    return a / np.linalg.norm(a, axis=1, keepdims=True) * RNG.uniform(0, np.pi, (n, 1))


def _twists(n):
    return np.hstack([_rotvecs(n), RNG.normal(size=(n, 3))])


def _args(kind, n):
    return {"vec3": RNG.normal(size=(n, 3)), "rotvec": _rotvecs(n),
            "mat3": RNG.normal(size=(n, 3, 3)),
            "rot": so3.exp(_rotvecs(n)), "vec6": RNG.normal(size=(n, 6)), "twist": _twists(n),
            "pose": se3.exp(_twists(n)), "mat6": RNG.normal(size=(n, 6, 6)),
            "se3mat": se3.hat(RNG.normal(size=(n, 6)))}[kind]


DUALS = [getattr(m, name) for m in (so3, se3) for name in m.__all__
         if hasattr(getattr(m, name), "front_door")]
DUALS += [getattr(control, name) for name in ("group_error", "velocity_error",
                                              "error_function", "lyapunov_function")]


def _same(a, b):
    a, b = (x if isinstance(x, tuple) else (x,) for x in (a, b))
    return all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(a, b, strict=True))


def _row(out, i):
    return tuple(o[i] for o in out) if isinstance(out, tuple) else out[i]


@pytest.mark.parametrize("fun", DUALS, ids=lambda f: f.front_door.fname)
def test_batch_equals_rows_bit_for_bit(fun):
    kinds = fun.front_door.kinds
    args = [_args(k, N) for k in kinds]
    gains = 2 if kinds[-2:] == ("mat3", "mat3") else 0  # the error function's gains: one pair
    if gains:
        args[-2:] = [np.diag([1.0, 2.0, 3.0]), 2.0 * np.eye(3)]
    batch = fun(*args)
    for i in range(N):
        row = [a[i] for a in args[:len(args) - gains]] + args[len(args) - gains:]
        assert _same(_row(batch, i), fun(*row)), f"item {i}"


def test_leading_shapes_and_broadcasting():
    xi = _twists(6).reshape(2, 3, 6)
    g = se3.exp(xi)
    assert g.shape == (2, 3, 4, 4)
    assert np.array_equal(g[1, 2], se3.exp(xi[1, 2]))
    h = se3.exp(_twists(1)[0])
    # one pose against a batch (stride 0), and a general broadcast (2, 1) x (3,)
    both = se3.compose(g, h)
    assert both.shape == (2, 3, 4, 4) and np.array_equal(both[0, 1], se3.compose(g[0, 1], h))
    general = se3.compose(g[:, :1], g[0])
    assert general.shape == (2, 3, 4, 4)
    assert np.array_equal(general[1, 2], se3.compose(g[1, 0], g[0, 2]))
    assert so3.angle(so3.exp(_rotvecs(5))).shape == (5,)
    assert se3.log(g[:0].reshape(0, 4, 4)).shape == (0, 6)


def test_metric_methods_batch_and_broadcast():
    m = _metric.Metric(np.diag([1.0, 2.0, 3.0, 1.0, 1.5, 2.0]))
    X, Y = RNG.normal(size=(N, 6)), RNG.normal(size=(N, 6))
    assert _same(m.connection(X, Y)[3], m.connection(X[3], Y[3]))
    assert _same(m.curvature(X, Y[0], X)[2], m.curvature(X[2], Y[0], X[2]))
    assert m.inner(X, Y).shape == (N,) and m.inner(X[1], Y[1]) == m.inner(X, Y)[1]
    g = se3.exp(_twists(N))
    assert _same(m.momentum(g, X)[4], m.momentum(g[4], X[4]))
    # two metrics share the compiled function (M is an argument), their results differ
    other = _metric.double_geodesic(3.0, 0.5)
    assert not np.allclose(other.connection(X, Y), m.connection(X, Y))


def test_robot_methods_batch_equals_rows():
    robot = mobile_manipulator()
    Q, dQ = robot.random_configurations(N, rng=5), RNG.normal(size=(N, 9))
    for name, args in (("fk", (Q,)), ("jacobian", (Q,)), ("mass_matrix", (Q,)),
                       ("bias", (Q, dQ)), ("gravity", (Q,)), ("inverse_dynamics", (Q, dQ, dQ)),
                       ("forward_dynamics", (Q, dQ, dQ)), ("kinetic_energy", (Q, dQ)),
                       ("potential_energy", (Q,)), ("jacobian_dot_times_qdot", (Q, dQ))):
        batch = getattr(robot, name)(*args)
        for i in range(N):
            assert np.array_equal(batch[i], getattr(robot, name)(*[a[i] for a in args])), name
    # a single dq against a batch of q; a (2, 3) batch
    assert np.array_equal(robot.bias(Q, dQ[0])[2], robot.bias(Q[2], dQ[0]))
    assert robot.fk(Q[:6].reshape(2, 3, 9)).shape == (2, 3, 4, 4)
    assert robot.frame_pose(Q, "puma_dh3").shape == (N, 4, 4)
    with pytest.raises(ValueError, match="row 3 of the batch"):
        robot.fk(np.where(np.arange(N)[:, None] == 3, np.nan, Q))


def test_curve_batches_equal_single_times():
    curve = casteljau.spline([np.eye(4), se3.exp([0, 0, 1, 1, 0, 0]), se3.exp([0, 1, 1, 2, 0, 0])],
                             np.zeros((3, 6)), [0, 1, 2], "double_geodesic")
    times = np.linspace(0, 2, 12).reshape(3, 4)
    pose, twist, acc = curve.evaluate(times)
    assert pose.shape == (3, 4, 4, 4) and twist.shape == (3, 4, 6)
    for idx in np.ndindex(3, 4):
        single = curve.evaluate(times[idx])
        assert _same(single, (pose[idx], twist[idx], acc[idx]))


def test_a_bad_item_is_named():
    g = se3.exp(_twists(4))
    g[2, :3, :3] *= 1.01
    with pytest.raises(ValueError, match=r"g\[2\] \(rotation block\): expected a rotation"):
        se3.log(g)
    xi = _twists(3)
    xi[1, 4] = np.inf
    with pytest.raises(ValueError, match=r"xi\[1\]: expected finite"):
        se3.exp(xi)
    with pytest.raises(ValueError, match=r"or an array \(\.\.\., 4, 4\) of them"):
        se3.log(np.zeros((3, 4, 3)))


# ---------------------------------------------------------------- the inverse Jacobians

AXIS = np.array([2.0, -1.0, 2.0]) / 3.0
INVERSES = [so3.right_jacobian_inv, so3.left_jacobian_inv,
            lambda w: se3.right_jacobian_inv(np.concatenate(
                [w, np.broadcast_to([0.3, -0.2, 0.5], np.shape(w))], axis=-1))]


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("inverse", INVERSES, ids=["so3_Jr_inv", "so3_Jl_inv", "se3_Jr_inv"])
def test_inverse_jacobians_are_refused_at_and_near_2_pi_k(inverse, k):
    for theta in (2 * np.pi * k, 2 * np.pi * k * (1 - 1e-9), 2 * np.pi * k * (1 + 1e-9),
                  np.nextafter(2 * np.pi * k, 0)):
        with pytest.raises(ValueError, match="2 pi k .* singular"):
            inverse(theta * AXIS)
    # a batch names the item
    with pytest.raises(ValueError, match="item 1 of the batch"):
        inverse(np.array([AXIS, 2 * np.pi * k * AXIS]))
    # outside the band: finite and accurate (relative to the entries, against 60 digits)
    for theta in (2 * np.pi * k * (1 - 1e-6), 2 * np.pi * k * (1 + 1e-6)):
        J = inverse(theta * AXIS)[:3, :3]
        with mp.workdps(60):
            th = mp.mpf(theta)
            D = 1 / th**2 - mp.cot(th / 2) / (2 * th)
            W = mp.matrix([[0, -AXIS[2], AXIS[1]], [AXIS[2], 0, -AXIS[0]],
                           [-AXIS[1], AXIS[0], 0]]) * th
            sign = -1 if inverse is so3.left_jacobian_inv else 1
            ref = np.array((mp.eye(3) + sign * W / 2 + D * W * W).tolist(), dtype=float)
        assert np.max(np.abs(J - ref)) <= 1e-8 * np.max(np.abs(ref))


def test_right_jacobian_inv_at_float_2_pi_was_silently_wrong():
    """Before: entries of 1.2e31, 65 % off, no error."""
    with pytest.raises(ValueError, match="singular"):
        se3.right_jacobian_inv(np.r_[2 * np.pi * AXIS, 1.0, 2.0, 3.0])


# ---------------------------------------------------------------- large translations

def test_exp_at_large_translations_is_accurate_to_a_few_ulp():
    """|p| up to 1e12: the error of exp is rounding of p, a few ulp (relative 1e-15)."""
    for scale in (1e3, 1e6, 1e9, 1e12):
        xi = np.r_[0.7 * AXIS, scale * np.array([0.3, -0.8, 0.52])]
        p = se3.exp(xi)[:3, 3]
        with mp.workdps(40):
            w = mp.matrix(xi[:3].tolist())
            th = mp.norm(w)
            W = mp.matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
            V = mp.eye(3) + (1 - mp.cos(th)) / th**2 * W + (th - mp.sin(th)) / th**3 * W * W
            ref = np.array((V * mp.matrix(xi[3:].tolist())).tolist(), dtype=float).ravel()
        assert np.max(np.abs(p - ref)) <= 4 * np.spacing(np.max(np.abs(ref)))


# ---------------------------------------------------------------- without a C compiler

def test_without_a_compiler_the_virtual_machine_gives_the_same_batches(tmp_path):
    code = textwrap.dedent("""
        import warnings
        import numpy as np
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            from symse3 import se3
            xi = np.random.default_rng(0).normal(size=(5, 6))
            g = se3.exp(xi)
            assert all(np.array_equal(g[i], se3.exp(xi[i])) for i in range(5))
            assert np.allclose(se3.exp(se3.log(g)), g, atol=1e-12)
            print(sum("virtual machine" in str(w.message) for w in caught))
    """)
    env = {**os.environ, "CC": "/nonexistent/cc", "SYMSE3_CACHE": str(tmp_path)}
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert int(res.stdout.strip()) >= 1


def test_single_calls_without_the_extension_give_the_same_bits(monkeypatch):
    """The C one-item caller and the ctypes path (used where the extension cannot be built)
    return the same numbers."""
    from symse3 import _numeric

    xi = _twists(3)
    fast = [se3.exp(x) for x in xi] + [se3.log(se3.exp(x)) for x in xi]
    for fun in (se3.exp, se3.log):
        monkeypatch.setattr(fun.front_door, "_fast", _numeric._no_fast_path)
    slow = [se3.exp(x) for x in xi] + [se3.log(se3.exp(x)) for x in xi]
    assert all(np.array_equal(a, b) for a, b in zip(fast, slow, strict=True))
    with pytest.raises(ValueError, match="finite"):
        se3.exp([0, 0, np.inf, 0, 0, 0])
