"""MuJoCo as an independent plant: symse3.robot.to_mjcf and ``simulate(..., plant="mujoco")``.

MuJoCo (PyPI, a dependency of symse3) computes the robot's kinematics and dynamics with its own
algorithms from the exported model: fk, M(q), the bias forces and the forward dynamics equal
ours to rounding, for the shipped robot and for a chain with massless, rotated intermediate links
(folded into multi-joint bodies); Corke's published Puma table is refused (link 1, link 3). In
closed loop, with limits and contacts off, the two plants agree to 1e-9 in end-effector pose over
the paper's 6 s reference (measured: 1e-15, drift and lag included); with MuJoCo's own joint
limits and actuator ranges the limit results of the simulator are reproduced.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from symse3 import control, limits, sim
from symse3.robot import Robot, build_urdf, mobile_manipulator, parameters, to_mjcf

DRIFT = sim.Disturbances(drift_rate=(0.02, 0.02, 0.01), drift_scale=0.03)
IDEAL = control.Limits.off()


@pytest.fixture(scope="module")
def robot():
    return mobile_manipulator()


def _compare_dynamics(robot, rng, count=20):
    m = mujoco.MjModel.from_xml_string(to_mjcf(robot, limits=False))
    d = mujoco.MjData(m)
    site = m.site(robot.tip_frame).id
    worst = 0.0
    for q in robot.random_configurations(count, rng):
        dq, tau = rng.normal(0, 1, robot.nq), rng.normal(0, 10, robot.nq)
        d.qpos[:], d.qvel[:], d.ctrl[:] = q, dq, tau
        mujoco.mj_forward(m, d)
        g = np.eye(4)
        g[:3, :3], g[:3, 3] = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
        M = np.zeros((robot.nq, robot.nq))
        mujoco.mj_fullM(m, d, M)
        for ours, theirs in ((robot.fk(q), g), (robot.mass_matrix(q), M),
                             (robot.bias(q, dq), d.qfrc_bias),
                             (robot.forward_dynamics(q, dq, tau), d.qacc)):
            worst = max(worst, np.abs(ours - theirs).max() / (1 + np.abs(ours).max()))
    return m, worst


def test_exported_model_has_our_kinematics_and_dynamics(robot):
    m, worst = _compare_dynamics(robot, np.random.default_rng(1))
    assert worst < 1e-12
    assert m.nq == robot.nq and m.nu == robot.nq
    np.testing.assert_array_equal(m.dof_armature, robot.armature)
    effort = limits.effort_limits(robot)
    limited = mujoco.MjModel.from_xml_string(to_mjcf(robot))
    np.testing.assert_array_equal(limited.actuator_forcerange, np.c_[-effort, effort])
    np.testing.assert_array_equal(limited.jnt_range, np.c_[robot.lower, robot.upper])
    assert np.all(limited.jnt_limited) and not np.any(m.jnt_limited)


def test_massless_rotated_links_are_folded_into_multi_joint_bodies(tmp_path):
    """A 7-joint chain whose links 1, 2 and 5 have no mass, with rotated, offset joint origins:
    MuJoCo gets fewer bodies and the same fk, M, bias and forward dynamics."""
    links = []
    for i in range(1, 8):
        inertial = "" if i in (1, 2, 5) else (
            '<inertial><origin xyz="0.05 0.01 0.02" rpy="0.1 0.2 0.3"/>'
            f'<mass value="{3 - 0.3 * i}"/>'
            '<inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0.002" izz="0.025"/>'
            "</inertial>")
        kind = "prismatic" if i == 2 else "revolute"
        links.append(
            f'<joint name="j{i}" type="{kind}"><parent link="l{i - 1}"/><child link="l{i}"/>'
            f'<origin xyz="0.1 {0.02 * i} 0.15" rpy="{0.4 * (i % 3)} 0.3 {-0.2 * i}"/>'
            f'<axis xyz="0 {i % 2} 1"/><limit lower="-2" upper="2" effort="50" velocity="2"/>'
            f"</joint><link name=\"l{i}\">{inertial}</link>")
    path = tmp_path / "folded.urdf"
    path.write_text('<robot name="folded"><link name="l0"/>' + "".join(links) + "</robot>")
    robot = Robot.from_urdf(path, "l7", armature=np.linspace(0.01, 0.07, 7))
    m, worst = _compare_dynamics(robot, np.random.default_rng(2))
    assert m.nbody == 1 + 4 and worst < 1e-12


def test_corkes_published_puma_is_refused(tmp_path, monkeypatch):
    """Corke's table as published: link 1 (mass 0, moments 0, 0.35, 0) and link 3 (0.066 +
    0.0125 < 0.086) are no rigid bodies; to_mjcf says which, MuJoCo would refuse them too."""
    shipped = parameters.PUMA560
    monkeypatch.setattr(parameters, "PUMA560", parameters.PUMA560_CORKE)
    path = tmp_path / "corke.urdf"
    path.write_text(build_urdf.urdf_text())
    robot = Robot.from_urdf(path, parameters.TIP_FRAME, armature=parameters.ARMATURE)
    with pytest.raises(ValueError, match="puma_joint1: .*no mass"):
        to_mjcf(robot)
    monkeypatch.setattr(parameters, "PUMA560", (shipped[0], *parameters.PUMA560_CORKE[1:]))
    path.write_text(build_urdf.urdf_text())
    robot = Robot.from_urdf(path, parameters.TIP_FRAME, armature=parameters.ARMATURE)
    with pytest.raises(ValueError, match="puma_joint3: .*triangle inequality"):
        to_mjcf(robot)


def test_shipped_corrections_are_minimal():
    """The shipped Puma differs from Corke's only in link 1's mass and unused moments and in
    link 3's moments, moved by 0.0025 each onto the triangle inequality's boundary."""
    fixed = parameters.PUMA560[2].inertia
    assert fixed[0] + fixed[2] == pytest.approx(fixed[1], abs=1e-15)
    delta = np.subtract(fixed, parameters.PUMA560_CORKE[2].inertia)
    np.testing.assert_allclose(np.abs(delta), 0.0025, atol=1e-15)
    assert parameters.PUMA560[0].inertia[1] == parameters.PUMA560_CORKE[0].inertia[1]
    assert parameters.PUMA560[1:2] + parameters.PUMA560[3:] == \
        parameters.PUMA560_CORKE[1:2] + parameters.PUMA560_CORKE[3:]


@pytest.mark.parametrize("controller, disturbance", [
    ("workspace-dynamic", DRIFT), ("workspace-pinv", sim.Disturbances(base_lag=0.2)),
    ("joint", sim.Disturbances(base_lag=0.2, drift_rate=0.02))])
def test_closed_loops_agree_without_limits(robot, controller, disturbance):
    """The paper's 6 s reference from its initial error; limits and contacts off: the same
    generated controller on our RK4 plant and on MuJoCo's (its own dynamics, its own RK4, its
    filter for the lag): end-effector poses equal to 1e-9 (measured 1e-15)."""
    kw = dict(controller=controller, disturbances=disturbance, limits=False)
    ours, theirs = sim.simulate(**kw), sim.simulate(**kw, plant="mujoco")
    assert theirs.plant == "mujoco"
    assert np.abs(ours.ee - theirs.ee).max() < 1e-9
    assert np.abs(ours.tau - theirs.tau).max() < 1e-6


def test_mujoco_limits_reproduce_ours(robot):
    """The ideal controller under drift drives joint 5 into its stop: our spring-damper stop and
    MuJoCo's soft joint limit (same time constant) both hold it within 0.01 deg of 100 deg, for
    the same time within 5 %; the end-effector error they cause agrees to 1 %. Stiff gains with
    the controller's saturation off: MuJoCo's actuator force ranges clip like ours."""
    kw = dict(q0=sim.PAPER_Q0, disturbances=DRIFT, limits=True, limit_handling=IDEAL)
    ours, theirs = sim.simulate(**kw), sim.simulate(**kw, plant="mujoco")
    for r in (ours, theirs):
        assert 0 < np.degrees(r.limit_excursion[7]) < 0.01 and r.limit_time[7] > 0.1
    assert abs(theirs.limit_time[7] - ours.limit_time[7]) < 0.05 * ours.limit_time[7]
    assert abs(theirs.pose_error_angle.max() - ours.pose_error_angle.max()) < \
        0.01 * ours.pose_error_angle.max()
    gains = sim.Gains(K1=900 * np.eye(3), K2=900 * np.eye(3), KD=60 * np.eye(6))
    kw = dict(gains=gains, limits=sim.PlantLimits(stops=False),
              limit_handling=control.Limits(saturate=False))
    ours, theirs = sim.simulate(**kw), sim.simulate(**kw, plant="mujoco")
    effort = limits.effort_limits(robot)
    assert np.max(np.abs(ours.tau) / effort) > 2  # the command exceeds the limits ...
    assert np.all(np.abs(ours.tau_applied) <= effort)  # ... the actuators do not
    assert np.abs(ours.ee - theirs.ee).max() < 1e-9


def test_mujoco_model_of_a_run_has_the_lag_and_the_limits(robot):
    from symse3.sim import mujoco_plant as sim_mujoco

    m = sim_mujoco.model(robot, sim.PlantLimits(), np.r_[0.2, 0.2, 0.2, np.zeros(6)], 1e-3)
    assert m.na == 3 and m.opt.timestep == 1e-3
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    np.testing.assert_allclose(m.jnt_solref[:, 0], limits.STOP_TIME_CONSTANT)
    with pytest.raises(ValueError, match="actuator_lag"):
        to_mjcf(robot, actuator_lag=[-1.0] * 9)


def test_a_principal_moment_below_mujocos_smallest_is_refused_by_name(tmp_path):
    """A link whose smallest principal moment is 2.2e-18 (positive, but below MuJoCo's
    mjMINVAL of 1e-15) passed a `> 0` check and then failed in MuJoCo: it is refused by
    to_mjcf, naming the joint; at 1e-6 it exports and MuJoCo compiles it."""
    def urdf(ixx):
        link = ('<link name="{n}"><inertial><mass value="1"/><inertia ixx="{ixx}" ixy="0" '
                'ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')
        return ('<robot name="thin">' + link.format(n="root", ixx=0.01)
                + link.format(n="rod", ixx=ixx) + '<joint name="hinge" type="revolute">'
                '<parent link="root"/><child link="rod"/><axis xyz="0 0 1"/>'
                '<limit lower="-1" upper="1" effort="5" velocity="1"/></joint></robot>')

    path = tmp_path / "thin.urdf"
    path.write_text(urdf(2.2e-18))
    with pytest.raises(ValueError, match="hinge: .*below MuJoCo's 1e-15"):
        to_mjcf(Robot.from_urdf(path, "rod"))
    path.write_text(urdf(1e-6))
    mujoco.MjModel.from_xml_string(to_mjcf(Robot.from_urdf(path, "rod")))
