"""The acceleration-cost spline (paper Section 3.1, Theorem 1): convergence, closed-form special
cases, the necessary condition of Theorem 1, C^2 splines through waypoints, input errors.

References independent of the solver: the cubic Hermite polynomial (translation with M_dg), the
Riemannian cubic on SO(3) (rotation with M_dg), the collinear closed form, Theorem 1 evaluated
with symse3.metric's curvature, the De Casteljau curves' cost by quadrature, and invariances.
"""

from __future__ import annotations

import numpy as np
import pytest

from symse3 import casteljau, metric, se3, so3
from symse3.ocp import SolveError, acceleration_cost, solve_spline, solve_spline_through
from symse3.ocp.spline import ORDER, _hermite, theorem1_residual

G0 = se3.exp([0.2, 0.1, -0.3, 0.5, -0.2, 0.1])
GF = se3.exp([0.4, -0.8, 1.2, 1.0, 0.5, -0.3])
X0 = np.array([0.3, 0.1, -0.2, 0.5, 0.2, 0.1])
XF = np.array([-0.2, 0.4, 0.3, 0.0, 0.3, 0.6])
RIGID = metric.rigid_body(2.0, np.diag([0.1, 0.2, 0.3]), [0.1, 0.05, -0.02])  # non-diagonal M


def _ddt(Y, h):
    """Fourth-order central differences (interior rows)."""
    return (-Y[4:] + 8 * Y[3:-1] - 8 * Y[1:-3] + Y[:-4]) / (12 * h)


@pytest.fixture(scope="module")
def generic():
    """The generic case with M_dg at N = 16, 32, 64."""
    return {N: solve_spline(G0, X0, GF, XF, N=N) for N in (16, 32, 64)}


def test_boundary_data_exact(generic):
    r = generic[64]
    assert r.times.shape == (65,) and r.poses.shape == (65, 4, 4) and r.twists.shape == (65, 6)
    assert np.abs(r.poses[0] - G0).max() < 1e-14 and np.abs(r.poses[-1] - GF).max() < 1e-14
    assert np.abs(r.twists[0] - X0).max() == 0 and np.abs(r.twists[-1] - XF).max() == 0
    R = r.poses[:, :3, :3]
    assert np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max() < 1e-13
    assert r.stats["status"] == "Solve_Succeeded" and r.stats["iterations"] < 20


def test_convergence_order_and_richardson(generic):
    J = [generic[N].cost for N in (16, 32, 64)]
    order = np.log2((J[0] - J[1]) / (J[1] - J[2]))
    assert ORDER - 0.5 < order < ORDER + 1.0, order
    limit = J[2] + (J[2] - J[1]) / (2**ORDER - 1)
    assert abs(J[2] - limit) / limit < 1e-6
    assert abs(J[2] - limit) / limit < 1e-8  # the measured margin (docs/ocp.md): ~5e-12


def test_convergence_order_rigid_body():
    J = [solve_spline(G0, X0, GF, XF, N=N, metric=RIGID).cost for N in (8, 16, 32)]
    order = np.log2((J[0] - J[1]) / (J[1] - J[2]))
    assert ORDER - 1.0 < order < ORDER + 1.0, order


def test_dg_translation_is_the_cubic_hermite_polynomial(generic):
    r = generic[64]
    H, _ = _hermite(r.times)
    p0, pf = G0[:3, 3], GF[:3, 3]
    v0, vf = G0[:3, :3] @ X0[3:], GF[:3, :3] @ XF[3:]  # spatial velocities
    hermite = np.outer(H[0], p0) + np.outer(H[1], v0) + np.outer(H[2], pf) + np.outer(H[3], vf)
    assert np.abs(r.poses[:, :3, 3] - hermite).max() < 1e-8


