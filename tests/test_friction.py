"""Joint damping and Coulomb friction: read from a URDF's ``<dynamics>`` as Pinocchio reads it,
set by ``Robot.with_friction``, applied by the simulator's plant, exported to MuJoCo
(``damping``, ``frictionloss``), and checked against MuJoCo's passive damping force."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from symse3 import sim
from symse3.robot import Robot, mobile_manipulator, to_mjcf
from symse3.robot.algorithms import FRICTION_SPEED

_LINK = ('<link name="{name}"><inertial><mass value="1"/><origin xyz="0.1 0 0"/><inertia '
         'ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>')
_DYNAMICS = [(0.5, 0.2), (0.0, 0.0), (1.5, 0.0)]


def _urdf(tmp_path):
    links = ["root", "l1", "l2", "tip"]
    joints = [f'<joint name="j{i}" type="revolute"><parent link="{links[i]}"/><child '
              f'link="{links[i + 1]}"/><origin xyz="0.2 0 0"/><axis xyz="0 1 0"/><limit '
              f'lower="-2" upper="2" effort="10" velocity="3"/>'
              + (f'<dynamics damping="{b}" friction="{c}"/>' if b or c else "") + "</joint>"
              for i, (b, c) in enumerate(_DYNAMICS)]
    path = tmp_path / "damped.urdf"
    path.write_text('<?xml version="1.0"?><robot name="damped">'
                    + "".join(_LINK.format(name=n) for n in links) + "".join(joints)
                    + "</robot>")
    return path


def test_urdf_dynamics_are_read_as_pinocchio_reads_them(tmp_path):
    """With ``friction=True`` the file's values, equal to Pinocchio's; by default none (the
    controllers do not compensate friction)."""
    assert not Robot.from_urdf(_urdf(tmp_path), "tip").has_friction
    robot = Robot.from_urdf(_urdf(tmp_path), "tip", friction=True)
    np.testing.assert_array_equal(robot.damping, [b for b, _ in _DYNAMICS])
    np.testing.assert_array_equal(robot.friction, [c for _, c in _DYNAMICS])
    np.testing.assert_array_equal(robot.pin_model.damping, robot.damping)
    np.testing.assert_array_equal(robot.pin_model.friction, robot.friction)
    assert robot.has_friction


def test_friction_torque_opposes_motion_and_saturates(tmp_path):
    """-b dq - Tc tanh(dq / v_s): odd in dq, against the motion, within b |dq| + Tc, and the
    full Coulomb force beyond a few v_s."""
    robot = Robot.from_urdf(_urdf(tmp_path), "tip", friction=True)
    rng = np.random.default_rng(0)
    for dq in rng.normal(0, 1, (20, 3)):
        tau = robot.friction_torque(dq)
        np.testing.assert_allclose(robot.friction_torque(-dq), -tau, rtol=0, atol=1e-15)
        assert np.all(tau * dq <= 0)
        assert np.all(np.abs(tau) <= robot.damping * np.abs(dq) + robot.friction + 1e-15)
    fast = np.array([10, -10, 10]) * FRICTION_SPEED
    np.testing.assert_allclose(robot.friction_torque(fast),
                               -robot.damping * fast - robot.friction * np.sign(fast),
                               rtol=0, atol=1e-8)


def test_with_friction_sets_and_checks_the_coefficients():
    robot = mobile_manipulator()
    assert not robot.has_friction
    damped = robot.with_friction(damping=np.full(robot.nq, 0.3))
    np.testing.assert_array_equal(damped.damping, 0.3)
    np.testing.assert_array_equal(damped.friction, 0.0)
    np.testing.assert_array_equal(damped.pin_model.damping, 0.3)
    assert not robot.has_friction and damped.has_friction          # the original is unchanged
    q, dq, tau = robot.random_configurations(1, 0)[0], np.ones(robot.nq), np.zeros(robot.nq)
    np.testing.assert_array_equal(damped.forward_dynamics(q, dq, tau),
                                  robot.forward_dynamics(q, dq, tau))  # eq. (22) has none
    for bad in (np.full(robot.nq, -1.0), np.ones(3), np.full(robot.nq, np.nan)):
        with pytest.raises(ValueError, match="damping"):
            robot.with_friction(damping=bad)


def test_damping_matches_mujocos_passive_force():
    """The exported model carries the damping: MuJoCo's acceleration, with its passive force
    -b dq, equals our forward dynamics of the applied torque plus the damping torque."""
    robot = mobile_manipulator()
    damped = robot.with_friction(damping=np.linspace(0.5, 4.0, robot.nq))
    m = mujoco.MjModel.from_xml_string(to_mjcf(damped, limits=False))
    np.testing.assert_array_equal(m.dof_damping, damped.damping)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(2)
    worst = 0.0
    for q in damped.random_configurations(10, rng):
        dq, tau = rng.normal(0, 1, robot.nq), rng.normal(0, 10, robot.nq)
        d.qpos[:], d.qvel[:], d.ctrl[:] = q, dq, tau
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.qfrc_passive, damped.friction_torque(dq), rtol=0,
                                   atol=1e-12)
        ours = damped.forward_dynamics(q, dq, tau + damped.friction_torque(dq))
        worst = max(worst, np.abs(ours - d.qacc).max() / (1 + np.abs(ours).max()))
    assert worst < 1e-12
    coulomb = mujoco.MjModel.from_xml_string(to_mjcf(robot.with_friction(
        friction=np.full(robot.nq, 2.0)), limits=False))
    np.testing.assert_array_equal(coulomb.dof_frictionloss, 2.0)


def test_closed_loops_agree_with_damping():
    """The paper's 6 s run, limits off, with viscous damping on every joint: the same generated
    controller on our RK4 plant (the damping torque added to the applied one) and on MuJoCo's
    (its passive damping force, its RK4): end-effector poses equal to 1e-9, and the damping
    changes the motion (by more than 1e-4 m) so the comparison sees it."""
    robot = mobile_manipulator()
    damped = robot.with_friction(damping=np.linspace(0.5, 4.0, robot.nq))
    kw = dict(controller="workspace-dynamic", limits=False, duration=2.0)
    ours = sim.simulate(damped, **kw)
    theirs = sim.simulate(damped, **kw, plant="mujoco")
    free = sim.simulate(robot, **kw)
    assert np.abs(ours.ee - theirs.ee).max() < 1e-9
    assert np.abs(ours.ee - free.ee).max() > 1e-4


def test_corkes_friction_and_its_compensation():
    """Corke's joint friction on the Puma (about 26 N m of Coulomb friction at joint 1): the
    paper's workspace controller, which does not know it, ends the 6 s run degrees and
    centimetres off; told to compensate it (``compensated=True``: the model's friction at the
    measured rates added to its torque) the tip stays within 2 mm of the frictionless run's
    (measured 0.32 mm: the torque is held over each 1 ms step while the Coulomb term reverses
    within 0.01 rad/s when a joint turns back) and ends within 0.1 deg (measured 0.051)."""
    free = sim.simulate(mobile_manipulator())
    rubbing = mobile_manipulator(friction=True)
    assert rubbing.has_friction and not rubbing.friction_compensated
    np.testing.assert_array_equal(rubbing.damping[:3], 0.0)
    off = sim.simulate(rubbing)
    assert np.degrees(off.pose_error_angle[-1]) > 10 and off.pose_error_translation[-1] > 0.05
    on = sim.simulate(rubbing.with_friction(compensated=True))
    assert np.abs(on.ee[:, :3, 3] - free.ee[:, :3, 3]).max() < 2e-3
    assert np.degrees(on.pose_error_angle[-1]) < 0.1
