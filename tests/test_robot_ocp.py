"""The acceleration-cost motion of the robot (ocp.solve_robot_motion) and its fast re-solve
(ocp.RobotPlanner), on the paper's mobile manipulator.

References independent of the solver: the free-body optimum of Section 3.1 (ocp.solve_spline:
the redundant robot can follow it), the limits checked on a fine resampling of the continuous
trajectory (not on the grid the NLP sees), the closed-loop simulator tracking the result, and
IPOPT for the interior-point re-solve.
"""

from __future__ import annotations

import copy

import casadi as ca
import numpy as np
import pytest

from symse3 import control, se3, sim
from symse3.ocp import RobotPlanner, SolveError, interior, solve_robot_motion, solve_spline
from symse3.ocp import reach as ocp_reach
from symse3.robot import mobile_manipulator

Q0, T = sim.PAPER_Q0, 6.0


@pytest.fixture(scope="module")
def robot():
    return mobile_manipulator()


@pytest.fixture(scope="module")
def task(robot):
    """The paper setting: fk(q0) to the end of the reference of Figures 7-8, its end twist."""
    ref = sim.paper_reference(robot)
    return ref.pose(ref.T), ref.twist(ref.T)


@pytest.fixture(scope="module")
def tight(robot):
    """The robot with a base x speed limit of 0.22 m/s and a shoulder (puma_joint2) torque limit
    of 42 N m (the free motion needs 0.35 m/s and 44 N m), so that position (wrist joint 5 at
    its 100 deg), velocity and torque limits all bind on the paper's motion."""
    r = copy.copy(robot)
    r.velocity_limit, r.effort_limit = robot.velocity_limit.copy(), robot.effort_limit.copy()
    r.velocity_limit[0], r.effort_limit[4] = 0.22, 42.0
    return r


@pytest.fixture(scope="module")
def limited(tight, task):
    return solve_robot_motion(tight, Q0, task[0], T, Xf=task[1])


def test_free_motion_approaches_the_spline_optimum(robot, task):
    """Limits off, regularisation -> 0: J of the end-effector curve tends to the free-body
    optimum for the same boundary data (measured: 6e-6 relative at eps = 1e-2, 3e-8 at
    1e-4)."""
    gf, Xf = task
    J_opt = solve_spline(robot.fk(Q0), np.zeros(6), gf, Xf, T=T, N=64).cost
    coarse = solve_robot_motion(robot, Q0, gf, T, Xf=Xf, limits=False, regularization=1e-2)
    fine = solve_robot_motion(robot, Q0, gf, T, Xf=Xf, limits=False, regularization=1e-4,
                              warm_start=coarse)
    gaps = [(m.J - J_opt) / J_opt for m in (coarse, fine)]
    assert -1e-9 < gaps[1] < gaps[0] < 1e-4 and gaps[1] < 1e-6
    for m in (coarse, fine):
        g, X, _ = m.curve.evaluate(np.array([0.0, T]))
        assert np.abs(g[0] - robot.fk(Q0)).max() < 1e-12 and np.abs(X[0]).max() < 1e-12
        assert np.abs(se3.log(se3.inv(gf) @ g[1])).max() < 1e-8
        assert np.abs(X[1] - Xf).max() < 1e-8
    # without limits the paper's motion takes wrist joint 5 beyond its 100 degrees
    assert coarse.margins["position"].min() < -0.1