def test_dg_rotation_is_a_riemannian_cubic_on_so3(generic):
    """Body angular velocity w: w''' + w x w'' = 0, first integral w'' + w x w' = const.
    For the spatial angular velocity ws = R w the sign of the cross product flips."""
    r = generic[64]
    h = r.times[1] - r.times[0]
    w, wd = r.twists[:, :3], r.accelerations[:, :3]
    wdd = _ddt(wd, h)
    first = wdd + np.cross(w[2:-2], wd[2:-2])
    assert np.abs(first - first.mean(axis=0)).max() < 1e-5 * np.abs(first).max()
    assert np.abs(_ddt(wdd, h) + np.cross(w[4:-4], wdd[2:-2])).max() < 1e-4
    # the same equation in the spatial angular velocity needs the other sign
    ws = np.einsum("nij,nj->ni", r.poses[:, :3, :3], w)
    wsd = _ddt(ws, h)
    wsdd, wsddd = _ddt(wsd, h), _ddt(_ddt(wsd, h), h)
    good = wsddd - np.cross(ws[6:-6], wsdd[2:-2])
    bad = wsddd + np.cross(ws[6:-6], wsdd[2:-2])
    assert np.abs(good).max() < 1e-3 < 0.1 < np.abs(bad).max()


@pytest.mark.parametrize("a, b", [(0.0, 0.0), (1.0, 1.0), (0.5, 2.0), (-1.0, 3.0)])
def test_collinear_rotation_closed_form(a, b):
    rng = np.random.default_rng(7)
    R0 = so3.exp(rng.normal(size=3))
    theta = rng.normal(size=3)
    theta *= 2.0 / np.linalg.norm(theta)
    p = rng.normal(size=3)
    g0, gf = se3.pose(R0, p), se3.pose(R0 @ so3.exp(theta), p)
    r = solve_spline(g0, np.r_[a * theta, 0, 0, 0], gf, np.r_[b * theta, 0, 0, 0], N=64)
    J = 4 * (a * a + a * b + b * b - 3 * a - 3 * b + 3) * theta @ theta
    assert abs(r.cost - J) <= 1e-9 * max(J, 1.0)
    H, _ = _hermite(r.times)
    s = a * H[1] + H[2] + b * H[3]
    expected = np.array([R0 @ so3.exp(si * theta) for si in s])
    assert np.abs(r.poses[:, :3, :3] - expected).max() < 1e-10
    assert np.abs(r.poses[:, :3, 3] - p).max() < 1e-12


@pytest.mark.parametrize("M", [None, RIGID], ids=["M_dg", "rigid_body"])
def test_theorem1_residual_vanishes_with_the_noakes_sign(M):
    """nabla^3 V + R(nabla V, V) V -> 0 with our R; the printed R(V, nabla V) V does not."""
    noakes, paper = [], []
    for N in (16, 32, 64):
        r = solve_spline(G0, X0, GF, XF, N=N, metric=M)
        noakes.append(np.abs(theorem1_residual(r, M, "noakes")).max())
        paper.append(np.abs(theorem1_residual(r, M, "paper")).max())
    assert noakes[0] > 2 * noakes[1] > 4 * noakes[2]
    assert noakes[2] < 1e-3
    assert min(paper) > 1.0 and max(paper) - min(paper) < 0.1 * min(paper)


@pytest.mark.parametrize("M", [None, RIGID], ids=["M_dg", "rigid_body"])
def test_optimum_below_both_de_casteljau_curves(M):
    rng = np.random.default_rng(3)
    for _ in range(3):
        g0, gf = se3.exp(rng.normal(size=6)), se3.exp(rng.normal(size=6))
        V0, Vf = 0.5 * rng.normal(size=6), 0.5 * rng.normal(size=6)
        r = solve_spline(g0, V0, gf, Vf, T=1.5, N=64, metric=M)
        for structure in ("double_geodesic", "screw"):
            c = casteljau.cubic(g0, V0, gf, Vf, structure, T=1.5)
            assert r.cost <= acceleration_cost(c, M) * (1 + 1e-9)


