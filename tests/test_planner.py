"""Fast re-solves of the Section 3.1 spline (ocp.Planner) and the Riccati step (ocp.riccati).

References independent of the fast path: IPOPT on the lifted NLP (ocp.solve_spline, itself
verified in tests/test_ocp.py), and the KKT system of a random linear-quadratic problem solved
densely by numpy.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from symse3 import codegen, se3
from symse3.ocp import Planner, acceleration_cost, riccati, solve_spline
from symse3.ocp import planner as planner_module
from symse3.ocp.trajectory import SplineCurve


def _case(rng):
    return (se3.exp(0.5 * rng.normal(size=6)), 0.5 * rng.normal(size=6),
            se3.exp(rng.normal(size=6)), 0.5 * rng.normal(size=6))


@pytest.fixture(scope="module")
def planner():
    return Planner(N=64)


def test_riccati_step_solves_the_kkt_system():
    """A random convex LQ problem with fixed initial components and terminal equalities: the
    Riccati step and its re-solve (same matrices, new right-hand side) against the dense KKT
    solution, multipliers included."""
    rng = np.random.default_rng(4)
    nx, nu, nt, N = 4, 2, 3, 5
    nxu = nx + nu
    Hs = [(lambda a: a @ a.T + 0.5 * np.eye(nxu))(rng.normal(size=(nxu, nxu))) for _ in range(N)]
    HN = (lambda a: a @ a.T)(rng.normal(size=(nx, nx)))
    Fs = [rng.normal(size=(nx, nxu)) for _ in range(N)]
    C, free = rng.normal(size=(nt, nx)), np.array([0.0, 0.0, 1.0, 1.0])
    factor = riccati.factor_function(nx, nu, nt, N)
    resolve = riccati.resolve_function(nx, nu, nt, N)

    def dense(g, d, gN, c):
        """KKT of min sum 1/2 z^T H z + g^T z s.t. dynamics, terminal, fixed x_0 parts."""
        nz = (N + 1) * nx + N * nu
        xs = [slice(k * nxu, k * nxu + nx) for k in range(N + 1)]
        us = [slice(k * nxu + nx, (k + 1) * nxu) for k in range(N)]
        Hm, gv, rows, rhs = np.zeros((nz, nz)), np.zeros(nz), [], []
        for k in range(N):
            idx = np.r_[np.arange(nz)[xs[k]], np.arange(nz)[us[k]]]
            Hm[np.ix_(idx, idx)] += Hs[k]
            gv[idx] += g[:, k]
            row = np.zeros((nx, nz))
            row[:, idx], row[:, xs[k + 1]] = Fs[k], -np.eye(nx)
            rows.append(row)
            rhs.append(-d[:, k])
        Hm[xs[N], xs[N]] += HN
        gv[xs[N]] += gN
        term = np.zeros((nt, nz))
        term[:, xs[N]] = C
        fix = np.zeros((2, nz))
        fix[[0, 1], [0, 1]] = 1.0
        A = np.vstack([*rows, term, fix])
        b = np.concatenate([*rhs, -c, np.zeros(2)])
        K = np.block([[Hm, A.T], [A, np.zeros((len(b), len(b)))]])
        sol = np.linalg.solve(K, np.concatenate([-gv, b]))
        z, mult = sol[:nz], sol[nz:]
        return (np.stack([z[s] for s in xs], axis=1), np.stack([z[s] for s in us], axis=1),
                mult[:N * nx].reshape(N, nx).T, mult[N * nx:N * nx + nt])

    def rhs():
        return rng.normal(size=(nxu, N)), rng.normal(size=(nx, N)), rng.normal(size=nx), \
            rng.normal(size=nt)

    g, d, gN, c = rhs()
    out = factor(np.hstack(Hs), g, np.hstack(Fs), d, HN, gN, C, c, free, 10.0)
    for got, want in zip(out[:4], dense(g, d, gN, c), strict=True):
        off = np.abs(np.array(got).reshape(want.shape) - want).max()
        assert off < 1e-9 * (1 + np.abs(want).max())
    g, d, gN, c = rhs()
    again = resolve(g, np.hstack(Fs), d, gN, C, c, free, 10.0, *out[4:])
    for got, want in zip(again, dense(g, d, gN, c), strict=True):
        off = np.abs(np.array(got).reshape(want.shape) - want).max()
        assert off < 1e-9 * (1 + np.abs(want).max())


def test_planner_matches_ipopt_cold_and_warm(planner):
    """The first call (Newton from De Casteljau) and warm re-solves for goals moved a little
    reach solve_spline's optimum to 1e-8 relative in J (measured: ~1e-14) and its poses."""
    rng = np.random.default_rng(0)
    g0, X0, gf, Xf = _case(rng)
    planner.reset()
    for i in range(6):
        res = planner.solve(g0, X0, gf, Xf, 1.0)
        ref = solve_spline(g0, X0, gf, Xf, T=1.0, N=64)
        assert res.stats["solver"] == "riccati" and not res.stats["fallback"]
        assert abs(res.cost - ref.cost) <= 1e-8 * ref.cost
        assert np.abs(res.poses - ref.poses).max() < 1e-8
        assert np.abs(res.twists - ref.twists).max() < 1e-7
        assert np.abs(res.poses[-1] - gf).max() < 1e-12 and np.abs(res.twists[0] - X0).max() == 0
        if i:
            assert res.stats["newton_steps"] <= 1    # warm: chord steps, at most one refresh
        gf = gf @ se3.exp(0.02 * rng.normal(size=6))
    # a new duration and start rescale the warm start
    g0b = g0 @ se3.exp(0.05 * rng.normal(size=6))
    res = planner.solve(g0b, X0, gf, Xf, 1.3)
    ref = solve_spline(g0b, X0, gf, Xf, T=1.3, N=64)
    assert abs(res.cost - ref.cost) <= 1e-8 * ref.cost and res.times[-1] == 1.3