def test_limits_hold_between_grid_points(limited, tight, robot, task):
    """Every limit holds to 1e-6 on a resampling 40 times finer than the grid; each kind binds
    somewhere (a margin below 1e-3), the free motion violates it, and the reported margins are
    not optimistic (exact for q and dq, polished peaks for torques near their limit)."""
    m = limited
    assert m.stats["success"]
    t = np.linspace(0.0, T, 40 * (len(m.times) - 1) + 1)
    q, dq, _ = m.trajectory.joints(t)
    tau = m.trajectory.torques(t)
    assert np.all(q >= tight.lower - 1e-6) and np.all(q <= tight.upper + 1e-6)
    assert np.all(np.abs(dq) <= tight.velocity_limit + 1e-6)
    assert np.all(np.abs(tau) <= tight.effort_limit + 1e-6)
    fine = {"position": np.minimum(tight.upper - q.max(0), q.min(0) - tight.lower),
            "velocity": tight.velocity_limit - np.abs(dq).max(0),
            "torque": tight.effort_limit - np.abs(tau).max(0)}
    free = solve_robot_motion(tight, Q0, task[0], T, Xf=task[1], limits=False)
    for kind in fine:
        assert m.margins[kind].min() < 1e-3, kind                      # it binds
        near = fine[kind] < 1.0
        assert np.all(m.margins[kind][near] <= fine[kind][near] + 1e-9), kind  # not optimistic
        assert free.margins[kind].min() < -1e-3, kind                  # and it matters
    assert m.J > free.J                                                  # limits cost something
    assert np.abs(m.tau - np.array(robot.function("inverse_dynamics").map(len(m.times))(
        m.q.T, m.dq.T, m.ddq.T)).T).max() < 1e-9


def test_tracked_by_the_joint_controller_within_the_limits(limited, tight):
    """The optimal joints are a reference for the joint controller: with the plant's stops and
    saturation on, tracked at 1 kHz to the accuracy of the paper's reference (tests/test_sim.py:
    2e-4 rad, 1e-4 m), every joint within its range and every torque within its limit."""
    m = limited
    res = sim.simulate(tight, reference=m.curve, controller="joint", q0=m.q[0], dq0=m.dq[0])
    assert res.pose_error_angle.max() < 2e-4 and res.pose_error_translation.max() < 1e-4
    assert res.ik is None                                       # the OCP's joints, no IK
    assert np.all(res.q >= tight.lower - 1e-6) and np.all(res.q <= tight.upper + 1e-6)
    assert np.all(np.abs(res.tau) <= tight.effort_limit * (1 + 1e-12))


def test_tracked_by_the_workspace_controller(limited, tight):
    """Its end-effector curve is a reference for the workspace controller (dynamic pull-back),
    tracked to the same accuracy in the paper's ideal plant. With its fixed posture that
    controller resolves the redundancy by its own weighted pseudoinverse, not by the OCP's
    joints, so the OCP's limits do not carry over to it (measured: joint 5 to 107.7 deg, the
    shoulder torque to 1.18x its limit; with the plant's limits on it saturates and loses the
    task: docs/ocp.md). The next test gives it the OCP's joints as its posture."""
    m = limited
    res = sim.simulate(tight, reference=m.curve, controller="workspace-dynamic", q0=m.q[0],
                       dq0=m.dq[0], limits=False, limit_handling=control.Limits.off())
    assert res.pose_error_angle.max() < 2e-4 and res.pose_error_translation.max() < 1e-4


def test_tracked_by_the_workspace_controller_with_its_joints_as_posture(limited, tight):
    """With the OCP's joints as the moving null-space posture (``posture="reference"``: their
    accelerations fed forward, the self-motion damped relative to theirs), the workspace
    controller follows the OCP's redundancy resolution too: in the plant with its limits on
    (hard stops, saturating actuators) and the controller's saturation on, the end effector
    tracks to the paper reference's accuracy, every joint stays in its range, every torque
    within its limit, and the joints stay within 1e-3 of the OCP's (measured: 8.7e-5 rad,
    3.6e-5 m, 4e-4)."""
    m = limited
    res = sim.simulate(tight, reference=m.curve, controller="workspace-dynamic", q0=m.q[0],
                       posture="reference")
    assert res.pose_error_angle.max() < 2e-4 and res.pose_error_translation.max() < 1e-4
    assert np.all(res.q >= tight.lower - 1e-6) and np.all(res.q <= tight.upper + 1e-6)
    assert np.all(np.abs(res.tau) <= tight.effort_limit * (1 + 1e-12))
    assert np.abs(res.q - m.curve.joints(res.times)[0]).max() < 1e-3
    with pytest.raises(ValueError, match="joints"):
        sim.simulate(tight, reference=sim.paper_reference(tight), q0=Q0, posture="reference",
                     duration=0.01)


@pytest.fixture(scope="module")
def planner(tight):
    return RobotPlanner(tight, N=60)


