"""The robot's physical limits (symse3.limits, control.Limits, sim.PlantLimits), measured.

Properties checked: the joint-limit term is minus the gradient of its potential (finite
differences) and acts only inside the margin; the stops push out and never pull; the damped
pseudoinverse is the undamped one bit for bit away from singularities and the damped formula
(numpy, from its definition) near them; the joint-limit term in the null space leaves the end
effector's acceleration unchanged (Pinocchio); and in closed loop on the mobile manipulator:
(a) with the study's drift no joint passes its limit by more than 0.05 deg and the end-effector
error stays within 2x of the ideal controller's; (b) through a wrist singularity the damped
controller keeps its torques within the effort limits and tracks, the undamped one blows up to
hundreds of times the limits; (c) with saturation on the commanded torque never exceeds the
effort limits. docs/control.md#limits has the numbers.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from symse3 import codegen, control, limits, se3, sim
from symse3.figures._control_cases import singular_reference
from symse3.robot import mobile_manipulator
from symse3.sim import step as sim_step

DRIFT = sim.Disturbances(drift_rate=(0.02, 0.02, 0.01), drift_scale=0.03)  # the study's
IDEAL = control.Limits.off()
K1, K2, KD = np.diag([3.0, 4.0, 6.0]), np.diag([1.0, 4.0, 5.0]), np.diag([4, 5, 6, 4, 5, 6.0])


@pytest.fixture(scope="module")
def robot():
    return mobile_manipulator()


def test_joint_limit_term_is_minus_the_gradient_of_its_potential():
    rng = np.random.default_rng(3)
    lo, hi = np.array([-1.0, -2.0, -np.inf, 0.0]), np.array([1.0, 0.5, np.inf, 3.0])
    k, m = np.array([10.0, 3.0, 5.0, 1.0]), np.array([0.2, 0.3, 0.2, 0.5])

    def psi(q):
        up = np.where(np.isfinite(hi), np.maximum(0, q - (hi - m)), 0)
        down = np.where(np.isfinite(lo), np.maximum(0, lo + m - q), 0)
        return 0.5 * np.sum(k * (up ** 2 + down ** 2))

    for _ in range(50):
        q = rng.uniform(-2.5, 3.5, 4)
        h = 1e-6
        grad = np.array([(psi(q + h * e) - psi(q - h * e)) / (2 * h) for e in np.eye(4)])
        term = limits.joint_limit_term(q, lo, hi, k, m)
        assert np.abs(term + grad).max() < 1e-6
        inside = (q > lo + m) & (q < hi - m)
        assert np.all(term[inside] == 0) and term[2] == 0  # no limit: no term


def test_stops_push_out_and_never_pull():
    rng = np.random.default_rng(4)
    lo, hi = -np.ones(3), np.ones(3)
    for _ in range(200):
        q, dq = rng.uniform(-1.2, 1.2, 3), rng.normal(0, 5, 3)
        t = limits.stop_torque(q, dq, lo, hi, np.full(3, 1e3), np.full(3, 30.0))
        assert np.all(t[q > hi] <= 0) and np.all(t[q < lo] >= 0)
        assert np.all(t[(q >= lo) & (q <= hi)] == 0)
    assert np.array_equal(limits.saturate(np.array([-3.0, 0.5, 7.0]), np.array([1.0, 1, np.inf])),
                          [-1.0, 0.5, 7.0])


def _controller_args(robot, q, dq, rng):
    g = robot.fk(q)
    return [q, dq, g @ se3.exp(rng.normal(0, 0.05, 6)), rng.normal(0, 0.2, 6),
            rng.normal(0, 0.2, 6), K1, K2, KD, np.ones(9), np.ones(9), 2 * np.ones(9), q]


def test_damping_is_zero_away_from_singularities_and_the_formula_near_them(robot):
    """Default Limits vs the same without damping: equal bit for bit at configurations with
    mu >= mu0; at the wrist singularity the torque is W^-1 J^T (J W^-1 J^T + l^2 C)^-1 applied
    as in the dynamic pull-back, with mu (of J J^T) and l^2 recomputed in numpy from their
    definition."""
    rng = np.random.default_rng(5)
    f = control.workspace_controller(robot, "dynamic", "inertia_diagonal")
    on = control.Limits(saturate=False, limit_gain=0.0)
    undamped = control.Limits(saturate=False, limit_gain=0.0, damping=0.0)
    q_singular = np.array([0, 0, 0, 0, 0, 0, 0, 1e-4, 0.0])  # L-shaped arm, wrist straight
    for q in [sim.PAPER_Q0 + rng.normal(0, 0.05, 9) for _ in range(5)] + [q_singular]:
        dq = rng.normal(0, 0.3, 9)
        args = _controller_args(robot, q, dq, rng)
        a = np.array(f(*args, *on.vectors(robot).values())[0]).ravel()
        b = np.array(f(*args, *undamped.vectors(robot).values())[0]).ravel()
        mu = float(f(*args, *on.vectors(robot).values())[5])
        J, M = robot.jacobian(q), robot.mass_matrix(q)
        Winv = np.diag(1 / np.diag(M))
        A0 = J @ Winv @ J.T
        S = np.diag([1, 1, 1, 2, 2, 2.0])  # l = 0.5 m
        An = S @ A0 @ S
        mean = np.trace(An) / 6
        # mu measured on J J^T (independent of the weights), the damping scaled by A0
        Am = S @ J @ J.T @ S
        mean_m = np.trace(Am) / 6
        mu_np = (np.sqrt(np.linalg.det(Am + 1e-12 * mean_m * np.eye(6)))
                 / (mean_m * (1 + 1e-12)) ** 3)
        assert mu == pytest.approx(mu_np, rel=1e-6, abs=1e-9)
        if mu >= on.mu0:
            assert np.array_equal(a, b)
            continue
        lam2 = 0.1 ** 2 * (1 - (mu / on.mu0) ** 2) * mean
        Jp = Winv @ J.T @ np.linalg.inv(A0 + lam2 * np.diag([1, 1, 1, 0.25, 0.25, 0.25]))
        X = J @ dq
        fw = control.workspace_wrench(robot.fk(q), X, *args[2:5], K1, K2, KD)
        acc = se3.coad(X) @ X + fw - robot.jacobian_dot_times_qdot(q, dq)
        null = -(q - q) - 2 * (dq - Jp @ J @ dq)
        expected = M @ (Jp @ acc + null - Jp @ J @ null) + robot.bias(q, dq)
        assert np.abs(a - expected).max() < 1e-8 * np.abs(expected).max()
        assert np.abs(b).max() > 10 * np.abs(a).max()  # undamped: much larger


def _pin_ee_acceleration(robot, q, dq, tau):
    model, data = robot.pin_model, robot.pin_model.createData()
    ddq = pin.aba(model, data, q, dq, tau)
    pin.forwardKinematics(model, data, q, dq, ddq)
    a = pin.getFrameAcceleration(model, data, robot.pin_frame_id, pin.LOCAL)
    return se3.from_pin(a.vector), ddq


def test_joint_limit_term_leaves_the_end_effector_acceleration_unchanged(robot):
    """Joint 5 inside its margin (95 deg of 100): the joint-limit term changes the joint
    accelerations (joint 5 pushed back) but not the end effector's, Xdot = coad(X) X + f
    (pin.aba)."""
    rng = np.random.default_rng(6)
    q = sim.PAPER_Q0.copy()
    q[7] = np.radians(95.0)
    dq = rng.normal(0, 0.3, 9)
    args = _controller_args(robot, q, dq, rng)
    with_term = control.workspace_torque(robot, *args[:8], limits=control.Limits(saturate=False))
    without = control.workspace_torque(robot, *args[:8], limits=IDEAL)
    X = robot.jacobian(q) @ dq
    target = se3.coad(X) @ X + control.workspace_wrench(robot.fk(q), X, *args[2:5], K1, K2, KD)
    acc1, ddq1 = _pin_ee_acceleration(robot, q, dq, with_term)
    acc0, ddq0 = _pin_ee_acceleration(robot, q, dq, without)
    assert np.abs(acc1 - target).max() < 1e-9 and np.abs(acc0 - target).max() < 1e-9
    assert np.abs(ddq1 - ddq0).max() > 0.01
    assert ddq1[7] - ddq0[7] < 0  # pushed back from the upper limit


# ---------------------------------------------------------------------------------------------
# closed loop: (a) drift, (b) singularity, (c) saturation
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def drift_runs(robot):
    """The study's drift case on the paper's reference, from its start: ideal controller and
    plant vs the defaults (limit handling on, plant with hard stops and saturation)."""
    return {(c, h): sim.simulate(robot, controller=c, q0=sim.PAPER_Q0, disturbances=DRIFT,
                                 limits=h == "on", limit_handling=None if h == "on" else IDEAL)
            for c in ("workspace-dynamic", "workspace-pinv") for h in ("off", "on")}


@pytest.mark.parametrize("controller", ["workspace-dynamic", "workspace-pinv"])
def test_a_drift_keeps_every_joint_within_its_limits(drift_runs, controller):
    off, on = drift_runs[(controller, "off")], drift_runs[(controller, "on")]
    assert np.degrees(off.limit_excursion[7]) > 0.5 and off.limit_time[7] > 0.5  # joint 5
    assert np.degrees(on.limit_excursion.max()) < 0.05
    a, b = off.summary(), on.summary()
    for key in ("rms_translation", "max_translation", "rms_angle", "max_angle",
                "final_translation", "final_angle"):
        assert b[key] < 2 * a[key], key


@pytest.fixture(scope="module")
def singular_runs(robot):
    qa, curve = singular_reference(robot)
    out = {}
    for name, handling in (("damped", control.Limits()),
                           ("undamped", control.Limits(damping=0.0)),
                           ("ideal", IDEAL)):
        out[name] = sim.simulate(robot, curve, "workspace-dynamic", q0=qa, dq0=np.zeros(9),
                                 duration=6.0, limit_handling=handling, limits=True)
    return out


def test_b_the_damped_controller_passes_the_wrist_singularity(robot, singular_runs):
    effort = limits.effort_limits(robot)
    d, u, ideal = singular_runs["damped"], singular_runs["undamped"], singular_runs["ideal"]
    mu = np.array(_mu_along(robot, d.q))
    assert mu.min() < 0.25 * control.Limits().mu0  # it does pass the singularity (deep in the band)
    assert np.all(np.abs(d.tau_unclipped) < effort)  # damped: never even saturates
    assert np.abs(d.tau_unclipped).max() < 50
    assert d.pose_error_angle.max() < 1e-3 and d.pose_error_translation[-1] < 1e-5
    # undamped: torques of hundreds of times the limits, clipped by the saturation
    assert np.max(np.abs(u.tau_unclipped) / effort) > 5 and np.all(np.abs(u.tau) <= effort)
    assert np.max(np.abs(ideal.tau) / effort) > 5  # ... and sent to the robot without it
    for r in (d, u, ideal):
        assert np.all(np.isfinite(r.q))


def _mu_along(robot, q):
    """The damping measure mu along a joint trajectory."""
    f = control.workspace_controller(robot, "dynamic", "inertia_diagonal")
    lim = control.Limits().vectors(robot)
    rng = np.random.default_rng(0)
    return [float(f(*_controller_args(robot, qk, np.zeros(9), rng), *lim.values())[5])
            for qk in q[::100]]


def test_c_saturation_bounds_the_commanded_torque(robot):
    """Stiff gains (30 rad/s) from the paper's initial error ask for up to 2.2x the effort limits;
    with saturation on the command is the clipped torque, never beyond the limits, and the
    actuators deliver it (the plant's saturation then changes nothing)."""
    gains = sim.Gains(K1=900 * np.eye(3), K2=900 * np.eye(3), KD=60 * np.eye(6))
    res = sim.simulate(robot, gains=gains, disturbances=DRIFT)
    effort = limits.effort_limits(robot)
    assert np.max(np.abs(res.tau_unclipped) / effort) > 2
    assert np.all(np.abs(res.tau) <= effort) and np.all(np.abs(res.tau_applied) <= effort)
    assert np.array_equal(res.tau, np.clip(res.tau_unclipped, -effort, effort))
    assert np.array_equal(res.tau_applied, res.tau)
    assert res.pose_error_translation[-1] < 1e-3


# ---------------------------------------------------------------------------------------------
# the simulator's limits
# ---------------------------------------------------------------------------------------------

def test_hard_stops_hold_the_ideal_controller(drift_runs, robot):
    """The ideal controller on a plant with hard stops: joint 5 rests on its stop (0.003 deg
    deep) for about 0.2 s instead of passing it by 0.6 deg."""
    res = sim.simulate(robot, controller="workspace-dynamic", q0=sim.PAPER_Q0,
                       disturbances=DRIFT, limits=True, limit_handling=IDEAL)
    assert 0 < np.degrees(res.limit_excursion[7]) < 0.01
    assert 0.1 < res.limit_time[7] < drift_runs[("workspace-dynamic", "off")].limit_time[7]


def test_generated_c_step_with_limits_equals_the_sx_step(robot):
    """States beyond the limits, torques beyond the effort limits: the stops and the
    saturations in generated C equal CasADi's SX virtual machine."""
    steps = [sim.step_function(robot, c, "inertia_diagonal", "zoh") for c in sim.CONTROLLERS]
    lib = codegen.build(steps, "test_limits_steps")
    rng = np.random.default_rng(8)
    n = robot.nq
    lay = sim.reference_layout(n)
    worst = 0.0
    for _ in range(4):
        q = sim.PAPER_Q0 + rng.normal(0, 0.1, n)
        q[7] = np.radians(100.0) + 0.01  # joint 5 beyond its limit
        x = np.concatenate([q, rng.normal(0, 2, n), rng.normal(0, 50, n), np.zeros(n)])
        ref = np.zeros(sim_step._size(lay))
        ref[lay["g_r"][0]] = (robot.fk(q) @ se3.exp(rng.normal(0, 0.3, 6))).ravel(order="F")
        p = sim.pack_parameters(robot, sim.Gains(K1=400 * np.eye(3), K2=400 * np.eye(3),
                                                 KD=40 * np.eye(6)),
                                sim.Disturbances(base_lag=0.05), 1e-3, sim.PAPER_Q0,
                                sim.PAPER_Q0, plant_limits=sim.PlantLimits())
        for f in steps:
            for a, b in zip(f(x, ref, p), lib[f.name()](x, ref, p), strict=True):
                a, b = np.array(a), np.array(b)
                worst = max(worst, np.abs(a - b).max() / (1 + np.abs(a).max()))
    assert worst < 1e-12


@pytest.mark.parametrize("kwargs, match", [
    (dict(robot="puma"), "robot: expected a symse3.robot.Robot"),
    (dict(limits="yes"), "limits: expected True, False"),
    (dict(plant="bullet"), "plant: expected one of"),
    (dict(limit_handling=control.Limits(mu0=0.0)), "mu0"),
    (dict(limit_handling=control.Limits(tau_max=-1.0)), "tau_max"),
    (dict(limit_handling="on"), "limit_handling: expected"),
    (dict(limits=sim.PlantLimits(time_constant=-1.0)), "stop time constant"),
])
def test_bad_limit_input_is_a_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        sim.simulate(duration=0.01, compiled=False, **kwargs)
