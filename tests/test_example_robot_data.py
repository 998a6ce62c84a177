"""The robots people have: every URDF of example-robot-data (the PyPI package; these tests skip
when it is absent) against Pinocchio's reduced model, and the workspace controller on TIAGo's arm
on a holonomic base in the code-generated simulator. The Franka Panda on a base is
figures/fig_panda_mobile_base.py and docs/tutorials/mobile-base.md."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from _pin_reference import compare, reduced_model

from symse3 import casteljau, se3, sim, so3
from symse3.figures import StepSkipped, fig_panda_mobile_base, run
from symse3.robot import Robot, example_robots

needs_erd = pytest.mark.skipif(not example_robots.available(),
                               reason="example-robot-data is not installed "
                                      "(pip install example-robot-data)")


def _xml(path) -> str:
    """The URDF text for the reference: named if it has no name (Pinocchio's parser requires
    one), and its joints named as links renamed (pin.buildReducedModel finds frames by name)."""
    root = ET.parse(path).getroot()
    root.set("name", root.get("name") or "robot")
    links = {link.get("name") for link in root.iter("link")}
    for elem in root.iter():
        if elem.tag in ("joint", "mimic") and elem.get(key := "name" if elem.tag == "joint"
                                                           else "joint") in links:
            elem.set(key, elem.get(key) + "_joint_renamed")
    return ET.tostring(root, encoding="unicode")


def deepest_tip(xml: str) -> str | None:
    """The link with the most degrees of freedom between it and the root, its path free of mimic
    joints and of their masters (a free master of a mimic joint is refused); None if no link
    has a moving joint on its way."""
    model = pin.buildModelFromXML(xml)
    mimic = set()
    for j in ET.fromstring(xml).iter("joint"):
        m = j.find("mimic")
        if m is not None and j.get("type") != "fixed":
            mimic |= {j.get("name"), m.get("joint")}
    best, depth = None, 0
    for f in model.frames:
        if f.type != pin.FrameType.BODY:
            continue
        path = list(model.supports[f.parentJoint])[1:]
        if any(model.names[i] in mimic for i in path):
            continue
        dofs = sum(model.joints[i].nv for i in path)
        if dofs > depth:
            best, depth = f.name, dofs
    return best


@needs_erd
def test_every_urdf_of_example_robot_data_loads_and_matches_pinocchio():
    """Each URDF with a joint between its root and a link: the chain to the deepest link (the
    rest locked) matches pin.buildReducedModel of the full URDF to 1e-12 relative (fk, body
    Jacobian, M, bias, RNEA, ABA at 10 random states), or is refused with a ValueError."""
    table, worst = {}, {}
    for rel in example_robots.urdfs():
        path = example_robots.urdf(rel)
        xml = _xml(path)
        try:
            tip = deepest_tip(xml)
        except ValueError:  # not a model for Pinocchio either (ur3.urdf has no link)
            with pytest.raises(ValueError):
                Robot.from_urdf(path, "base_link")
            table[rel] = "no joint"
            continue
        if tip is None:
            table[rel] = "no joint"
            continue
        try:
            robot = Robot.from_urdf(path, tip)
        except ValueError as err:
            table[rel] = f"refused: {err}"
            continue
        model, fid = reduced_model(xml, tip)
        errors = compare(robot, model, fid, n=10)
        assert max(errors.values()) < 1e-12, (rel, tip, errors)
        for k, v in errors.items():
            worst[k] = max(worst.get(k, 0.0), v)
        table[rel] = f"match: {tip}, {robot.nq} joints, {len(robot.locked)} locked"
    with_joint = [r for r, v in table.items() if v != "no joint"]
    matched = [r for r, v in table.items() if v.startswith("match")]
    print(f"\nexample-robot-data: {len(table)} URDFs, {len(with_joint)} with a joint, "
          f"{len(matched)} load and match; worst relative errors {worst}")
    for rel, verdict in table.items():
        print(f"  {rel}: {verdict}")
    assert len(matched) >= 0.9 * len(with_joint), table


def _tiago():
    return Robot.from_urdf(example_robots.urdf("tiago_description/robots/tiago.urdf"),
                           "arm_tool_link", base="planar", locked={"torso_lift_joint": 0.15})


@needs_erd
def test_tiago_arm_on_a_planar_base_tracks_a_de_casteljau_reference():
    """TIAGo (its hand, head, wheels and casters locked, the torso held at 0.15 m) on the
    planar base: the workspace controller (dynamic pull-back) in the generated simulator tracks
    a rest-to-rest cubic (0.77 m, 45 deg) from an initial error of 7 deg / 10 cm, within the
    arm's joint limits."""
    r = _tiago()
    assert r.joint_names == ("base_x", "base_y", "base_yaw", *(f"arm_{k}_joint"
                                                              for k in range(1, 8)))
    assert r.locked["torso_lift_joint"] == 0.15 and len(r.locked) > 30
    q_start = np.array([0.0, 0.0, 0.0, 0.6, 0.3, -1.2, 1.6, 0.4, 0.0, 0.3])
    g0 = r.fk(q_start)
    gf = se3.pose(so3.exp(np.radians(45) * np.array([1.0, 0, 0])) @ g0[:3, :3],
                  g0[:3, 3] + [0.7, -0.3, 0.1])
    curve = casteljau.cubic(g0, np.zeros(6), gf, np.zeros(6), "double_geodesic", 5.0)
    q0 = q_start + np.array([0, 0, 0, 0.15, -0.15, 0.15, -0.15, 0.2, 0.15, -0.15])
    res = sim.simulate(r, curve, "workspace-dynamic", q0=q0, q_reference0=q_start,
                       duration=6.0)
    a, p = res.pose_error_angle, res.pose_error_translation
    assert np.degrees(a[0]) > 5 and p[0] > 0.09
    assert a[-1] < 0.01 * a[0] and p[-1] < 0.01 * p[0]
    assert np.max(p[res.times >= 2.0]) < 0.01 * p[0]  # and stays small while moving
    assert np.linalg.norm(res.q[-1, :2]) > 0.5  # the base carried the arm along
    assert np.all(res.q[:, 3:] > r.lower[3:]) and np.all(res.q[:, 3:] < r.upper[3:])