def test_planner_re_solves_to_the_ipopt_optimum(planner, tight, limited, task):
    """The interior point warm-started from the previous solution reaches IPOPT's optimum of
    the same NLP to 1e-8 relative in J, with the limits active (IPOPT from the interior
    point's trajectory, without its multipliers, and on the same torque tightenings)."""
    planner.reset()
    first = planner.solve(Q0, task[0], T, Xf=task[1])
    assert first.stats["solver"] == "ipopt"
    goal = task[0] @ se3.exp([0.0, 0.0, 0.03, 0.02, -0.01, 0.0])
    fast = planner.solve(Q0, goal, T, Xf=task[1])
    assert fast.stats["solver"] == "interior-point"
    ref = solve_robot_motion(tight, Q0, goal, T, Xf=task[1], warm_start=fast)
    assert ref.stats["rounds"] == 1
    assert abs(fast.J - ref.J) <= 1e-8 * ref.J and abs(fast.cost - ref.cost) <= 1e-8 * ref.cost
    assert np.abs(fast.q - ref.q).max() < 1e-5
    for kind in ("position", "velocity", "torque"):
        assert fast.margins[kind].min() > -1e-6


def test_tighten_bumps_the_check_points_around_each_excess_by_gain_times_it():
    """The torque bounds move by gain x the excess (+ 1e-7 N m) at the two check points that
    bracket each span over the limit, nothing where the torque is within it; none above 1e-7
    N m: False and no change."""
    import types

    from symse3.ocp import _robot_limits

    traj = types.SimpleNamespace(robot=types.SimpleNamespace(effort_limit=np.array([10.0, 5.0])))
    top = np.array([[10.2, 4.0], [9.0, 4.0], [9.0, 5.1]])        # 3 spans, 2 joints
    bottom = np.array([[-9.0, -4.0], [-10.5, -4.0], [-9.0, -4.0]])
    for gain in (1.0, 1.5):
        hi, lo = np.zeros((4, 2)), np.zeros((4, 2))
        assert _robot_limits.tighten(traj, hi, lo, (top, bottom), gain)
        b = _robot_limits._REFINE_TOL
        assert np.allclose(hi, [[gain * 0.2 + b, 0], [gain * 0.2 + b, 0],
                                [0, gain * 0.1 + b], [0, gain * 0.1 + b]])
        assert np.allclose(lo, [[0, 0], [gain * 0.5 + b, 0], [gain * 0.5 + b, 0], [0, 0]])
    hi, lo = np.zeros((4, 2)), np.zeros((4, 2))
    within = (np.minimum(top, [10.0, 5.0]), np.maximum(bottom, [-10.0, -5.0]))
    assert not _robot_limits.tighten(traj, hi, lo, within, 1.5)
    assert not hi.any() and not lo.any()


def test_a_new_horizon_compiles_nothing(planner, tight, task, monkeypatch):
    """The interior point's C is compiled per robot, not per N: with the N = 60 planner built,
    a planner for another N runs (IPOPT's first call, then the interior point) with the C
    compiler forbidden, and reaches IPOPT's optimum."""
    from symse3 import codegen

    def forbidden(*args):
        raise AssertionError("compiled for a new N")

    monkeypatch.setattr(codegen, "_compile", forbidden)
    other = RobotPlanner(tight, N=24)
    other.solve(Q0, task[0], T, Xf=task[1])
    goal = task[0] @ se3.exp([0.0, 0.0, 0.02, 0.01, 0.0, 0.0])
    fast = other.solve(Q0, goal, T, Xf=task[1])
    assert fast.stats["solver"] == "interior-point"
    ref = solve_robot_motion(tight, Q0, goal, T, N=24, Xf=task[1], warm_start=fast)
    assert abs(fast.J - ref.J) <= 1e-8 * ref.J


