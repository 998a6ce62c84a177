"""The pull-backs of the workspace controller to joint space (eqs. 20-21) on the robot.

Independent references: numpy (pinv, solve) for the pseudoinverses, Pinocchio (pin.aba,
pin.crba, pin.rnea, frame Jacobian and acceleration) for the robot's response, Khatib's
operational-space formula ``tau = J^T Lambda (a - Jdot dq) + h`` for the inertia-weighted case,
and an RKMK4 simulation of the rigid body of Prop. 3 on SE(3) (written here) for the closed loop.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from _rkmk import rkmk4

from symse3 import control, se3, sim
from symse3.robot import mobile_manipulator

# the gains of tests/test_control.py
K1 = np.diag([3.0, 4.0, 6.0])
K2 = np.diag([1.0, 4.0, 5.0])
KD = np.diag([4.0, 5.0, 6.0, 4.0, 5.0, 6.0])
# the ideal controllers of the paper: no saturation, no joint-limit term, undamped pseudoinverse
# (the random states below are anywhere in the joint space, some near a limit or a singularity)
IDEAL = control.Limits.off()


@pytest.fixture(scope="module")
def robot():
    return mobile_manipulator()


@pytest.fixture(scope="module")
def states(robot):
    """Random states away from singularities, with references near the end effector."""
    rng = np.random.default_rng(7)
    qs = robot.random_configurations(40, rng, margin=0.1)
    out = []
    for q in qs:
        J = robot.jacobian(q)
        if np.linalg.svd(J, compute_uv=False)[-1] < 0.05:
            continue
        dq = rng.normal(0, 0.5, robot.nq)
        g = robot.fk(q)
        gr = g @ se3.exp(rng.normal(0, 0.3, 6))
        out.append(dict(q=q, dq=dq, g=g, X=J @ dq, gr=gr, Xr=rng.normal(0, 0.5, 6),
                        dXr=rng.normal(0, 0.5, 6), null=rng.normal(0, 1, robot.nq)))
    assert len(out) >= 20
    return out


def _pin(robot, q, dq):
    """(J, Jdot dq, M, h, g) from Pinocchio, in our (omega, v) order."""
    model, data, fid = robot.pin_model, robot.pin_model.createData(), robot.pin_frame_id
    pq, z = robot.pin_configuration(q), np.zeros(robot.nq)
    J = se3.from_pin(pin.computeFrameJacobian(model, data, pq, fid, pin.LOCAL))
    pin.forwardKinematics(model, data, pq, dq, z)
    Jd = se3.from_pin(pin.getFrameAcceleration(model, data, fid, pin.LOCAL).vector)
    M = pin.crba(model, data, pq)
    M = np.triu(M) + np.triu(M, 1).T
    return J, Jd, M, pin.rnea(model, data, pq, dq, z).copy(), pin.rnea(model, data, pq, z, z)


def _pin_ee_acceleration(robot, q, dq, tau):
    """d/dt of the end effector's body twist when tau is applied: pin.aba, then the LOCAL
    spatial acceleration of the tip frame."""
    model, data, fid = robot.pin_model, robot.pin_model.createData(), robot.pin_frame_id
    pq = robot.pin_configuration(q)
    ddq = pin.aba(model, data, pq, dq, tau)
    pin.forwardKinematics(model, data, pq, dq, ddq)
    return se3.from_pin(pin.getFrameAcceleration(model, data, fid, pin.LOCAL).vector), ddq


# ---------------------------------------------------------------------------------------------
# the linear algebra
# ---------------------------------------------------------------------------------------------

def test_weighted_pseudoinverse_against_numpy_and_its_minimum_norm_property(robot, states):
    rng = np.random.default_rng(1)
    for s in states[:10]:
        J = robot.jacobian(s["q"])
        assert np.abs(control.weighted_pseudoinverse(J) - np.linalg.pinv(J)).max() < 1e-12
        w = rng.uniform(0.1, 10, robot.nq)
        A = rng.normal(size=(robot.nq, robot.nq))
        for W, Winv in ((w, np.diag(1 / w)), (A @ A.T + np.eye(9), np.linalg.inv(A @ A.T
                                                                                 + np.eye(9)))):
            Jp = control.weighted_pseudoinverse(J, W)
            ref = Winv @ J.T @ np.linalg.inv(J @ Winv @ J.T)
            assert np.abs(Jp - ref).max() < 1e-9 * np.abs(ref).max()
            assert np.abs(J @ Jp - np.eye(6)).max() < 1e-11
            # J^# X minimises dq^T W dq over the solutions of J dq = X
            Wm = np.diag(W) if W.ndim == 1 else W
            X = rng.normal(size=6)
            best = Jp @ X
            for z in rng.normal(size=(5, robot.nq)):
                other = best + z - np.linalg.pinv(J) @ (J @ z)
                assert np.abs(J @ other - X).max() < 1e-10
                assert other @ Wm @ other >= best @ Wm @ best - 1e-12


def test_null_space_projector_is_the_w_orthogonal_projector(robot, states):
    w = np.linspace(1.0, 5.0, robot.nq)
    for s in states[:10]:
        J = robot.jacobian(s["q"])
        N = control.null_space_projector(J, w)
        assert np.abs(J @ N).max() < 1e-11
        assert np.abs(N @ N - N).max() < 1e-11
        assert np.abs(np.diag(w) @ N - (np.diag(w) @ N).T).max() < 1e-11  # W N symmetric
        assert abs(np.trace(N) - (robot.nq - 6)) < 1e-10                   # rank n - 6


def test_symbolic_sx_mx_and_numeric_paths_agree(robot, states):
    s = states[0]
    J, M = robot.jacobian(s["q"]), robot.mass_matrix(s["q"])
    h, Jd = robot.bias(s["q"], s["dq"]), robot.jacobian_dot_times_qdot(s["q"], s["dq"])
    f, null = np.arange(6.0) - 2, s["null"]
    num = control.pullback_dynamic(J, Jd, s["X"], f, M, h, null, M)
    for sym in (ca.SX, ca.MX):
        a = [sym.sym(n, *np.atleast_2d(v).T.shape if np.ndim(v) == 1 else v.shape)
             for n, v in (("J", J), ("Jd", Jd), ("X", s["X"]), ("f", f), ("M", M), ("h", h),
                          ("z", null))]
        expr = control.pullback_dynamic(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[4])
        F = ca.Function("F", a, [expr])
        assert np.abs(np.array(F(J, Jd, s["X"], f, M, h, null)).ravel() - num).max() < 1e-10
    assert np.abs(control.pullback_pseudoinverse(J, f, null=null)
                  - (np.linalg.pinv(J) @ f + (np.eye(9) - np.linalg.pinv(J) @ J) @ null)
                  ).max() < 1e-12


# ---------------------------------------------------------------------------------------------
# what each pull-back does on the robot (Pinocchio's dynamics)
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("weighting", control.WEIGHTINGS)
def test_dynamic_pullback_realises_the_rigid_body_acceleration(robot, states, weighting):
    """Perfect model: the end effector accelerates as Xdot = coad(X) X + f (Prop. 3's plant),
    measured with pin.aba and Pinocchio's frame acceleration; the null-space term changes the
    joint accelerations but not Xdot (J (I - J^# J) = 0)."""
    worst, null_effect = 0.0, 0.0
    for s in states:
        tau = control.workspace_torque(robot, s["q"], s["dq"], s["gr"], s["Xr"], s["dXr"], K1,
                                       K2, KD, k_null=2.0, d_null=3.0,
                                       q_nominal=s["q"] + s["null"], weighting=weighting,
                                       limits=IDEAL)
        tau0 = control.workspace_torque(robot, s["q"], s["dq"], s["gr"], s["Xr"], s["dXr"], K1,
                                        K2, KD, weighting=weighting, limits=IDEAL)
        f = control.workspace_wrench(s["g"], s["X"], s["gr"], s["Xr"], s["dXr"], K1, K2, KD)
        target = se3.coad(s["X"]) @ s["X"] + f
        for t in (tau, tau0):
            acc, _ = _pin_ee_acceleration(robot, s["q"], s["dq"], t)
            worst = max(worst, np.abs(acc - target).max() / (1 + np.abs(target).max()))
        _, ddq = _pin_ee_acceleration(robot, s["q"], s["dq"], tau)
        _, ddq0 = _pin_ee_acceleration(robot, s["q"], s["dq"], tau0)
        null_effect = max(null_effect, np.abs(ddq - ddq0).max())
    assert worst < 1e-9
    assert null_effect > 0.1  # the null-space term is not trivially zero


def test_inertia_weighted_dynamic_pullback_is_the_operational_space_law(robot, states):
    """W = M(q): tau - h = J^T Lambda (coad(X) X + f - Jdot dq), Lambda = (J M^-1 J^T)^-1
    (Khatib), built from Pinocchio's J, Jdot dq, M, h."""
    for s in states[:10]:
        J, Jd, M, h, _ = _pin(robot, s["q"], s["dq"])
        f = control.workspace_wrench(s["g"], s["X"], s["gr"], s["Xr"], s["dXr"], K1, K2, KD)
        a = se3.coad(s["X"]) @ s["X"] + f - Jd
        Lam = np.linalg.inv(J @ np.linalg.solve(M, J.T))
        ref = J.T @ Lam @ a + h
        tau = control.pullback_dynamic(J, Jd, s["X"], f, M, h, W=M)
        assert np.abs(tau - ref).max() < 1e-9 * (1 + np.abs(ref).max())
        ours = control.workspace_torque(robot, s["q"], s["dq"], s["gr"], s["Xr"], s["dXr"], K1,
                                        K2, KD, weighting="inertia", limits=IDEAL)
        assert np.abs(ours - ref).max() < 1e-9 * (1 + np.abs(ref).max())


def test_pinv_pullback_misses_the_velocity_product_terms(robot, states):
    """Eqs. (20)-(21) realised with the model: Xdot = f + Jdot dq exactly, which differs from the
    plant of Prop. 3 by Jdot dq - coad(X) X (zero only at rest)."""
    gap = []
    for s in states:
        J, Jd, M, h, _ = _pin(robot, s["q"], s["dq"])
        f = control.workspace_wrench(s["g"], s["X"], s["gr"], s["Xr"], s["dXr"], K1, K2, KD)
        tau = control.pullback_pseudoinverse(J, f, M, h, null=s["null"], W=np.diag(M))
        ours = control.workspace_torque(robot, s["q"], s["dq"], s["gr"], s["Xr"], s["dXr"], K1,
                                        K2, KD, k_null=1.0, d_null=0.0,
                                        q_nominal=s["q"] + s["null"], pullback="pinv",
                                        limits=IDEAL)
        assert np.abs(tau - ours).max() < 1e-9 * (1 + np.abs(tau).max())
        acc, _ = _pin_ee_acceleration(robot, s["q"], s["dq"], tau)
        assert np.abs(acc - (f + Jd)).max() < 1e-9 * (1 + np.abs(f).max())
        gap.append(np.abs(Jd - se3.coad(s["X"]) @ s["X"]).max())
    assert min(gap) > 1e-3
    q, rest = states[0]["q"], np.zeros(9)
    J, _, M, h, _ = _pin(robot, q, rest)
    acc, _ = _pin_ee_acceleration(robot, q, rest, control.pullback_pseudoinverse(J, np.ones(6),
                                                                                  M, h))
    assert np.abs(acc - np.ones(6)).max() < 1e-9  # at rest: exactly f


def test_eq20_as_printed_does_not_realise_f_on_the_robot(robot, states):
    """tau = J^# f (unit joint-space metric, no bias) plus gravity compensation, applied to the
    real inertia: the end-effector acceleration J M^-1 J^# f is not f (off by the inertia)."""
    ratios = []
    for s in states:
        J, _, _, _, grav = _pin(robot, s["q"], np.zeros(9))
        f = np.array([0.1, -0.2, 0.3, 0.5, -0.4, 0.2])
        tau = control.pullback_pseudoinverse(J, f) + grav
        acc, _ = _pin_ee_acceleration(robot, s["q"], np.zeros(9), tau)
        ratios.append(np.linalg.norm(acc - f) / np.linalg.norm(f))
    assert min(ratios) > 0.3  # never close to f: the printed formula needs the metric


def test_joint_controller_is_rnea_at_the_reference_plus_pd(robot, states):
    rng = np.random.default_rng(5)
    model, data = robot.pin_model, robot.pin_model.createData()
    Kp, Kd = rng.uniform(0, 100, 9), rng.uniform(0, 20, 9)
    for s in states[:10]:
        qr, dqr, ddqr = s["q"] + 0.01 * s["null"], rng.normal(size=9), rng.normal(size=9)
        pq = robot.pin_configuration(s["q"])
        M = pin.crba(model, data, pq)
        M = np.triu(M) + np.triu(M, 1).T
        ref = (M @ ddqr + pin.rnea(model, data, pq, dqr, np.zeros(9)) + Kp * (qr - s["q"])
               + Kd * (dqr - s["dq"]))
        tau = control.joint_torque(robot, s["q"], s["dq"], qr, dqr, ddqr, Kp, Kd, np.inf)
        assert np.abs(tau - ref).max() < 1e-9 * (1 + np.abs(ref).max())
    s = states[0]  # on the reference, eq. (22) is inverse dynamics
    tau = control.joint_torque(robot, s["q"], s["dq"], s["q"], s["dq"], s["null"], Kp, Kd,
                               np.inf)
    assert np.abs(tau - pin.rnea(model, data, robot.pin_configuration(s["q"]), s["dq"],
                                 s["null"])).max() < 1e-9


# ---------------------------------------------------------------------------------------------
# the closed loop against the rigid body of Prop. 3
# ---------------------------------------------------------------------------------------------

def _rigid_body_run(curve, g0, X0, dt, n):
    """RKMK4 of gdot = g X, Xdot = coad(X) X + f_FF + f_PD on SE(3) (the plant of
    tests/test_control.py), reference from the curve's exact pose, twist and acceleration."""
    x, t = ca.SX.sym("x", 22), ca.SX.sym("t")
    g, X = ca.reshape(x[:16], 4, 4), x[16:]

    def F(theta, V, tt):
        gr, Xr, dXr = curve.function(tt)
        f = control.workspace_wrench(g @ se3.exp(theta), V, gr, Xr, dXr, K1, K2, KD)
        return se3.right_jacobian_inv(theta) @ V, se3.coad(V) @ V + f

    theta, Xn = rkmk4(F, X, t, dt)
    step = ca.Function("rb_step", [x, t], [ca.vertcat(ca.vec(g @ se3.exp(theta)), Xn)])
    x0 = np.concatenate([g0.ravel(order="F"), X0])
    xs = np.array(step.mapaccum("rb", n)(x0, dt * np.arange(n).reshape(1, -1)))
    xs = np.hstack([x0[:, None], xs])
    return xs[:16].T.reshape(-1, 4, 4).transpose(0, 2, 1)


def test_dynamic_pullback_closed_loop_is_the_rigid_body_closed_loop(robot):
    """From an initial error of 17 deg and 5.7 cm, the robot's end effector under the dynamic
    pull-back (controller at every RK4 stage) and the rigid body of Prop. 3 under f_FF + f_PD
    follow the same trajectory: 9e-12 at dt = 4 ms, 6e-13 at 2 ms (order 4, the integrators'
    error; measured)."""
    curve = sim.paper_reference(robot)
    q0 = sim.PAPER_Q0 + sim.PAPER_INITIAL_ERROR
    diffs = []
    for dt in (4e-3, 2e-3):
        res = sim.simulate(robot, curve, "workspace-dynamic", q0, duration=3.0, dt=dt,
                           hold="continuous", gains=sim.Gains(K1=K1, K2=K2, KD=KD),
                           q_reference0=sim.PAPER_Q0, compiled=False)
        G = _rigid_body_run(curve, robot.fk(res.q[0]), robot.jacobian(res.q[0]) @ res.dq[0], dt,
                            len(res.times) - 1)
        d = max(np.abs(se3.log(se3.project(se3.inv(G[k]) @ res.ee[k]))).max()
                for k in range(0, len(G), 5))
        diffs.append(d)
        assert res.pose_error_angle[-1] < 0.2 * res.pose_error_angle[0]  # and it converges
    assert diffs[0] < 1e-9 and diffs[1] < diffs[0] / 8


def test_null_space_gains_do_not_change_the_end_effector_motion(robot):
    """Closed loop (continuous hold): posture and self-motion damping move the joints (by cm)
    but the end-effector trajectory is unchanged to integration accuracy."""
    curve = sim.paper_reference(robot)
    q0 = sim.PAPER_Q0 + sim.PAPER_INITIAL_ERROR
    runs = [sim.simulate(robot, curve, "workspace-dynamic", q0, duration=2.0, dt=4e-3,
                         hold="continuous", gains=sim.Gains(k_null=k, d_null=d),
                         q_reference0=sim.PAPER_Q0 + 0.2, compiled=False)
            for k, d in ((0.0, 0.0), (3.0, 4.0))]
    joints = np.abs(runs[0].q - runs[1].q).max()
    ee = max(np.abs(se3.log(se3.project(se3.inv(a) @ b))).max()
             for a, b in zip(runs[0].ee[::10], runs[1].ee[::10], strict=True))
    assert joints > 0.01 and ee < 1e-9


# ---------------------------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------------------------

def test_bad_input_is_a_value_error(robot):
    J = robot.jacobian(sim.PAPER_Q0)
    with pytest.raises(ValueError, match="J: expected a 6 x n"):
        control.weighted_pseudoinverse(np.ones((5, 9)))
    with pytest.raises(ValueError, match="positive weights"):
        control.weighted_pseudoinverse(J, -np.ones(9))
    with pytest.raises(ValueError, match="positive definite"):
        control.weighted_pseudoinverse(J, -np.eye(9))
    with pytest.raises(ValueError, match="W: expected shape"):
        control.weighted_pseudoinverse(J, np.ones(4))
    with pytest.raises(ValueError, match="f: expected finite"):
        control.pullback_pseudoinverse(J, [np.nan] * 6)
    with pytest.raises(ValueError, match="M, h: give both"):
        control.pullback_pseudoinverse(J, np.ones(6), M=np.eye(9))
    with pytest.raises(ValueError, match="h: expected shape"):
        control.pullback_dynamic(J, np.zeros(6), np.zeros(6), np.ones(6), np.eye(9), np.ones(3))
    with pytest.raises(ValueError, match="not finite"):
        control.weighted_pseudoinverse(np.zeros((6, 9)))
    with pytest.raises(ValueError, match="KD"):
        control.workspace_torque(robot, sim.PAPER_Q0, np.zeros(9), np.eye(4), np.zeros(6),
                                 np.zeros(6), K1, K2, -KD)
    with pytest.raises(ValueError, match="pullback"):
        control.workspace_torque(robot, sim.PAPER_Q0, np.zeros(9), np.eye(4), np.zeros(6),
                                 np.zeros(6), K1, K2, KD, pullback="transpose")
    with pytest.raises(ValueError, match="Kp, Kd"):
        control.joint_torque(robot, *[np.zeros(9)] * 5, -1.0, 1.0)
    with pytest.raises(ValueError, match="stiffness"):
        control.null_space_term(np.ones(3), np.ones(3), np.zeros(3), [1.0, 2.0], 1.0)
