"""Trees reduced to the chain to the tip, locked joints, mimic joints, the planar base, names:
``Robot.from_urdf`` against Pinocchio's own reduced model of the full URDF (``_pin_reference``),
on synthetic URDFs written here, at random states, to 1e-12 relative."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _pin_reference import compare, reduced_model

from symse3.robot import Robot, build_urdf, mobile_manipulator, parameters

TOL = 1e-12


def _inertial(mass, xyz="0.02 0.01 0.05", rpy="0.1 -0.2 0.3", i=(0.02, 0.03, 0.025)):
    return (f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{mass}"/>'
            f'<inertia ixx="{i[0] * mass}" ixy="{0.001 * mass}" ixz="0" iyy="{i[1] * mass}" '
            f'iyz="{-0.002 * mass}" izz="{i[2] * mass}"/></inertial>')


def _link(name, mass=None):
    return f'<link name="{name}">{_inertial(mass) if mass else ""}</link>'


def _joint(name, kind, parent, child, xyz="0 0 0", rpy="0 0 0", axis="0 0 1",
           limits=(-2.5, 2.5), mimic=None):
    extra = "" if kind in ("fixed", "continuous") else (
        f'<limit lower="{limits[0]}" upper="{limits[1]}" effort="50" velocity="2"/>')
    if kind == "continuous":
        extra = '<limit effort="50" velocity="2"/>'
    if mimic:
        extra += f'<mimic joint="{mimic[0]}" multiplier="{mimic[1]}" offset="{mimic[2]}"/>'
    ax = "" if kind == "fixed" else f'<axis xyz="{axis}"/>'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/>{ax}{extra}</joint>')


def _robot(name, parts):
    return f'<?xml version="1.0"?>\n<robot name="{name}">\n' + "\n".join(parts) + "\n</robot>\n"


def _arm(parent, prefix=""):
    """A 7-joint arm hanging from ``parent`` (a continuous roll, an unaligned elbow), ending in
    the link ``{prefix}hand``."""
    spec = [("shoulder_pan", "revolute", "0 0 0.3", "0 0 0.2", "0 0 1", 4.0),
            ("shoulder_lift", "revolute", "0 0.1 0.05", "1.5708 0 0", "0 0 1", 3.0),
            ("upper_roll", "continuous", "0.4 0 0", "0 0 0", "1 0 0", 2.0),
            ("elbow", "revolute", "0.05 0 0", "0 0.3 0", "0 0.6 0.8", 1.5),
            ("wrist_1", "revolute", "0.35 0 0", "0 0 0", "1 0 0", 0.8),
            ("wrist_2", "revolute", "0.05 0 0", "-1.5708 0 0", "0 0 1", 0.5),
            ("wrist_3", "revolute", "0.05 0 0.02", "0 0 0", "1 0 0", 0.3)]
    parts, link = [], parent
    for name, kind, xyz, rpy, axis, mass in spec:
        child = f"{prefix}{name}_link"
        parts += [_joint(prefix + name, kind, link, child, xyz, rpy, axis), _link(child, mass)]
        link = child
    parts += [_joint(f"{prefix}flange", "fixed", link, f"{prefix}hand", "0.08 0 0", "0 1.5708 0"),
              _link(f"{prefix}hand", 0.7)]
    return parts


def gripper_and_head_urdf() -> str:
    """A torso lift, a 7-joint arm with a two-finger gripper (the right finger mimics the left)
    and a tool frame, and a two-joint head on the torso."""
    parts = [_link("base_link", 3.0),
             _joint("torso_lift", "prismatic", "base_link", "torso", "0 0 0.4", axis="0 0 1",
                    limits=(0.0, 0.35)),
             _link("torso", 8.0), *_arm("torso"),
             _joint("finger_left", "prismatic", "hand", "finger_left_link", "0 0 0.06",
                    axis="0 1 0", limits=(0.0, 0.04)), _link("finger_left_link", 0.05),
             _joint("finger_right", "prismatic", "hand", "finger_right_link", "0 0 0.06",
                    axis="0 -1 0", limits=(0.0, 0.04), mimic=("finger_left", 1.0, 0.001)),
             _link("finger_right_link", 0.05),
             _joint("tool_joint", "fixed", "hand", "tool_center", "0 0 0.1"), _link("tool_center"),
             _joint("head_pan", "revolute", "torso", "head_pan_link", "0.05 0 0.5"),
             _link("head_pan_link", 1.0),
             _joint("head_tilt", "revolute", "head_pan_link", "head", "0 0 0.1", axis="0 1 0",
                    limits=(0.2, 1.0)), _link("head", 1.5),
             _joint("camera_joint", "fixed", "head", "camera", "0.1 0 0")]
    return _robot("gripper and head", [*parts, _link("camera")])


def wheeled_urdf(planar_root=None) -> str:
    """The 7-joint arm (its roll bounded) on a wheeled body with two driven wheels and two
    casters (swivel + wheel). ``planar_root``: (xyz, rpy) of a planar joint
    from a world link to the body."""
    arm = _arm("mount").copy()
    arm = [p.replace('type="continuous"', 'type="revolute"').replace(
        '<limit effort="50" velocity="2"/>', '<limit lower="-3" upper="3" effort="50" '
        'velocity="2"/>') for p in arm]
    parts = [_link("chassis", 40.0)]
    for side, y in (("left", 0.25), ("right", -0.25)):
        parts += [_joint(f"wheel_{side}", "continuous", "chassis", f"wheel_{side}_link",
                         f"0 {y} 0.1", axis="0 1 0"), _link(f"wheel_{side}_link", 1.2)]
    for end, x in (("front", 0.3), ("back", -0.3)):
        parts += [_joint(f"caster_{end}_swivel", "continuous", "chassis", f"caster_{end}",
                         f"{x} 0 0.05"), _link(f"caster_{end}", 0.3),
                  _joint(f"caster_{end}_wheel", "continuous", f"caster_{end}",
                         f"caster_{end}_wheel_link", "-0.03 0 -0.02", axis="0 1 0"),
                  _link(f"caster_{end}_wheel_link", 0.2)]
    parts += [_joint("mount_joint", "fixed", "chassis", "mount", "0.1 0 0.45", "0 0 0.5"),
              _link("mount", 0.5), *arm]
    if planar_root is not None:
        xyz, rpy = planar_root
        parts = [_link("world", 10.0),
                 _joint("floor", "planar", "world", "chassis", xyz, rpy).replace(
                     '<limit lower="-2.5" upper="2.5" effort="50" velocity="2"/>', ""), *parts]
    return _robot("wheeled", parts)


def _write(tmp_path, text, name="robot.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _check(robot, xml, tip, **reference):
    model, fid = reduced_model(xml, tip, **reference)
    errors = compare(robot, model, fid)
    assert max(errors.values()) < TOL, errors
    return errors


# --- trees ------------------------------------------------------------------------------------


def test_arm_with_gripper_and_head_is_its_chain_to_the_tool(tmp_path):
    xml = gripper_and_head_urdf()
    r = Robot.from_urdf(_write(tmp_path, xml), "tool_center")
    assert r.joint_names == ("torso_lift", "shoulder_pan", "shoulder_lift", "upper_roll",
                             "elbow", "wrist_1", "wrist_2", "wrist_3")
    # fingers: 0 (the left's lower limit), the right follows it; head tilt: 0 clamped to 0.2
    assert r.locked == {"finger_left": 0.0, "finger_right": 0.001, "head_pan": 0.0,
                        "head_tilt": 0.2}
    assert r.name == "gripper_and_head"
    _check(r, xml, "tool_center")


def test_locked_values_and_a_locked_joint_of_the_path(tmp_path):
    xml = gripper_and_head_urdf()
    locked = {"finger_left": 0.03, "head_tilt": 0.6, "torso_lift": 0.2}
    r = Robot.from_urdf(_write(tmp_path, xml), "tool_center", locked=locked,
                        armature=dict(elbow=0.5, wrist_3=0.1))
    assert r.nq == 7 and "torso_lift" not in r.joint_names
    assert r.locked["finger_right"] == pytest.approx(0.031, abs=1e-15)
    assert r.locked["torso_lift"] == 0.2 and r.locked["head_pan"] == 0.0
    np.testing.assert_array_equal(r.armature, [0, 0, 0, 0.5, 0, 0, 0.1])
    _check(r, xml, "tool_center", locked=locked, armature=r.armature)
    # the locked torso moved the arm up by 0.2 m: the same pose as the free torso at 0.2
    free = Robot.from_urdf(_write(tmp_path, xml), "tool_center", locked={"finger_left": 0.03})
    q = r.random_configurations(1, 5)[0]
    np.testing.assert_allclose(r.fk(q), free.fk(np.concatenate([[0.2], q])), atol=1e-15)


def test_mimic_joint_on_the_path_follows_its_locked_master(tmp_path):
    """Tip on the right finger: its joint mimics the left finger (off the path, locked), so it
    is locked with it, as pin.buildModelFromUrdf(..., mimic=True) + buildReducedModel."""
    xml = gripper_and_head_urdf()
    r = Robot.from_urdf(_write(tmp_path, xml), "finger_right_link",
                        locked={"finger_left": 0.02})
    assert "finger_right" not in r.joint_names and r.locked["finger_right"] == 0.021
    _check(r, xml, "finger_right_link", locked={"finger_left": 0.02})


def test_mimic_joint_of_a_free_master_is_refused(tmp_path):
    path = _write(tmp_path, gripper_and_head_urdf())
    with pytest.raises(ValueError, match=r"'finger_right' .*mimics 'finger_left'.*lock "
                                         r"'finger_left'"):
        Robot.from_urdf(path, "finger_left_link")
    with pytest.raises(ValueError, match="mimics 'finger_left'.*lock 'finger_left' instead"):
        Robot.from_urdf(path, "tool_center", locked={"finger_right": 0.01})


def test_arm_on_a_wheeled_body_fixed_and_on_a_planar_base(tmp_path):
    xml = wheeled_urdf()
    path = _write(tmp_path, xml)
    fixed = Robot.from_urdf(path, "hand")
    assert fixed.nq == 7 and set(fixed.locked) == {
        "wheel_left", "wheel_right", "caster_front_swivel", "caster_front_wheel",
        "caster_back_swivel", "caster_back_wheel"}
    _check(fixed, xml, "hand")
    # the body (chassis + locked wheels and casters + mount) is the base; plus 25 kg of battery
    battery = (25.0, [-0.1, 0.0, 0.15], np.diag([0.5, 0.8, 1.0]))
    mobile = Robot.from_urdf(path, "hand", base="planar", base_inertia=battery,
                             locked={"caster_front_swivel": 0.7}, gravity=(0.3, 0.0, -9.8))
    assert mobile.joint_names[:3] == ("base_x", "base_y", "base_yaw") and mobile.nq == 10
    assert np.all(np.isinf(mobile.lower[:3])) and mobile.joint_names[3:] == fixed.joint_names
    _check(mobile, xml, "hand", planar=True, locked={"caster_front_swivel": 0.7},
           base_inertia=pin.Inertia(battery[0], np.array(battery[1]), battery[2]),
           gravity=(0.3, 0.0, -9.8))
    # the tip on the body itself: the three base joints only
    body = Robot.from_urdf(path, "chassis", base="planar")
    assert body.joint_names == ("base_x", "base_y", "base_yaw")
    _check(body, xml, "chassis", planar=True)


def test_a_planar_root_joint_is_the_planar_base(tmp_path):
    """world -> planar joint (at an offset, turned) -> body: the same three joints as
    base="planar" at that placement; fk also equals Pinocchio's own JointModelPlanar."""
    origin = ("0.1 -0.2 0.05", "0 0 0.3")
    xml = wheeled_urdf(planar_root=origin)
    r = Robot.from_urdf(_write(tmp_path, xml), "hand")
    assert r.joint_names[:3] == ("base_x", "base_y", "base_yaw") and r.nq == 10
    placement = pin.SE3(pin.rpy.rpyToMatrix(0, 0, 0.3), np.array([0.1, -0.2, 0.05]))
    _check(r, wheeled_urdf(), "hand", planar=True, placement=placement)
    planar_model = pin.buildModelFromXML(xml)
    assert planar_model.joints[1].shortname() == "JointModelPlanar"
    data = planar_model.createData()
    fid = planar_model.getFrameId("hand")
    for q in r.random_configurations(5, 1):
        pq = pin.neutral(planar_model)
        pq[:4] = [q[0], q[1], np.cos(q[2]), np.sin(q[2])]
        arm = [planar_model.getJointId(n) for n in r.joint_names[3:]]
        for name, v in zip(r.joint_names[3:], q[3:], strict=True):
            pq[planar_model.joints[planar_model.getJointId(name)].idx_q] = v
        assert len(arm) == 7
        pin.framesForwardKinematics(planar_model, data, pq)
        np.testing.assert_allclose(r.fk(q), data.oMf[fid].homogeneous, atol=1e-14)
    assert r.frame_pose(np.zeros(10), "world")[2, 3] == 0.0  # the removed root link, a frame
    with pytest.raises(ValueError, match="already has a planar root joint.*drop base='planar'"):
        Robot.from_urdf(_write(tmp_path, xml), "hand", base="planar")


