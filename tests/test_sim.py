"""The code-generated closed-loop simulator (symse3.sim) in the paper's mobile-manipulator setting.

Properties checked: the generated C equals the SX step; RK4's exact response of the linear
actuator lag and of the drift; the reference tables; tracking with zero initial error (measured
errors in the docstrings, docs/simulator.md), convergence from an initial error, the joint
controller on its IK reference, and odometry drift: it degrades the joint controller (which
trusts the measured base coordinates) but not the workspace controllers (which measure the end
effector in the workspace).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from symse3 import casteljau, codegen, se3, sim
from symse3.robot import mobile_manipulator

Q0 = sim.PAPER_Q0
DRIFT = sim.Disturbances(drift_rate=[0.02, 0.02, 0.01])  # 2 cm/s in x and y, 0.57 deg/s


@pytest.fixture(scope="module")
def robot():
    return mobile_manipulator()


@pytest.fixture(scope="module")
def tracking(robot):
    """Zero initial error, perfect model, the paper's reference (6 s, 1 ms, exact table)."""
    out = {c: sim.simulate(robot, controller=c, q0=Q0, compiled=False) for c in sim.CONTROLLERS}
    out["continuous"] = sim.simulate(robot, controller="workspace-dynamic", q0=Q0,
                                     hold="continuous", compiled=False)
    return out


@pytest.fixture(scope="module")
def drifting(robot):
    return {c: sim.simulate(robot, controller=c, q0=Q0, disturbances=DRIFT, compiled=False)
            for c in sim.CONTROLLERS}


def _random_inputs(robot, rng, hold="zoh"):
    n = robot.nq
    q = Q0 + rng.normal(0, 0.1, n)
    x = np.concatenate([q, rng.normal(0, 0.3, n), rng.normal(0, 5, n), rng.normal(0, 0.02, n)])
    g = robot.fk(q) @ se3.exp(rng.normal(0, 0.1, 6))
    ref = sim.packing_functions(robot)["reference"](
        g, rng.normal(0, 0.3, 6), rng.normal(0, 0.3, 6), q + 0.01, rng.normal(0, 0.2, n),
        rng.normal(0, 0.2, n))
    ref = np.array(ref).ravel()
    gains = sim.Gains(Kp=rng.uniform(10, 100, n), Kd=rng.uniform(1, 20, n),
                      weights=rng.uniform(0.5, 2, n), k_null=rng.uniform(0, 2, n))
    dist = sim.Disturbances(base_lag=0.05, drift_rate=rng.normal(0, 0.02, 3), drift_scale=0.03)
    p = sim.pack_parameters(robot, gains, dist, 1e-3, Q0, Q0 + 0.05)
    refs = [ref] if hold == "zoh" else [ref, ref + 1e-3, ref + 2e-3]
    return x, refs, p


# ---------------------------------------------------------------------------------------------
# the step
# ---------------------------------------------------------------------------------------------

def test_generated_c_equals_the_sx_step(robot):
    """The three controllers' steps (zoh) and the continuous one, and the observation: C vs
    CasADi's SX virtual machine at random states, references and parameters (lag, drift on)."""
    steps = [sim.step_function(robot, c, "inertia_diagonal", "zoh") for c in sim.CONTROLLERS]
    steps.append(sim.step_function(robot, "workspace-dynamic", "inertia_diagonal", "continuous"))
    obs = sim.observation_function(robot)
    lib = codegen.build(steps + [obs], "test_sim_steps")
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(5):
        for f in steps:
            x, refs, p = _random_inputs(robot, rng, "continuous" if f.n_in() == 5 else "zoh")
            for a, b in zip(f(x, *refs, p), lib[f.name()](x, *refs, p), strict=True):
                a, b = np.array(a), np.array(b)
                worst = max(worst, np.abs(a - b).max() / (1 + np.abs(a).max()))
        x, refs, p = _random_inputs(robot, rng)
        worst = max(worst, np.abs(np.array(obs(x, refs[0], p)) -
                                  np.array(lib[obs.name()](x, refs[0], p))).max())
    assert worst < 1e-12


def test_compiled_run_equals_the_virtual_machine(robot):
    """simulate(compiled=True) (generated C through ctypes) = compiled=False, with lag and drift."""
    dist = sim.Disturbances(base_lag=0.05, drift_rate=[0.01, 0.0, 0.005], drift_scale=0.02)
    a, b = (sim.simulate(robot, controller="workspace-pinv", duration=0.2, disturbances=dist,
                         compiled=c) for c in (True, False))
    for key in ("q", "dq", "tau", "tau_applied", "phi", "pose_error_angle", "drift"):
        x, y = getattr(a, key), getattr(b, key)
        assert np.abs(x - y).max() <= 1e-12 * (1 + np.abs(y).max()), key
    assert a.wall_time > 0 and a.real_time_factor > 0  # speed: bench/bench_sim.py


