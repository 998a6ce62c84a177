"""The robot model and its symbolic kinematics and dynamics against Pinocchio's numeric algorithms,
Corke's DH forward kinematics, finite differences and energy conservation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from symse3 import codegen, se3
from symse3.robot import URDF_PATH, Robot, build_urdf, mobile_manipulator, parameters

N_STATES = 200


@pytest.fixture(scope="module")
def robot():
    return mobile_manipulator()


@pytest.fixture(scope="module")
def states(robot):
    """200 random states: q within the joint limits, dq, ddq, tau of moderate size."""
    rng = np.random.default_rng(20030520)
    n = robot.nq
    q = robot.random_configurations(N_STATES, rng)
    return {"q": q, "dq": rng.normal(0, 1.0, (N_STATES, n)),
            "ddq": rng.normal(0, 1.0, (N_STATES, n)), "tau": rng.normal(0, 20.0, (N_STATES, n))}


def batch(robot, name, *arrays):
    """Our side, vectorised: the Function mapped over the samples (columns)."""
    f = robot.function(name).map(arrays[0].shape[0])
    return np.asarray(f(*[a.T for a in arrays]))


def split(out, rows, cols, n):
    """The mapped output (rows x cols*n) as n matrices (rows x cols)."""
    return np.asarray(out).reshape(rows, cols, n, order="F").transpose(2, 0, 1)


def rel_err(a, b):
    """Per-sample relative error |a - b| / max(|b|, 1)."""
    a, b = np.asarray(a), np.asarray(b)
    axes = tuple(range(1, a.ndim))
    return np.max(np.abs(a - b), axis=axes) / np.maximum(np.max(np.abs(b), axis=axes), 1.0)


def pin_sym(M):
    """Pinocchio's crba fills the upper triangle."""
    return np.triu(M) + np.triu(M, 1).T


# --- the model --------------------------------------------------------------------------------


def test_shipped_urdf_is_generated_from_the_parameter_table():
    assert URDF_PATH.read_text() == build_urdf.urdf_text()


def test_joint_order_limits_and_armature(robot):
    assert robot.joint_names == ("base_x", "base_y", "base_yaw", "puma_joint1", "puma_joint2",
                                 "puma_joint3", "puma_joint4", "puma_joint5", "puma_joint6")
    deg = np.array([(-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266)])
    np.testing.assert_allclose(robot.lower[3:], np.radians(deg[:, 0]), rtol=1e-15)
    np.testing.assert_allclose(robot.upper[3:], np.radians(deg[:, 1]), rtol=1e-15)
    np.testing.assert_allclose(robot.lower[:3], [-10, -10, -2 * np.pi])
    np.testing.assert_allclose(robot.armature[3:], [0.784, 2.325, 0.577, 0.191, 0.171, 0.194],
                               atol=6e-4)
    np.testing.assert_array_equal(robot.armature[:3], 0.0)
    np.testing.assert_array_equal(robot.pin_model.armature, robot.armature)
    assert np.all(robot.velocity_limit > 0) and np.all(robot.effort_limit > 0)


def test_link_inertias_are_corkes_in_dh_frames(robot):
    """Each link's mass, COM and inertia, read back from the URDF through Pinocchio and expressed
    in DH frame j, are the table's (the generator maps them through C_j correctly)."""
    model = robot.pin_model
    for j, link in enumerate(parameters.PUMA560, start=1):
        joint = model.getJointId(f"puma_joint{j}")
        dh_frame = model.frames[model.getFrameId(f"puma_dh{j}")]
        assert dh_frame.parentJoint == joint
        Y = dh_frame.placement.actInv(model.inertias[joint])
        assert Y.mass == pytest.approx(link.mass, abs=1e-15)
        if link.mass > 0:  # a massless link (link 1) has no centre of mass
            np.testing.assert_allclose(Y.lever, link.com, atol=1e-15)
        np.testing.assert_allclose(Y.inertia, np.diag(link.inertia), atol=1e-15)
    base = model.inertias[model.getJointId("base_yaw")]
    assert base.mass == 150.0
    np.testing.assert_allclose(np.diag(base.inertia), [7.875, 7.875, 6.75])


