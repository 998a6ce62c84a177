"""``symse3 codegen`` and the closed-loop example in plain C (examples/c).

The C of the shipped robot is generated into a temporary folder, built with examples/c/Makefile
(into a cache folder keyed by the content of the generated code and the example, so an
unchanged build is reused across sessions) and run for 10,000 steps; its final state must equal
the same loop simulated from Python (symse3.sim.run_function in CasADi's virtual machine) to
1e-10.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from symse3 import cli, codegen, codegen_robot, se3, sim
from symse3.robot import mobile_manipulator

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "c"
# the constants of examples/c/main.c
STEPS, DT, BASE_LAG = 10000, 1e-3, 0.05
XI = np.array([0.0, 0.0, 0.1, 0.05, 0.0, 0.02])
Q_ERROR = np.array([0.0, 0.0, 0.0, 0.05, -0.1, 0.1, 0.15, -0.15, 0.15])


def _make():
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    try:
        codegen.find_compiler()
    except codegen.CompilerNotFound:
        pytest.skip("no C compiler")


@pytest.fixture(scope="session")
def example_output(tmp_path_factory):
    """stdout of the example program (generated, built once per content, run once)."""
    _make()
    gen = tmp_path_factory.mktemp("generated")
    paths = codegen_robot.generate(out=gen)
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in paths)
                            + (EXAMPLE / "main.c").read_bytes()
                            + (EXAMPLE / "Makefile").read_bytes()).hexdigest()[:16]
    cached = codegen.cache_dir() / f"examples_c-{digest}"
    exe = cached / "build" / "closed_loop"
    if not exe.exists():
        cached.mkdir(parents=True, exist_ok=True)
        for p in paths:
            shutil.copyfile(p, cached / p.name)
        proc = subprocess.run(["make", "-C", str(EXAMPLE), f"GEN={cached}",
                               f"BUILD={cached / 'build'}"], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    return exe, out.stdout


def _python_loop():
    """The loop of main.c with symse3.sim: the same state, reference table and parameters."""
    robot = mobile_manipulator()
    n = robot.nq
    q_nominal = sim.PAPER_Q0
    g0 = robot.fk(q_nominal)
    t = np.arange(STEPS + 1) * DT
    poses = np.array([g0 @ se3.exp(tk * XI) for tk in t])
    pack = sim.packing_functions(robot)
    zero = np.zeros(n)
    refs = np.array(pack["reference"].map(STEPS + 1)(
        np.hstack(poses), np.tile(XI[:, None], STEPS + 1), 0, 0, 0, 0))
    lag = np.r_[[BASE_LAG] * 3, np.zeros(6)]
    k_null = np.r_[0.0, 0.0, np.ones(7)]
    limit_parts = pack["limits"](q_nominal)  # the example's limits: the defaults
    p = np.array(pack["parameters"](16 * np.eye(3), 16 * np.eye(3), 8 * np.eye(6), np.ones(n),
                                    k_null, 2 * np.ones(n), q_nominal, zero, zero, lag, zero,
                                    zero, DT, *limit_parts)).ravel()
    default = sim.pack_parameters(robot, sim.Gains(), sim.Disturbances(), DT, q_nominal,
                                  q_nominal, plant_limits=sim.PlantLimits())
    lay = sim.parameter_layout(n)
    for name in list(lay)[13:]:  # the generated defaults are simulate()'s
        assert np.array_equal(p[lay[name][0]], default[lay[name][0]]), name
    x0 = np.concatenate([q_nominal + Q_ERROR, np.zeros(3 * n)])
    run = sim.run_function(robot, "workspace-dynamic", "inertia_diagonal", "zoh", STEPS)
    X, _, E = run(x0, refs, p)
    return np.array(X)[:, -1], np.array(E)


def test_example_matches_the_python_simulation(example_output):
    lines = dict(line.split(" ", 1) for line in example_output[1].strip().splitlines())
    x_c = np.array([float(v) for v in lines["state"].split()])
    x_py, E = _python_loop()
    assert x_c.shape == x_py.shape == (36,)
    assert np.abs(x_c - x_py).max() / (1 + np.abs(x_py).max()) < 1e-10
    assert float(lines["time_per_step_us"]) > 0
    # the loop does its job: the initial error (17 deg, 5.7 cm) is gone after 10 s
    assert E[0, 0] > 0.29 and E[0, -1] < 1e-4 and E[1, -1] < 1e-4
    final = [float(v) for v in lines["pose_error_final"].split()[::2]]
    assert abs(final[1] - E[1, -1]) < 1e-9


@pytest.mark.parametrize("arg", ["1e3", "0", "-5", "10x", "", "99999999999999999999999"])
def test_example_refuses_a_bad_step_count(example_output, arg):
    """``closed_loop 1e3`` used to run 1 step (atol); now anything but a positive integer is a
    usage error (exit 2), and a valid count runs exactly that many steps."""
    exe = example_output[0]
    proc = subprocess.run([str(exe), arg], capture_output=True, text=True)
    assert proc.returncode == 2 and "positive integer" in proc.stderr and proc.stdout == ""
    ok = subprocess.run([str(exe), "7"], capture_output=True, text=True, check=True)
    assert "steps 7 " in ok.stdout


_JOINT = """
  <joint name="j{i}" type="revolute">
    <parent link="l{p}"/><child link="l{i}"/>
    <origin xyz="{x} 0 {z}" rpy="{roll} 0 0"/><axis xyz="{axis}"/>
    <limit lower="-3" upper="3" effort="100" velocity="3"/>
  </joint>
  <link name="l{i}">
    <inertial><origin xyz="0.05 0 0.02"/><mass value="{m}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>
  </link>"""


def _six_dof_arm(tmp_path) -> Path:
    axes = ["0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0"]
    body = "".join(_JOINT.format(i=i + 1, p=i, x=0.1 * (i % 3), z=0.2, roll=0.3 * (i % 2),
                                 axis=a, m=2.0 - 0.25 * i) for i, a in enumerate(axes))
    text = (f'<robot name="six arm">\n  <link name="l0"/>{body}\n'
            '  <joint name="tool_joint" type="fixed"><parent link="l6"/><child link="tool"/>'
            '<origin xyz="0.1 0 0"/></joint>\n  <link name="tool"/>\n</robot>\n')
    path = tmp_path / "six.urdf"
    path.write_text(text)
    return path


def test_generate_for_a_user_urdf_compiles(tmp_path):
    """A user's 6-joint serial URDF: every function is generated and the C compiles."""
    _make()
    paths = codegen_robot.generate(urdf=_six_dof_arm(tmp_path), tip="tool", out=tmp_path / "c")
    header = paths[1].read_text()
    for name in ("six_arm_ws_dynamic_inertia_diagonal", "six_arm_ws_pinv_inertia_diagonal",
                 "six_arm_joint_ctrl", "six_arm_forward_dynamics", "six_arm_inverse_dynamics",
                 "six_arm_sim_workspace_dynamic_inertia_diagonal_zoh", "six_arm_sim_parameters",
                 "se3_exp"):
        assert f"int {name}(" in header, name
    proc = subprocess.run([codegen.find_compiler(), "-O0", "-c", str(paths[0]), "-o",
                           str(tmp_path / "six.o")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_generate_errors_are_one_line(tmp_path):
    arm = _six_dof_arm(tmp_path)
    with pytest.raises(ValueError, match="frame 'hand' is not in the model") as err:
        codegen_robot.generate(urdf=arm, tip="hand", out=tmp_path / "c")
    assert "\n" not in str(err.value)
    floating = arm.read_text().replace("</robot>", """
  <joint name="extra" type="floating"><parent link="l2"/><child link="x"/></joint>
  <link name="x"><inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
</robot>""")
    (tmp_path / "floating.urdf").write_text(floating)
    with pytest.raises(ValueError, match="floating base is not in the scope") as err:
        codegen_robot.generate(urdf=tmp_path / "floating.urdf", tip="tool", out=tmp_path / "c")
    assert "\n" not in str(err.value)
    with pytest.raises(FileNotFoundError, match="URDF file not found"):
        codegen_robot.generate(urdf=tmp_path / "none.urdf", tip="tool", out=tmp_path / "c")
    with pytest.raises(ValueError, match="--tip"):
        codegen_robot.generate(urdf=arm, out=tmp_path / "c")
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(ValueError, match="cannot write to the output folder"):
        codegen_robot.generate(out=blocker / "sub")
    short = arm.read_text().split('<joint name="j4"')[0] + (
        '<joint name="tool_joint" type="fixed"><parent link="l3"/><child link="tool"/>'
        '</joint>\n  <link name="tool"/>\n</robot>\n')
    (tmp_path / "short.urdf").write_text(short)
    with pytest.raises(ValueError, match="at least 6 joints"):
        codegen_robot.generate(urdf=tmp_path / "short.urdf", tip="tool", out=tmp_path / "c")


def test_cli_codegen(tmp_path, capsys):
    assert cli.main(["codegen", "--out", str(tmp_path / "gen")]) == 0
    printed = capsys.readouterr().out.split()
    assert [Path(p).name for p in printed] == ["mobile_manipulator_symse3.c",
                                               "mobile_manipulator_symse3.h"]
    assert all(Path(p).is_file() for p in printed)
    assert cli.main(["codegen", "--urdf", str(_six_dof_arm(tmp_path)), "--tip", "nope",
                     "--out", str(tmp_path / "gen2")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("symse3: error:") and err.count("\n") == 1