def test_a_cold_interior_point_reaches_ipopts_optimum(tight, task):
    """``cold="interior-point"``: the first call runs the structured interior point from the
    same guess as IPOPT, with IPOPT's globalisation (monotone barrier, filter line search), and
    the torque refinement rounds warm from there; it reaches IPOPT's optimum (measured: 2.6e-9
    relative in J, the limits binding, 4 rounds) with every limit held and the goal reached."""
    planner = RobotPlanner(tight, N=24, cold="interior-point")
    assert planner.build_time > 0                     # built (before, IPOPT solves cold calls)
    cold = planner.solve(Q0, task[0], T, Xf=task[1])
    assert cold.stats["solver"] == "interior-point" and cold.stats["rounds"] > 1
    ref = solve_robot_motion(tight, Q0, task[0], T, N=24, Xf=task[1])
    assert abs(cold.J - ref.J) <= 1e-7 * ref.J
    for kind in ("position", "velocity", "torque"):
        assert cold.margins[kind].min() > -1e-6
    g, X, _ = cold.curve.evaluate(np.array([T]))
    assert np.abs(se3.log(se3.inv(task[0]) @ g[0])).max() < 1e-8
    assert np.abs(X[0] - task[1]).max() < 1e-8
    with pytest.raises(ValueError, match="cold"):
        RobotPlanner(tight, N=24, cold="fatrop")
    planner.reset()                                   # a cold call again: the same motion
    again = planner.solve(Q0, task[0], T, Xf=task[1])
    assert again.stats["solver"] == "interior-point" and abs(again.J - cold.J) <= 1e-12 * cold.J


def test_a_cold_call_before_the_interior_point_is_built_goes_through_ipopt(tight, task,
                                                                         monkeypatch):
    """``cold="interior-point"`` does not make a first call wait for the interior point's
    build: while it is being built, IPOPT solves the call (and the next cold call, the build
    done, is the interior point's)."""
    import threading

    release = threading.Event()
    original = RobotPlanner._interior_point

    def slow(self, specialised):
        release.wait(60)
        return original(self, specialised)

    monkeypatch.setattr(RobotPlanner, "_interior_point", slow)
    planner = RobotPlanner(tight, N=24, cold="interior-point")
    solving = threading.Timer(0.5, release.set)     # the build ends while IPOPT runs
    solving.start()
    first = planner.solve(Q0, task[0], T, Xf=task[1])
    assert first.stats["solver"] == "ipopt" and first.stats["success"]
    planner.reset()
    again = planner.solve(Q0, task[0], T, Xf=task[1])
    assert again.stats["solver"] == "interior-point"
    assert abs(again.J - first.J) <= 1e-7 * first.J


def test_a_cold_interior_point_that_finds_no_step_falls_back_to_ipopt(tight, task,
                                                                      monkeypatch):
    """Where IPOPT would start its restoration phase (no step size acceptable to the filter),
    the cold interior point gives up and IPOPT solves the call."""
    from symse3.ocp import _cold_start

    monkeypatch.setattr(_cold_start._Filter, "step", lambda *args: None)
    planner = RobotPlanner(tight, N=24, cold="interior-point")
    assert planner.build_time > 0                     # built: the interior point is tried
    motion = planner.solve(Q0, task[0], T, Xf=task[1])
    assert motion.stats["solver"] == "ipopt" and motion.stats["success"]


def test_the_cold_start_reuses_its_factorisation_for_a_new_mu(tight, task):
    """The redirection (the direction again with its factorisation, no new Hessians) is the
    direction: for its own mu, and for another mu (the barrier's Sigma does not depend on
    mu; a wrong right-hand side would differ at O(1))."""
    from symse3.ocp import _cold_start
    from symse3.ocp import robot as _robot

    planner = RobotPlanner(tight, N=24, cold="interior-point")
    ip, n, N = planner.ip, tight.nq, 24
    z = np.zeros((len(_robot.CHECKS) * N + 1, n))
    q0, dq0, gf, Xf, T_, _ = _robot._check_inputs(tight, Q0, task[0], T, task[1], None, 1e-2)
    P, pt, bounds = planner._problem_data(q0, dq0, gf, Xf, T_, z, z)
    _, x, jerk = _robot._initial_guess(tight, q0, dq0, gf, Xf, T_, N)
    X, U, packed = _cold_start.start(ip, x.T, jerk.T, P, pt, *bounds, 0.1)
    point = [ca.DM(a) for a in (X, U, P, pt, packed["lam"], packed["nu"], packed["Ds"],
                                packed["Dt"], packed["Bs"], packed["Bt"], ip.free)] + \
        [ca.DM(_cold_start.RHO)]

    def close(a, b):
        for k in ("dx", "du", "lam_next", "nu_next", "dDs", "dDt", "alpha", "merit"):
            A, B = a[k].full(), b[k].full()
            # (rounding: the re-solve's products come in another order, and rho is 1e6)
            assert np.abs(A - B).max() <= 1e-8 * max(1.0, np.abs(B).max()), k

    out, index = _cold_start._direction(ip, point, 0, 0.1)
    assert np.isfinite(float(out["finite"]))
    close(_cold_start._redirected(ip, point, out, 0.1), out)
    other, same = _cold_start._direction(ip, point, index + 1, 0.02)
    assert same == index                                # the same regularisation
    close(_cold_start._redirected(ip, point, out, 0.02), other)
    assert np.abs(other["dDs"].full() - out["dDs"].full()).max() > 1e-3