@needs_erd
def test_the_panda_figure_numbers(tmp_path):
    """The figure's run (the whole run: its generated C is the tutorial's): the error falls
    from 22 deg / 17 cm to below 1% within 2 s, to 1e-4 of it from 3 s on."""
    paths = run("fig_panda_mobile_base", tmp_path, quiet=True)
    assert {p.suffix for p in paths} == {".png", ".pdf", ".json", ".html"}   # html: replay
    n = json.loads(next(p for p in paths if p.suffix == ".json").read_text())
    key = "fig_panda_mobile_base_"
    assert n[key + "initial_error_deg"] > 20 and n[key + "initial_error_mm"] > 150
    assert n[key + "time_to_1_percent_s"] < 2.0
    assert n[key + "max_error_after_3s_mm"] < 1e-3 * n[key + "initial_error_mm"]
    assert n[key + "max_error_after_3s_deg"] < 1e-3 * n[key + "initial_error_deg"]
    assert n[key + "base_travel_m"] > 0.5


def test_a_step_that_needs_a_missing_package_is_skipped(monkeypatch, tmp_path, capsys):
    from symse3 import cli

    monkeypatch.setattr(fig_panda_mobile_base, "NEEDS", "no-such-distribution-symse3")
    with pytest.raises(StepSkipped, match="needs the optional package "
                                          "no-such-distribution-symse3, which is not installed"):
        run("fig_panda_mobile_base", tmp_path)
    assert cli.main(["reproduce", "--only", "fig_panda", "--out", str(tmp_path), "--quiet"]) == 0
    assert ("skipped fig_panda_mobile_base: needs the optional package no-such-distribution"
            in capsys.readouterr().err)
    assert "| fig_panda_mobile_base | skipped | needs the optional package" in (
        tmp_path / "report.md").read_text()


@needs_erd
def test_to_mjcf_exports_what_mujoco_compiles_or_names_what_it_cannot():
    """Every robot of example-robot-data that loads: to_mjcf either writes a model MuJoCo
    compiles, with our M, bias and qacc (1e-9 relative, 3 random states), or raises a
    ValueError naming the joint whose body MuJoCo would refuse; never a model MuJoCo refuses."""
    import mujoco

    from symse3.robot import to_mjcf

    table, rng = {}, np.random.default_rng(7)
    for rel in example_robots.urdfs():
        path = example_robots.urdf(rel)
        try:
            tip = deepest_tip(_xml(path))
            robot = Robot.from_urdf(path, tip) if tip is not None else None
        except ValueError:
            continue
        if robot is None:
            continue
        try:
            text = to_mjcf(robot, limits=False)
        except ValueError as err:
            assert str(err).split(":")[0] in {j.name for j in robot.chain.joints} | {
                robot.tip_frame}, (rel, err)
            table[rel] = f"refused: {err}"
            continue
        model = mujoco.MjModel.from_xml_string(text)  # a refusal here fails the test
        data = mujoco.MjData(model)
        for q in robot.random_configurations(3, rng):
            dq, tau = rng.normal(size=robot.nq), rng.normal(size=robot.nq)
            data.qpos[:], data.qvel[:], data.ctrl[:] = q, dq, tau
            mujoco.mj_forward(model, data)
            M = np.zeros((robot.nq, robot.nq))
            mujoco.mj_fullM(model, data, M)
            for ours, theirs in ((robot.mass_matrix(q), M), (robot.bias(q, dq), data.qfrc_bias),
                                 (robot.forward_dynamics(q, dq, tau), data.qacc)):
                assert np.abs(ours - theirs).max() <= 1e-9 * (1 + np.abs(ours).max()), rel
        table[rel] = "exported"
    exported = sum(v == "exported" for v in table.values())
    print(f"\nto_mjcf on example-robot-data: {exported} exported of {len(table)}")
    for rel, verdict in table.items():
        print(f"  {rel}: {verdict}")
    assert exported >= 0.5 * len(table), table