def test_warm_starts_reach_the_same_optimum(generic):
    screw = solve_spline(G0, X0, GF, XF, N=64, warm_start="screw")
    again = solve_spline(G0, X0, GF, XF, N=64, warm_start=generic[64])
    curve = solve_spline(G0, X0, GF, XF, N=64,
                         warm_start=casteljau.cubic(G0, X0, GF, XF, "screw"))
    for r in (screw, again, curve):
        assert abs(r.cost - generic[64].cost) < 1e-10 * generic[64].cost
        assert np.abs(r.poses - generic[64].poses).max() < 1e-9
    assert again.stats["iterations"] <= 1 and again.stats["build_time"] == 0.0


def test_left_invariance_and_time_scaling():
    """A left-invariant metric: J(h gamma) = J(gamma); time scaling: J(T) = J(1) / T^3."""
    base = solve_spline(G0, X0, GF, XF, N=32, metric=RIGID)
    h = se3.exp([1.0, -2.0, 0.5, 3.0, 1.0, -1.0])
    moved = solve_spline(h @ G0, X0, h @ GF, XF, N=32, metric=RIGID)
    assert abs(moved.cost - base.cost) < 1e-9 * base.cost
    assert np.abs(moved.poses - h @ base.poses).max() < 1e-9
    slow = solve_spline(G0, X0 / 2, GF, XF / 2, T=2.0, N=32, metric=RIGID)
    assert abs(slow.cost - base.cost / 8) < 1e-9 * base.cost
    assert np.abs(slow.poses - base.poses).max() < 1e-9


def test_rest_to_rest_and_degenerate_data():
    r = solve_spline(np.eye(4), np.zeros(6), np.eye(4), np.zeros(6), N=16)
    assert r.cost == 0.0 and np.abs(r.poses - np.eye(4)).max() == 0.0
    near_pi = se3.exp([0.0, 0.0, np.pi - 1e-6, 1.0, 0.0, 0.0])
    r = solve_spline(np.eye(4), np.zeros(6), near_pi, np.zeros(6), N=32, metric=RIGID)
    assert r.stats["status"] == "Solve_Succeeded" and np.isfinite(r.cost)
    # boundary spin so fast that the De Casteljau polygon is undefined: chord warm start
    fast = np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        casteljau.cubic(G0, fast, GF, XF, "double_geodesic")
    r = solve_spline(G0, fast, GF, XF, N=32)
    assert r.stats["status"] == "Solve_Succeeded" and np.abs(r.twists[0] - fast).max() == 0


def test_non_convergence_raises_with_the_last_iterate():
    with pytest.raises(SolveError) as err:
        solve_spline(G0, X0, GF, XF, N=16, warm_start="screw", options={"ipopt.max_iter": 1})
    e = err.value
    assert e.status == "Maximum_Iterations_Exceeded" and e.iterations == 1
    assert e.iterate.poses.shape == (17, 4, 4) and np.isfinite(e.iterate.cost)


def test_bad_input():
    with pytest.raises(ValueError, match="positive-definite"):
        solve_spline(G0, X0, GF, XF, metric=metric.ad_invariant(1.0, 1.0))
    bad = G0.copy()
    bad[:3, :3] *= 2
    with pytest.raises(ValueError, match="rotation"):
        solve_spline(bad, X0, GF, XF)
    with pytest.raises(ValueError, match="finite"):
        solve_spline(G0, np.r_[X0[:5], np.nan], GF, XF)
    with pytest.raises(ValueError, match="N"):
        solve_spline(G0, X0, GF, XF, N=1)
    with pytest.raises(ValueError, match="T"):
        solve_spline(G0, X0, GF, XF, T=-1.0)
    with pytest.raises(ValueError, match="warm_start"):
        solve_spline(G0, X0, GF, XF, warm_start="bezier")
    with pytest.raises(ValueError, match="times"):
        solve_spline_through(np.array([G0, GF, G0]), [0.0, 1.0, 1.0], X0, XF)
    with pytest.raises(ValueError, match="poses"):
        solve_spline_through(G0, [0.0, 1.0], X0, XF)
    with pytest.raises(ValueError, match="options"):
        solve_spline(G0, X0, GF, XF, options=[("ipopt.max_iter", 3)])