def test_the_shipped_robot_built_with_base_planar_is_the_same_model(tmp_path):
    """The Puma on its base body as a URDF without base joints, base="planar": the same chain
    (names, axes, placements, inertias, armature) and the same functions as the shipped robot;
    only the base limits differ (the added base is unbounded)."""
    path = _write(tmp_path, build_urdf.urdf_text(base_joints=False))
    armature = dict(zip(parameters.JOINT_NAMES, parameters.ARMATURE, strict=True))
    planar = Robot.from_urdf(path, parameters.TIP_FRAME, base="planar", armature=armature)
    shipped = mobile_manipulator()
    assert planar.joint_names == shipped.joint_names
    for a, b in zip(planar.chain.joints, shipped.chain.joints, strict=True):
        assert (a.name, a.kind, a.continuous) == (b.name, b.kind, b.continuous)
        for field in ("axis", "placement", "inertia", "com"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
        assert (a.mass, a.armature) == (b.mass, b.armature)
    np.testing.assert_array_equal(planar.chain.tip_placement, shipped.chain.tip_placement)
    np.testing.assert_array_equal(planar.lower[3:], shipped.lower[3:])
    q = shipped.random_configurations(3, 2)
    for name in ("fk", "jacobian", "mass_matrix"):
        for qk in q:
            np.testing.assert_allclose(planar.function(name)(qk), shipped.function(name)(qk),
                                       rtol=1e-15, atol=1e-15)


# --- names and degenerate models --------------------------------------------------------------


@pytest.mark.parametrize(("urdf_name", "identifier"), [("2dof_planar", "robot_2dof_planar"),
                                                      ("my--arm", "my_arm")])
def test_urdf_names_that_are_not_identifiers(tmp_path, urdf_name, identifier):
    xml = _robot(urdf_name, [_link("root"), _joint("j1", "revolute", "root", "a"),
                             _link("a", 1.0), _joint("j2", "revolute", "a", "b", "0.3 0 0",
                                                     axis="0 1 0"), _link("b", 1.0),
                             _joint("tip--joint", "fixed", "b", "2 tip", "0.2 0 0"),
                             _link("2 tip")])
    r = Robot.from_urdf(_write(tmp_path, xml), "2 tip")
    assert r.name == identifier
    assert r.function("forward_dynamics").name() == f"{identifier}_forward_dynamics"
    assert r.frame_function("tip--joint").name() == f"{identifier}_fk_tip_joint"
    _check(r, xml, "2 tip")


def test_a_chain_with_no_free_joint_is_refused(tmp_path):
    path = _write(tmp_path, gripper_and_head_urdf())
    with pytest.raises(ValueError, match="no free joint.*'base_link'.*fixed to the world"):
        Robot.from_urdf(path, "base_link")
    with pytest.raises(ValueError, match="no free joint.*every joint on the way is locked"):
        Robot.from_urdf(path, "torso", locked={"torso_lift": 0.1})


# --- what cannot be modelled, and says so -------------------------------------------------------


def _refused(tmp_path, xml, match, tip="hand", **options):
    with pytest.raises(ValueError, match=match) as err:
        Robot.from_urdf(_write(tmp_path, xml, "bad.urdf"), tip, **options)
    assert "\n" not in str(err.value)


def test_bad_locks_and_options_are_clear_errors(tmp_path):
    xml = gripper_and_head_urdf()
    _refused(tmp_path, xml, "'shoulder' is not a joint of the URDF; the moving joints are "
             "torso_lift, shoulder_pan", locked={"shoulder": 0.0})
    _refused(tmp_path, xml, "'flange' is a fixed joint", locked={"flange": 0.0})
    _refused(tmp_path, xml, r"locked\['head_tilt'\] = 1.5: expected a finite value within "
             r"the joint's limits \[0.2, 1\]", locked={"head_tilt": 1.5})
    _refused(tmp_path, xml, "locked.*nan", locked={"elbow": float("nan")})
    _refused(tmp_path, xml, "'base_x' is a joint of the planar base", base="planar",
             locked={"base_x": 0.0})
    _refused(tmp_path, xml, "frame 'gripper' is not in the model: the model's frames are "
             "base_link, torso", tip="gripper")
    _refused(tmp_path, xml, "base: expected None or 'planar'", base="holonomic")
    _refused(tmp_path, xml, "base_inertia: only with base='planar'",
             base_inertia=(1.0, np.zeros(3), np.eye(3)))
    _refused(tmp_path, xml, "base_inertia: expected a mass >= 0", base="planar",
             base_inertia=(1.0, np.zeros(3), -np.eye(3)))
    _refused(tmp_path, xml, "armature: 'wrist_9' not a joint of the model",
             armature={"wrist_9": 1.0})


def test_urdfs_that_cannot_be_modelled_are_clear_errors(tmp_path):
    arm = gripper_and_head_urdf()
    floating = arm.replace('type="prismatic"><parent link="base_link"/>',
                           'type="floating"><parent link="base_link"/>', 1)
    _refused(tmp_path, floating, "'torso_lift' is floating: a floating base is not in the scope "
             "of symse3.*use base='planar'.*remove the floating joint")
    loop = arm.replace("</robot>", _joint("loop", "revolute", "head", "torso") + "</robot>")
    _refused(tmp_path, loop, "closed kinematic loop at link 'torso': it is the child of joints "
             "'torso_lift' and 'loop'")
    two_roots = arm.replace("</robot>", _link("lonely") + "</robot>")
    _refused(tmp_path, two_roots, "exactly one root link.*'base_link', 'lonely'")
    inner_planar = arm.replace('name="head_pan" type="revolute"', 'name="head_pan" type="planar"')
    _refused(tmp_path, inner_planar, "'head_pan' is planar: symse3 reads a planar joint only as "
             "the holonomic base")
    tilted = wheeled_urdf(planar_root=("0 0 0", "0 0 0")).replace(
        'type="planar"><parent link="world"/><child link="chassis"/><origin xyz="0 0 0" '
        'rpy="0 0 0"/><axis xyz="0 0 1"/>', 'type="planar"><parent link="world"/><child '
        'link="chassis"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>')
    _refused(tmp_path, tilted, "planar joint 'floor'.*<axis xyz=\"0 0 1\"/>")
    ball = arm.replace('name="elbow" type="revolute"', 'name="elbow" type="spherical"')
    _refused(tmp_path, ball, "'elbow' has type 'spherical'")
    orphan = arm.replace('<mimic joint="finger_left"', '<mimic joint="finger_middle"')
    _refused(tmp_path, orphan, "'finger_right' mimics 'finger_middle', which is not a revolute")
    _refused(tmp_path, "<robot name='x'><link name='a'/>", "could not parse URDF")