def _dh(theta, d, a, alpha):
    ct, st, ca_, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca_, st * sa, a * ct], [st, ct * ca_, -ct * sa, a * st],
                     [0, sa, ca_, d], [0, 0, 0, 1.0]])


# Corke's standard-DH Puma 560 (shared/reference/mobile-manipulator-parameters.md), retyped.
_CORKE_DH = [(0.6718, 0, np.pi / 2), (0, 0.4318, 0), (0.15005, 0.0203, -np.pi / 2),
             (0.4318, 0, np.pi / 2), (0, 0, -np.pi / 2), (0, 0, 0)]


def _base(x, y, yaw):
    g = np.eye(4)
    g[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
    g[:3, 3] = [x, y, 0.6]  # the arm's DH frame 0 on the deck, coaxial with the base yaw
    return g


@pytest.mark.parametrize("k", [1, 3, 6])
def test_arm_matches_corke_dh_forward_kinematics(robot, states, k):
    """Base pose, then the mount Tz(0.6), then Corke's DH product up to frame k; the tool frame
    'ee' is DH frame 6 (identity tool transform)."""
    if k == 6:
        poses = split(batch(robot, "fk", states["q"]), 4, 4, N_STATES)
    else:
        f = robot.frame_function(f"puma_dh{k}").map(N_STATES)
        poses = split(np.asarray(f(states["q"].T)), 4, 4, N_STATES)
    for q, g in zip(states["q"], poses, strict=True):
        ref = _base(*q[:3])
        for theta, (d, a, alpha) in zip(q[3:3 + k], _CORKE_DH, strict=False):
            ref = ref @ _dh(theta, d, a, alpha)
        np.testing.assert_allclose(g, ref, atol=1e-12)


def test_frame_poses_and_tip_frames_agree(robot, states):
    q = states["q"][0]
    armature = dict(zip(parameters.JOINT_NAMES, parameters.ARMATURE, strict=True))
    other = Robot.from_urdf(URDF_PATH, "puma_dh3", armature=armature)
    # the joints past the tip are off its path: locked at 0
    assert other.joint_names == robot.joint_names[:6]
    assert other.locked == {"puma_joint4": 0.0, "puma_joint5": 0.0, "puma_joint6": 0.0}
    np.testing.assert_array_equal(other.armature, robot.armature[:6])
    np.testing.assert_allclose(other.fk(q[:6]), robot.frame_pose(q, "puma_dh3"), atol=1e-15)
    np.testing.assert_allclose(robot.frame_pose(q, "ee"), robot.fk(q), atol=1e-15)
    qs = ca.SX.sym("q", 9)
    assert isinstance(robot.frame_pose(qs, "puma_link2"), ca.SX)
    with pytest.raises(ValueError, match="frame 'elbow' is not in the model"):
        robot.frame_pose(q, "elbow")


def test_static_gravity_torques_within_the_assumed_effort_limits(robot, states):
    g = split(batch(robot, "gravity", states["q"]), 9, 1, N_STATES)[:, :, 0]
    assert np.all(np.abs(g) < 0.8 * robot.effort_limit)
    assert 40 < np.max(np.abs(g[:, 4])) < 50  # joint 2 carries the arm (~46 N m at most)


# --- against Pinocchio on the same URDF -------------------------------------------------------


def _pin_reference(r, states):
    """Pinocchio's numeric results for every state (a loop: the reference side)."""
    model, data, fid = r.pin_model, r.pin_model.createData(), r.pin_frame_id
    zero = np.zeros(model.nv)
    out = {k: [] for k in ("fk", "J", "M", "h", "g", "tau", "ddq", "acc", "cls", "V")}
    for q, dq, ddq, tau in zip(states["q"], states["dq"], states["ddq"], states["tau"],
                               strict=True):
        pq = r.pin_configuration(q)
        pin.framesForwardKinematics(model, data, pq)
        out["fk"].append(data.oMf[fid].homogeneous.copy())
        J = pin.computeFrameJacobian(model, data, pq, fid, pin.LOCAL)
        out["J"].append(se3.from_pin(J).reshape(6, -1))
        out["M"].append(pin_sym(pin.crba(model, data, pq)))
        out["h"].append(pin.rnea(model, data, pq, dq, zero).copy())
        out["g"].append(pin.rnea(model, data, pq, zero, zero).copy())
        out["tau"].append(pin.rnea(model, data, pq, dq, ddq).copy())
        out["ddq"].append(pin.aba(model, data, pq, dq, tau).copy())
        pin.forwardKinematics(model, data, pq, dq, zero)
        out["acc"].append(se3.from_pin(pin.getFrameAcceleration(model, data, fid, pin.LOCAL)
                                       .vector))
        out["cls"].append(se3.from_pin(pin.getFrameClassicalAcceleration(model, data, fid,
                                                                         pin.LOCAL).vector))
        out["V"].append(se3.from_pin(pin.getFrameVelocity(model, data, fid, pin.LOCAL).vector))
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def pin_ref(robot, states):
    return _pin_reference(robot, states)


def _check_against_pin(r, states, ref):
    n, N = r.nq, states["q"].shape[0]
    q, dq, ddq, tau = states["q"], states["dq"], states["ddq"], states["tau"]
    fk = split(batch(r, "fk", q), 4, 4, N)
    J = split(batch(r, "jacobian", q), 6, n, N)
    assert np.max(np.abs(fk - ref["fk"])) < 1e-12
    assert np.max(np.abs(J - ref["J"])) < 1e-12
    vec = lambda name, *a: split(batch(r, name, *a), n, 1, N)[:, :, 0]  # noqa: E731
    assert np.max(rel_err(split(batch(r, "mass_matrix", q), n, n, N), ref["M"])) < 1e-10
    assert np.max(rel_err(vec("bias", q, dq), ref["h"])) < 1e-10
    assert np.max(rel_err(vec("gravity", q), ref["g"])) < 1e-10
    assert np.max(rel_err(vec("inverse_dynamics", q, dq, ddq), ref["tau"])) < 1e-10
    assert np.max(rel_err(vec("forward_dynamics", q, dq, tau), ref["ddq"])) < 1e-10
    # Jdot qdot is the LOCAL spatial acceleration at ddq = 0, not the classical one
    jd = split(batch(r, "jacobian_dot_times_qdot", q, dq), 6, 1, N)[:, :, 0]
    assert np.max(rel_err(jd, ref["acc"])) < 1e-10
    w, v = ref["V"][:, :3], ref["V"][:, 3:]
    classical = ref["acc"] + np.hstack([np.zeros_like(w), np.cross(w, v)])
    assert np.max(np.abs(classical - ref["cls"])) < 1e-10


def test_kinematics_and_dynamics_match_pinocchio(robot, states, pin_ref):
    """fk, J to 1e-12; M, bias, g, RNEA, ABA, Jdot qdot to relative 1e-10 (200 states)."""
    _check_against_pin(robot, states, pin_ref)


def test_mass_matrix_symmetric_positive_definite_with_armature(robot, states, pin_ref):
    M = split(batch(robot, "mass_matrix", states["q"]), 9, 9, N_STATES)
    assert np.array_equal(M, M.transpose(0, 2, 1))
    assert np.min(np.linalg.eigvalsh(M)) > 0
    # the armature sits on the diagonal: removing it gives pin's crba without armature
    model = pin.buildModelFromUrdf(str(URDF_PATH))
    data = model.createData()
    bare = pin_sym(pin.crba(model, data, states["q"][0]))
    np.testing.assert_allclose(M[0] - np.diag(robot.armature), bare, atol=1e-12)


def test_forward_dynamics_inverts_inverse_dynamics(robot, states):
    q, dq, ddq = states["q"], states["dq"], states["ddq"]
    tau = split(batch(robot, "inverse_dynamics", q, dq, ddq), 9, 1, N_STATES)[:, :, 0]
    back = split(batch(robot, "forward_dynamics", q, dq, tau), 9, 1, N_STATES)[:, :, 0]
    assert np.max(rel_err(back, ddq)) < 1e-10


def test_jacobian_dot_times_qdot_is_the_derivative_of_the_jacobian(robot, states):
    """Central differences of J along q(t) = q + t dq, times dq."""
    h = 1e-5
    q, dq = states["q"][:50], states["dq"][:50]
    Jp = split(batch(robot, "jacobian", q + h * dq), 6, 9, 50)
    Jm = split(batch(robot, "jacobian", q - h * dq), 6, 9, 50)
    fd = np.einsum("kij,kj->ki", (Jp - Jm) / (2 * h), dq)
    ours = split(batch(robot, "jacobian_dot_times_qdot", q, dq), 6, 1, 50)[:, :, 0]
    assert np.max(rel_err(ours, fd)) < 1e-7


def test_energies_are_consistent(robot, states):
    """T = dq^T M dq / 2 (link velocities vs CRBA) and g(q) = dU/dq (CasADi AD of U vs RNEA)."""
    q, dq = states["q"][:50], states["dq"][:50]
    T = batch(robot, "kinetic_energy", q, dq).ravel()
    M = split(batch(robot, "mass_matrix", q), 9, 9, 50)
    np.testing.assert_allclose(T, 0.5 * np.einsum("ki,kij,kj->k", dq, M, dq), rtol=1e-12)
    qs = ca.SX.sym("q", 9)
    dU = ca.Function("dU", [qs], [ca.gradient(robot.potential_energy(qs), qs)]).map(50)
    g = split(batch(robot, "gravity", q), 9, 1, 50)[:, :, 0]
    np.testing.assert_allclose(np.asarray(dU(q.T)).T, g, rtol=1e-12, atol=1e-10)


def _rk4_simulation(r, dt, steps):
    """One casadi Function: RK4 steps of the unforced forward dynamics, mapaccum over time."""
    x = ca.SX.sym("x", 2 * r.nq)
    fd = r.function("forward_dynamics")
    zero = ca.DM.zeros(r.nq)

    def f(s):
        return ca.vertcat(s[r.nq:], fd(s[:r.nq], s[r.nq:], zero))

    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    step = ca.Function("rk4", [x], [x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return step.mapaccum("simulate", steps)


@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (0.0, 0.0, -9.81)])
def test_total_energy_is_conserved_without_torque(gravity):
    """RK4, dt = 1 ms, 1 s from a random state with joint speeds ~1 rad/s: T + U drifts < 1e-8
    relative to the kinetic energy (forward dynamics and energies are independent formulas)."""
    r = mobile_manipulator(gravity)
    rng = np.random.default_rng(7)
    x0 = np.concatenate([r.random_configurations(1, rng, margin=0.2)[0], rng.normal(0, 1, 9)])
    steps = 1000
    xs = np.asarray(_rk4_simulation(r, 1e-3, steps)(x0))
    qs, dqs = np.hstack([x0[:9, None], xs[:9]]), np.hstack([x0[9:, None], xs[9:]])
    T = np.asarray(r.function("kinetic_energy").map(steps + 1)(qs, dqs)).ravel()
    U = np.asarray(r.function("potential_energy").map(steps + 1)(qs)).ravel()
    E = T + U
    assert np.max(np.abs(E - E[0])) < 1e-8 * T[0]
    assert np.max(np.abs(dqs - dqs[:, :1])) > 0.1  # the motion is not trivial


# --- other URDFs ------------------------------------------------------------------------------

_TEST_ARM = """<?xml version="1.0"?>
<robot name="test arm">
  <link name="root"/>
  <joint name="shoulder" type="continuous">
    <parent link="root"/><child link="upper"/>
    <origin xyz="0.1 0 0.2" rpy="0 0 0.3"/><axis xyz="0 0 1"/>
  </joint>
  <link name="upper">
    <inertial><origin xyz="0.25 0.01 0" rpy="0.1 0.2 0.3"/><mass value="2.0"/>
      <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.05" iyz="0.002" izz="0.05"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-2" upper="2" effort="10" velocity="3"/>
  </joint>
  <link name="fore">
    <inertial><origin xyz="0.2 0 0.02" rpy="0 0 0"/><mass value="1.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="fore"/><child link="rod"/>
    <origin xyz="0.4 0 0" rpy="0.5 0 0"/><axis xyz="1 0 -1"/>
    <limit lower="-0.1" upper="0.3" effort="50" velocity="1"/>
  </joint>
  <link name="rod">
    <inertial><origin xyz="0.05 0 0" rpy="0 0 0"/><mass value="0.3"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="rod"/><child link="tool"/><origin xyz="0.1 0.02 0" rpy="0 1.0 0"/>
  </joint>
  <link name="tool">
    <inertial><origin xyz="0 0 0.01" rpy="0 0 0"/><mass value="0.2"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  </link>
</robot>
"""


def test_a_second_urdf_matches_pinocchio(tmp_path):
    """A 3-joint arm with a continuous joint, an unaligned revolute axis, a slanted prismatic
    joint, a fixed tool with mass, tilted gravity and armature: everything matches Pinocchio."""
    path = tmp_path / "arm.urdf"
    path.write_text(_TEST_ARM)
    r = Robot.from_urdf(path, "tool", armature=[0.01, 0.02, 0.0], gravity=(1.0, -2.0, -9.0))
    assert r.nq == 3 and r.name == "test_arm" and r.pin_model.nq == 4  # continuous: cos, sin
    assert np.isinf(r.upper[0]) and r.upper[1] == 2.0
    rng = np.random.default_rng(3)
    n = 60
    st = {"q": r.random_configurations(n, rng), "dq": rng.normal(0, 1, (n, 3)),
          "ddq": rng.normal(0, 1, (n, 3)), "tau": rng.normal(0, 2, (n, 3))}
    _check_against_pin(r, st, _pin_reference(r, st))


def test_tip_frame_on_an_inner_body(tmp_path):
    """A tip on the first body: the joints past it are off its path, locked at 0; the model is
    the first joint with the rest of the arm rigidly attached, as Pinocchio's reduced model."""
    path = tmp_path / "arm.urdf"
    path.write_text(_TEST_ARM)
    r = Robot.from_urdf(path, "upper")
    assert r.joint_names == ("shoulder",) and r.locked == {"elbow": 0.0, "slide": 0.0}
    assert r.jacobian([0.3]).shape == (6, 1)
    full = pin.buildModelFromUrdf(str(path))
    reduced = pin.buildReducedModel(full, [2, 3], pin.neutral(full))
    np.testing.assert_allclose(r.pin_model.inertias[1].matrix(), reduced.inertias[1].matrix(),
                               rtol=1e-15)
    rng = np.random.default_rng(4)
    st = {"q": r.random_configurations(20, rng), "dq": rng.normal(0, 1, (20, 1)),
          "ddq": rng.normal(0, 1, (20, 1)), "tau": rng.normal(0, 2, (20, 1))}
    _check_against_pin(r, st, _pin_reference(r, st))


def test_a_branching_urdf_is_its_chain_to_the_tip(tmp_path):
    """A second arm from the root is off the tool's path: locked, the model is the first arm
    (tests/test_robot_tree.py checks trees against Pinocchio's reduced model)."""
    branched = _TEST_ARM.replace("</robot>", """
  <joint name="second_arm" type="revolute">
    <parent link="root"/><child link="other"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="other">
    <inertial><mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
</robot>""")
    path = tmp_path / "branched.urdf"
    path.write_text(branched)
    r = Robot.from_urdf(path, "tool", locked={"second_arm": 0.5})
    assert r.joint_names == ("shoulder", "elbow", "slide") and r.locked == {"second_arm": 0.5}
    (tmp_path / "serial.urdf").write_text(_TEST_ARM)
    serial = Robot.from_urdf(tmp_path / "serial.urdf", "tool")
    q = r.random_configurations(3, 1)
    for name in ("fk", "mass_matrix"):  # the second arm hangs from the fixed root
        np.testing.assert_allclose(r.function(name).map(3)(q.T), serial.function(name).map(3)(q.T),
                                   rtol=1e-15, atol=1e-15)


def test_unknown_frame_missing_file_and_bad_armature(tmp_path):
    with pytest.raises(ValueError, match="frame 'hand' is not in the model"):
        Robot.from_urdf(URDF_PATH, "hand")
    with pytest.raises(ValueError, match="not found"):
        Robot.from_urdf(tmp_path / "none.urdf", "ee")
    with pytest.raises(ValueError, match="armature"):
        Robot.from_urdf(URDF_PATH, "ee", armature=[1.0, 2.0])
    with pytest.raises(ValueError, match="gravity"):
        Robot.from_urdf(URDF_PATH, "ee", gravity=(0, np.nan, 0))


# --- the interface ----------------------------------------------------------------------------


def test_functions_built_once_with_named_inputs(robot):
    f = robot.function("forward_dynamics")
    assert f is robot.function("forward_dynamics")
    assert f.name() == "mobile_manipulator_forward_dynamics"
    assert f.name_in() == ["q", "dq", "tau"] and f.name_out() == ["ddq"]
    assert set(robot.functions) >= {"fk", "jacobian", "jacobian_dot_times_qdot", "mass_matrix",
                                    "bias", "gravity", "inverse_dynamics", "forward_dynamics"}
    with pytest.raises(ValueError, match="unknown function"):
        robot.function("aba")


def test_symbolic_and_numeric_calls_agree(robot, states):
    q, dq, tau = states["q"][0], states["dq"][0], states["tau"][0]
    for sym in (ca.SX, ca.MX):
        qs, dqs, ts = sym.sym("q", 9), sym.sym("dq", 1, 9), sym.sym("tau", 9)
        expr = robot.forward_dynamics(qs, dqs, ts)  # a row vector is accepted
        assert isinstance(expr, sym) and expr.shape == (9, 1)
        f = ca.Function("f", [qs, dqs, ts], [expr, robot.fk(qs), robot.jacobian(qs)])
        ddq, g, J = (np.asarray(v) for v in f(q, dq, tau))
        np.testing.assert_allclose(ddq.ravel(), robot.forward_dynamics(q, dq, tau), rtol=1e-14)
        np.testing.assert_allclose(g, robot.fk(q), atol=1e-15)
        np.testing.assert_allclose(J, robot.jacobian(q), atol=1e-15)
    assert robot.fk(q).shape == (4, 4) and robot.jacobian(q).shape == (6, 9)
    assert robot.mass_matrix(q).shape == (9, 9) and robot.bias(q, dq).shape == (9,)
    assert isinstance(robot.kinetic_energy(q, dq), float)


@pytest.mark.parametrize("bad", [np.zeros(8), np.zeros((9, 2)), [0.0] * 8 + [np.nan], "q"])
def test_bad_numeric_input_is_a_value_error(robot, bad):
    with pytest.raises(ValueError, match="q"):
        robot.mass_matrix(bad)


def test_bad_symbolic_shape_is_a_value_error(robot):
    with pytest.raises(ValueError, match="shape"):
        robot.inverse_dynamics(ca.SX.sym("q", 9), ca.SX.sym("dq", 3), ca.SX.sym("ddq", 9))


@pytest.fixture(scope="session")
def compiled_dynamics():
    """The generated C of the dynamics, compiled once per session (cached by content hash)."""
    r = mobile_manipulator()
    names = ["forward_dynamics", "mass_matrix", "inverse_dynamics", "jacobian"]
    try:
        return codegen.build([r.function(n) for n in names], "test_robot_dynamics")
    except codegen.CompilerNotFound:
        pytest.skip("no C compiler")


def test_generated_c_matches_the_sx_functions(robot, states, compiled_dynamics):
    for name, args in [("forward_dynamics", ("q", "dq", "tau")), ("mass_matrix", ("q",)),
                       ("inverse_dynamics", ("q", "dq", "ddq")), ("jacobian", ("q",))]:
        f = robot.function(name)
        c = compiled_dynamics[f.name()]
        for k in range(5):
            vals = [states[a][k] for a in args]
            np.testing.assert_allclose(np.asarray(c(*vals)), np.asarray(f(*vals)), rtol=1e-13,
                                       atol=1e-13)