def test_planner_on_random_data_and_its_curve(planner):
    rng = np.random.default_rng(8)
    for _ in range(3):
        planner.reset()
        case = _case(rng)
        res = planner.solve(*case, 2.0)
        ref = solve_spline(*case, T=2.0, N=64)
        assert abs(res.cost - ref.cost) <= 1e-8 * ref.cost
    curve = SplineCurve(res)
    assert np.abs(curve.pose(res.times) - res.poses).max() < 1e-12
    assert abs(acceleration_cost(curve, knots=res.times, n=8) - res.cost) < 1e-6 * res.cost


def test_planner_falls_back_to_ipopt_and_validates_input(planner):
    """max_iter = 1 cannot converge: the call falls back to IPOPT and says so."""
    rng = np.random.default_rng(1)
    case = _case(rng)
    hasty = Planner(N=64, max_iter=1)
    res = hasty.solve(*case, 1.0)
    assert res.stats["fallback"] and res.stats["solver"] == "ipopt"
    assert abs(res.cost - solve_spline(*case, N=64).cost) < 1e-9 * res.cost
    with pytest.raises(ValueError, match="T"):
        planner.solve(*case, -1.0)
    bad = case[0].copy()
    bad[:3, :3] *= 2
    with pytest.raises(ValueError, match="rotation"):
        planner.solve(bad, *case[1:], 1.0)


def test_planners_in_threads_are_independent():
    """One Planner per thread (each holds its warm start): results bit for bit those of a
    serial run; the generated code is shared."""
    rng = np.random.default_rng(3)
    cases = [_case(rng) for _ in range(2)]
    serial = [Planner(N=64).solve(*c, 1.0).cost for c in cases]
    out = [None, None]

    def work(i):
        out[i] = Planner(N=64).solve(*cases[i], 1.0).cost

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out == serial


def test_a_new_N_starts_on_the_stage_kernels_and_moves_to_its_own_library(tmp_path,
                                                                          monkeypatch):
    """A Planner for an N whose library is not in the cache compiles nothing for it: it runs
    the horizon in CasADi's virtual machine on the stage kernels (compiled once per metric)
    while the library generated for N is built in the background (a -O0 build, then the
    optimised one), and moves to each as it lands, keeping its warm start and factorisation:
    the same optimum throughout, and as a Planner built on the optimised library."""
    monkeypatch.setenv("SYMSE3_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(planner_module, "_BUILDS", {})
    N, goal = 6, se3.exp([0.0, 0.3, 1.0, 1.0, 0.2, 0.0])
    planner = Planner(N=N)
    assert planner._pending is not None and planner._quick is None
    assert not isinstance(planner._newton, codegen.CFunction)
    first = planner.solve(np.eye(4), np.zeros(6), goal, np.zeros(6), T=1.0)
    planner._pending.result(timeout=240)
    moved = goal @ se3.exp([0, 0, 0, 0.01, 0, 0])
    second = planner.solve(np.eye(4), np.zeros(6), moved, np.zeros(6), T=1.0)
    assert isinstance(planner._newton, codegen.CFunction) and second.stats["chord_steps"] > 0
    assert planner._quick is not None
    deadline = time.monotonic() + 240
    while not planner._quick.optimised.exists():
        assert time.monotonic() < deadline, "the background compile did not finish"
        time.sleep(0.2)
    again = planner.solve(np.eye(4), np.zeros(6), goal, np.zeros(6), T=1.0)
    assert planner._quick is None and again.stats["solver"] == "riccati"
    monkeypatch.setattr(planner_module, "_BUILDS", {})  # a new Planner: the optimised library
    reference = Planner(N=N)
    assert reference._pending is None and reference._quick is None
    expected = reference.solve(np.eye(4), np.zeros(6), goal, np.zeros(6), T=1.0)
    assert abs(first.cost - expected.cost) < 1e-9 * expected.cost
    assert abs(again.cost - expected.cost) < 1e-9 * expected.cost
    assert abs(second.cost - reference.solve(np.eye(4), np.zeros(6), moved, np.zeros(6),
                                             T=1.0).cost) < 1e-9 * second.cost
    with codegen.optimised():     # timed code: a new N waits for its optimised library
        timed = Planner(N=5)
    assert timed._pending is None and timed._quick is None
    assert isinstance(timed._newton, codegen.CFunction)