def test_actuator_lag_and_drift_are_integrated_exactly(robot):
    """Within a step the command is held, so RK4 integrates the lag T a' = u - a with the
    factor R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24, z = -dt/T, and the drift d' = r + s dq to
    d + dt r + s (q_next - q); ideal actuators record the command."""
    rng = np.random.default_rng(3)
    n = robot.nq
    f = sim.step_function(robot, "joint", "inertia_diagonal", "zoh")
    lay = sim.state_layout(n)
    for _ in range(3):
        x, refs, p = _random_inputs(robot, rng)
        x_next, y = (np.array(v).ravel() for v in f(x, refs[0], p))
        P = {k: p[s] for k, (s, _) in sim.parameter_layout(n).items()}
        u, a = y[:n], x[lay["tau_act"][0]]
        z = -P["dt"][0] / np.where(P["lag"] > 0, P["lag"], 1.0)
        R = 1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24
        expected = np.where(P["lag"] > 0, u + (a - u) * R, u)
        assert np.abs(x_next[lay["tau_act"][0]] - expected).max() < 1e-12 * np.abs(u).max()
        assert np.all(y[n:2 * n][P["lag"] > 0] == a[P["lag"] > 0])  # applied = lag state
        dq_span = x_next[lay["q"][0]] - x[lay["q"][0]]
        drift = x[lay["drift"][0]] + P["dt"][0] * P["drift_rate"] + P["drift_scale"] * dq_span
        assert np.abs(x_next[lay["drift"][0]] - drift).max() < 1e-15


def test_reference_tables(robot):
    """'sampled' (eqs. 24-25 and the naive derivative) agrees with 'exact' to O(dt^2): V_k is
    the mean twist over [t_k, t_k+1], (V_k - V_{k-1}) / dt a central difference at t_k."""
    curve = sim.paper_reference(robot)
    errs = []
    for dt in (0.02, 0.01):
        t = np.arange(0, 6.0 + dt / 2, dt)
        ex = sim.reference_table(robot, curve, t, "exact")
        sa = sim.reference_table(robot, curve, t, "sampled")
        mid = sim.reference_table(robot, curve, t[:-1] + dt / 2, "exact")
        assert np.abs(ex[:16] - sa[:16]).max() < 1e-15
        errs.append((np.abs(sa[16:22, :-1] - mid[16:22]).max(),
                     np.abs(sa[22:28, 1:-1] - ex[22:28, 1:-1]).max()))
    assert errs[0][0] < 1e-4 and errs[1][0] < errs[0][0] / 3.5
    assert errs[0][1] < 1e-3 and errs[1][1] < errs[0][1] / 3.5
    sampled = casteljau.sample_and_hold(curve, 0.01)
    table = sim.reference_table(robot, sampled, sampled.times, "sampled")
    assert np.abs(table - sim.reference_table(robot, curve, sampled.times, "sampled")).max() \
        < 1e-10


# ---------------------------------------------------------------------------------------------
# closed loop
# ---------------------------------------------------------------------------------------------

def test_zero_initial_error_tracking(tracking):
    """Measured (max over 6 s, rotation / translation): workspace-dynamic 8.5e-5 rad /
    5.1e-5 m with the torque held over 1 ms (the hold's error), 1e-13 with the controller at
    every RK4 stage (the reference is invariant, as for the rigid body); workspace-pinv 1.6e-2
    rad / 1.2 cm (eqs. 20-21 leave out Jdot dq - coad(X) X); joint 5.4e-5 rad / 2.9e-5 m."""
    e = {k: (r.pose_error_angle.max(), r.pose_error_translation.max())
         for k, r in tracking.items()}
    assert e["workspace-dynamic"][0] < 2e-4 and e["workspace-dynamic"][1] < 1e-4
    assert e["continuous"][0] < 1e-10 and e["continuous"][1] < 1e-10
    assert 3e-3 < e["workspace-pinv"][0] < 0.03 and 3e-3 < e["workspace-pinv"][1] < 0.03
    assert e["joint"][0] < 2e-4 and e["joint"][1] < 1e-4


def test_joint_controller_tracks_its_ik_reference(tracking, robot):
    res = tracking["joint"]
    assert np.abs(res.q - res.ik.q).max() < 1e-4
    assert np.abs(res.dq - res.ik.dq).max() < 1e-3
    # the feedforward of eq. (22) carries it: the PD part is small
    tau_ff = np.array(robot.function("inverse_dynamics").map(len(res.tau))(
        res.ik.q[:-1].T, res.ik.dq[:-1].T, res.ik.ddq[:-1].T)).T
    assert np.abs(res.tau - tau_ff).max() < 0.02 * np.abs(tau_ff).max()