def test_the_cold_start_pushes_bounded_states_inside_and_lowers_mu_when_allowed():
    """IPOPT's bound push (by 1e-2 max(1, |bound|), at most 1e-2 of the interval, nothing for a
    free side) and the barrier test of the cold start (mu falls only while the barrier error
    is below kappa mu, down to mu_min)."""
    from symse3.ocp import _cold_start

    lo, hi = np.array([0.0, -np.inf, -300.0, 1.0]), np.array([1.0, 2.0, np.inf, 1.001])
    v = np.array([0.0, 5.0, -400.0, 1.0])
    out = _cold_start.pushed(v, lo, hi)
    assert np.allclose(out, [0.01, 2.0 - 0.02, -300.0 + 3.0, 1.0 + 1e-5])
    inside = np.array([0.5, 0.0, 0.0, 1.0005])
    assert np.array_equal(_cold_start.pushed(inside, lo, hi), inside)
    kappa, mu = _cold_start._KAPPA_EPS, 0.1
    # err: (primal, dual, largest s z, smallest s z)
    assert _cold_start._next_mu([2 * kappa * mu, 0.0, mu, mu], mu, 1e-12) == mu
    # an error of 0.5 kappa mu allows a decrease from mu (to 0.2 mu), not one from there
    assert _cold_start._next_mu([0.5 * kappa * mu, 0.0, mu, mu], mu, 1e-12) == \
        pytest.approx(0.2 * mu)
    # the complementarity error counts: with every s z at mu, mu falls until |s z - mu'| is
    # above kappa mu'
    lowered = _cold_start._next_mu([0.0, 0.0, mu, mu], mu, 1e-12)
    assert lowered < mu and mu - lowered > kappa * lowered
    assert _cold_start._next_mu([0.0, 0.0, 0.0, 0.0], mu, 1e-12) == 1e-12     # to mu_min


def test_nan_probes_are_not_folded_away(planner, task):
    """The iteration's finiteness probes carry a NaN (CasADi folds ``0 * x`` and ``x - x`` to 0
    when a graph is built, so a product with zero cannot): a NaN point reads as not finite."""
    from symse3.ocp._interior_bounds import _probe

    x = ca.MX.sym("x", 3)
    assert np.isnan(float(ca.Function("probe", [x], [_probe([x])])([1.0, np.nan, 2.0])))
    assert float(ca.Function("probe", [x], [_probe([x])])([1.0, 0.5, 2.0])) == 3.5
    if planner._last is None:
        planner.solve(Q0, task[0], T, Xf=task[1])
    ip, L = planner.ip, planner.ip.layout
    X = np.full((L.nx, L.N + 1), np.nan)
    args = [X, np.zeros((L.nu, L.N)), np.zeros((L.nps, L.N)), np.zeros(L.npt),
            np.zeros((L.nx, L.N)), np.zeros(ip.n_eq), np.ones((4 * ip.m_s, L.N)),
            np.ones(4 * ip.m_t), np.zeros((4 * ip.m_s, L.N)), np.zeros(4 * ip.m_t), ip.free,
            ip.rho, 0.0, 0.0]
    out = dict(zip(("residuals", "cost", "point_finite"), ip._residuals_dm(args), strict=True))
    assert not np.isfinite(float(out["point_finite"]))