WAYPOINTS = np.array([se3.exp(x) for x in ([0, 0, 0, 0, 0, 0], [0.5, 0.2, 0.8, 1, 0.5, 0],
                                            [1.0, -0.3, 1.5, 1.5, 1.5, 0.5],
                                            [0.6, 0.2, 2.4, 2, 1.0, 1.0])])
KNOT_TIMES = np.array([0.0, 1.0, 1.8, 3.0])
W0, WF = np.zeros(6), np.array([0.0, 0.0, 0.5, 0.5, 0.0, 0.0])


def test_spline_through_waypoints_is_c2():
    """The acceleration may jump at the knots (free variables); the optimum makes it continuous
    to discretisation accuracy, whereas the C^1 De Casteljau spline's acceleration jumps."""
    jumps = []
    for N in (8, 16, 32):
        r = solve_spline_through(WAYPOINTS, KNOT_TIMES, W0, WF, N=N, metric=RIGID)
        assert np.abs(r.poses[r.knots] - WAYPOINTS).max() < 1e-14
        assert np.abs(r.twists[0] - W0).max() == 0 and np.abs(r.twists[-1] - WF).max() == 0
        jumps.append(np.abs(r.jumps).max())
    assert jumps[0] > 4 * jumps[1] > 16 * jumps[2] and jumps[2] < 1e-3
    # independent check: one-sided fourth-order differences of the twists at the knots
    h, c = np.diff(r.times), np.array([25, -48, 36, -16, 3]) / 12
    for k in r.knots[1:-1]:
        left = c @ r.twists[k - np.arange(5)] / h[k - 1]
        right = -(c @ r.twists[k + np.arange(5)]) / h[k]
        assert np.abs(left - right).max() < 1e-3
    dc = casteljau.spline(WAYPOINTS, r.twists[r.knots], KNOT_TIMES, "double_geodesic")
    dc_jump = max(np.abs(dc.acceleration(t + 1e-7) - dc.acceleration(t - 1e-7)).max()
                  for t in KNOT_TIMES[1:-1])
    assert dc_jump > 100 * jumps[2]
    assert r.cost <= acceleration_cost(dc, RIGID, knots=KNOT_TIMES) * (1 + 1e-9)


def test_acceleration_cost_closed_forms():
    """Collinear data: both De Casteljau cubics are R0 exp(s(t) theta^) (s the Hermite cubic), so
    J = 4 (a^2 + ab + b^2 - 3a - 3b + 3) |theta|^2 / T^3 with alpha = 1; converged in n."""
    theta, a, b, T = np.array([0.3, -1.2, 0.8]), 0.5, 2.0, 1.7
    g0, gf = np.eye(4), se3.pose(so3.exp(theta), np.zeros(3))
    J = 4 * (a * a + a * b + b * b - 3 * a - 3 * b + 3) * theta @ theta / T**3
    for structure in ("double_geodesic", "screw"):
        c = casteljau.cubic(g0, np.r_[a * theta / T, 0, 0, 0], gf, np.r_[b * theta / T, 0, 0, 0],
                            structure, T=T)
        assert abs(acceleration_cost(c) - J) < 1e-10 * J
    c = casteljau.cubic(G0, X0, GF, XF, "screw")
    assert abs(acceleration_cost(c, RIGID, n=8, panels=4)
               - acceleration_cost(c, RIGID, n=32, panels=16)) < 1e-10
    with pytest.raises(ValueError):
        acceleration_cost(c, n=0)