@pytest.mark.parametrize("controller", sim.CONTROLLERS)
def test_initial_error_converges(robot, controller):
    """From 17.2 deg and 5.7 cm (the paper setting's default initial error), 6 s."""
    res = sim.simulate(robot, controller=controller, compiled=False)
    a0, t0 = res.pose_error_angle[0], res.pose_error_translation[0]
    assert a0 > 0.29 and t0 > 0.05
    tail = slice(-1000, None)  # the last second
    bound = 0.05 if controller == "workspace-pinv" else 1e-3  # pinv: its own tracking error
    assert res.pose_error_angle[tail].max() < bound * a0
    assert res.pose_error_translation[tail].max() < bound * t0
    assert res.phi[-1] < 1e-3 * res.phi[0]


def test_odometry_drift_degrades_the_joint_controller_only(drifting):
    """Base drift of (2 cm/s, 2 cm/s, 0.57 deg/s) for 6 s (17 cm, 3.4 deg): the joint controller
    keeps the MEASURED joints on the IK reference, so the end effector is off by the drift
    (measured 21 cm, 3.4 deg at the end); the workspace controllers see the true end effector
    (dynamic: 0.35 mm, 0.002 deg)."""
    joint = drifting["joint"]
    assert np.abs(joint.q_measured - joint.ik.q).max() < 1e-2  # PD against the drift rate
    assert joint.pose_error_translation[-1] > 0.15
    assert joint.pose_error_angle[-1] > 0.05
    dyn = drifting["workspace-dynamic"]
    assert dyn.pose_error_translation.max() < 2e-3 and dyn.pose_error_angle.max() < 1e-3
    assert np.abs(dyn.drift[-1, :3] - 6.0 * np.array([0.02, 0.02, 0.01])).max() < 1e-12
    pinv = drifting["workspace-pinv"]
    assert pinv.pose_error_translation.max() < 0.03
    assert joint.pose_error_translation[-1] > 100 * dyn.pose_error_translation[-1]


def test_base_lag_is_seen_by_every_controller(robot):
    """A 0.3 s lag of the base actuators: the applied base force lags the command, and the
    tracking error of the workspace controller grows (measured max 1.8 cm for
    workspace-dynamic; the joint controller's stiff base PD keeps it to 2.2 mm: see
    docs/simulator.md)."""
    lag = sim.Disturbances(base_lag=0.3)
    res = sim.simulate(robot, controller="workspace-dynamic", q0=Q0, disturbances=lag,
                       compiled=False)
    base = slice(0, 3)
    assert np.abs(res.tau[:, base] - res.tau_applied[:, base]).max() > 1.0
    assert np.all(res.tau[:, 3:] == res.tau_applied[:, 3:])
    assert 2e-3 < res.pose_error_translation.max() < 0.05


def test_paper_setting_defaults(robot):
    res = sim.simulate(duration=0.1, compiled=False)
    assert res.q.shape == (101, 9) and res.tau.shape == (100, 9) and res.ee.shape == (101, 4, 4)
    assert res.controller == "workspace-dynamic" and res.ik is None
    assert np.allclose(res.q[0], Q0 + sim.PAPER_INITIAL_ERROR)
    assert np.allclose(res.reference[0], robot.fk(Q0))
    assert abs(np.degrees(res.pose_error_angle[0]) - 17.24) < 0.01
    summary = res.summary()
    assert summary["max_angle"] == res.pose_error_angle.max()
    assert summary["rms_translation"] <= summary["max_translation"]
    assert summary["peak_torque"] == np.abs(res.tau).max()


# ---------------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, match", [
    (dict(controller="transpose"), "controller"),
    (dict(dt=0.0), "dt"),
    (dict(duration=0.0105), "multiple of dt"),
    (dict(q0=np.zeros(4)), "q0"),
    (dict(dq0=[np.nan] * 9), "dq0"),
    (dict(hold="foh"), "hold"),
    (dict(weighting="diag"), "weighting"),
    (dict(hold="continuous", reference_mode="sampled"), "continuous"),
    (dict(controller="joint", hold="continuous"), "continuous"),
    (dict(reference_mode="linear"), "reference_mode"),
    (dict(duration=7.0), "nonzero twist"),
    (dict(gains=sim.Gains(K1=np.diag([-1.0, 1.0, 2.0]))), "K1"),
    (dict(gains=sim.Gains(d_null=-1.0)), "d_null"),
    (dict(gains=sim.Gains(weights=np.zeros(9))), "weights"),
    (dict(disturbances=sim.Disturbances(base_lag=-0.1)), "base_lag"),
    (dict(disturbances=sim.Disturbances(drift_rate=[1.0, 2.0])), "drift_rate"),
    (dict(disturbances=sim.Disturbances(base_joints=[12])), "base_joints"),
    (dict(gains={"K1": 1}), "Gains"),
    (dict(reference="curve"), "reference"),
])
def test_bad_input_is_a_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sim.simulate(**{"duration": 0.01, "compiled": False, **kwargs})