def test_a_non_finite_iterate_is_never_reported_as_converged(planner, task, monkeypatch):
    """A warm interior point whose step turns NaN (seen about once in 100 warm calls: the
    residuals of the NaN iterate then read 0.0) is not converged: the planner falls back to
    IPOPT and returns a finite motion. A start outside the limits gets the clear error of a
    fresh planner on the warm path too."""
    if planner._last is None:
        planner.solve(Q0, task[0], T, Xf=task[1])
    real = planner.ip._iterate_dm

    def poisoned(args):
        out = list(real(args))
        for name in ("X_next", "lam_next"):
            k = interior._OUTPUTS.index(name)
            out[k] = ca.DM.nan(*out[k].shape)
        return out

    monkeypatch.setattr(planner.ip, "_iterate_dm", poisoned)
    goal = task[0] @ se3.exp([0.0, 0.0, -0.02, -0.01, 0.02, 0.0])
    motion = planner.solve(Q0, goal, T, Xf=task[1])
    assert motion.stats["solver"] == "ipopt"
    assert np.isfinite(motion.q).all() and np.isfinite(motion.J)
    monkeypatch.undo()
    outside = Q0 + np.r_[np.zeros(7), 3.0, 0.0]  # wrist joint 5 beyond its limit
    assert planner._last is not None  # the warm path
    with pytest.raises(ValueError, match="outside the robot's limits"):
        planner.solve(outside, goal, T, Xf=task[1])


def test_infeasible_task_raises_solve_error(robot):
    """3 m in 0.3 s is beyond the velocity limits: IPOPT does not converge, and the SolveError
    carries its last iterate."""
    fast = robot.fk(Q0) @ se3.exp([0, 0, 0, 3.0, 0, 0])
    with pytest.raises(SolveError) as err:
        solve_robot_motion(robot, Q0, fast, 0.3, N=20, options={"ipopt.max_iter": 100})
    assert err.value.status != "Solve_Succeeded"
    assert err.value.iterate.q.shape == (21, robot.nq)


def test_a_goal_beyond_the_reach_is_refused_before_solving(robot, planner, task):
    """The base cannot leave its square (x, y within +-10 m) and the chain above it is 2.3 m
    long: a goal 14 m away (11.6 m below the floor) is refused at once with a SolveError that
    says by how much it is out of reach (IPOPT took 318 iterations and 3.6 s to report it
    infeasible), on the planner's warm path as on a fresh solve; never a reachable goal: the
    tip at 2,000 random configurations within the limits is inside the bound."""
    far = robot.fk(Q0) @ se3.exp([0, 0, 0, 14.0, 0, 0])
    for solve in (lambda: solve_robot_motion(robot, Q0, far, 4.0, N=20),
                  lambda: planner.solve(Q0, far, T, Xf=task[1])):
        with pytest.raises(SolveError, match=r"11\.6 m from every place its base") as err:
            solve()
        assert err.value.status == "Unreachable_Goal" and err.value.iterate is None
    c, U, lo, hi, r = ocp_reach.reach(robot)
    tips = robot.fk(robot.random_configurations(2000, np.random.default_rng(3)))[:, :3, 3]
    assert max(ocp_reach.distance_to_zonotope(p, c, U, lo, hi) for p in tips) <= r


def test_bad_input(robot, task):
    gf, _ = task
    with pytest.raises(ValueError, match="T"):
        solve_robot_motion(robot, Q0, gf, -1.0)
    with pytest.raises(ValueError, match="q0"):
        solve_robot_motion(robot, np.zeros(3), gf, T)
    with pytest.raises(ValueError, match="limits"):
        solve_robot_motion(robot, Q0 + np.r_[np.zeros(7), 3.0, 0.0], gf, T)
    with pytest.raises(ValueError, match="regularization"):
        solve_robot_motion(robot, Q0, gf, T, regularization=0.0)
    bad = gf.copy()
    bad[:3, :3] *= 2
    with pytest.raises(ValueError, match="rotation"):
        solve_robot_motion(robot, Q0, bad, T)
    with pytest.raises(ValueError, match="robot"):
        solve_robot_motion("puma", Q0, gf, T)