def test_user_reference_needs_q0_and_sampled_curves_need_sampled_mode(robot):
    curve = sim.paper_reference(robot)
    with pytest.raises(ValueError, match="q0"):
        sim.simulate(robot, curve, duration=0.01, compiled=False)
    sampled = casteljau.sample_and_hold(curve, 1e-3)
    with pytest.raises(ValueError, match="sampled"):
        sim.simulate(robot, sampled, q0=Q0, duration=0.01, compiled=False)
    res = sim.simulate(robot, sampled, q0=Q0, duration=0.01, reference_mode="sampled",
                       compiled=False)
    assert res.pose_error_translation.max() < 1e-4
    with pytest.raises(ValueError, match="steps"):
        sim.run_function(robot, "joint", "constant", "zoh", 0)
    assert isinstance(sim.step_function(robot), ca.Function)


def test_a_long_run_is_the_whole_run_in_chunks(robot):
    """The simulator runs the generated loop in chunks of sim_run.CHUNK steps, carrying the
    state across: in CasADi's virtual machine (no compiler rounding) a run over three chunks
    equals ONE mapaccum over all its steps bit for bit, and keeping every 7th state keeps
    exactly those states."""
    from symse3.sim import run as sim_run

    steps = 2 * sim_run.CHUNK + 37
    kw = dict(controller="workspace-pinv", duration=steps * 1e-3, compiled=False,
              disturbances=DRIFT)
    res = sim.simulate(robot, **kw)
    ref = sim.paper_reference(robot)
    refs = sim.reference_table(robot, ref, 1e-3 * np.arange(steps + 1))
    whole = sim.run_function(robot, "workspace-pinv", "inertia_diagonal", "zoh", steps)
    x0 = np.r_[res.q[0], res.dq[0], np.zeros(2 * robot.nq)]
    x0[2 * robot.nq:3 * robot.nq] = res.tau_applied[0]  # the lag starts at the first command
    X, Y, E = (np.array(a) for a in whole(x0, refs, res.params))
    n = robot.nq
    assert np.array_equal(X[:n].T, res.q) and np.array_equal(X[n:2 * n].T, res.dq)
    assert np.array_equal(Y[:n].T, res.tau) and np.array_equal(E[0], res.pose_error_angle)
    kept = sim.simulate(robot, **kw, record_every=7)
    idx = np.r_[np.arange(0, steps + 1, 7), steps]
    assert np.array_equal(kept.times, res.times[idx]) and np.array_equal(kept.q, res.q[idx])
    assert np.array_equal(kept.tau, res.tau[idx[idx < steps]])
    assert np.array_equal(kept.reference, res.reference[idx])
    with pytest.raises(ValueError, match="record_every"):
        sim.simulate(robot, **kw, record_every=0)


def test_memory_of_a_long_run_is_bounded_by_what_it_keeps(tmp_path):
    """A 200 s run at 1 kHz that keeps every 1000th state needs about the memory of a 20 s
    one: the expression graph, the library and its work arrays are those of one chunk
    (before chunking, 200 s took 8.4 GB to build its graph)."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import resource, sys
        import numpy as np
        from symse3 import casteljau, sim
        from symse3.robot import mobile_manipulator
        r = mobile_manipulator()
        p = sim.paper_reference(r)
        rest = casteljau.cubic(p.pose(0.0), np.zeros(6), p.pose(p.T), np.zeros(6),
                               "double_geodesic", 6.0)
        res = sim.simulate(r, rest, q0=sim.PAPER_Q0, duration=float(sys.argv[1]),
                           record_every=1000)
        assert res.pose_error_translation[-1] < 1e-4
        print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)  # KB
    """)
    peak = {}
    for seconds in (20, 200):
        proc = subprocess.run([sys.executable, "-c", code, str(seconds)], capture_output=True,
                              text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
        peak[seconds] = int(proc.stdout.split()[-1]) / 1024  # MB
    assert peak[200] < peak[20] + 100, peak
