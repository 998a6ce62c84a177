"""The ``symse3`` command line as a new user meets it: complete help, one-line errors.

Each error a user can fix ends with exactly one line ``symse3: error: ...`` on stderr and exit
code 2, never a traceback. The commands run in a subprocess (``python -m symse3.cli``, the same
``main`` as the console script) in a temporary folder.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

_ARM = """<?xml version="1.0"?>
<robot name="branchy">
  <link name="root"/>
  {joints}
</robot>
"""


def _joint(name, parent, child, axis="0 0 1", xyz="0.2 0 0"):
    return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
            '<limit lower="-2" upper="2" effort="10" velocity="2"/></joint>'
            f'<link name="{child}"><inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" '
            'ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')


def _serial_urdf(n=6) -> str:
    axes = ["0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0"]
    joints = [_joint(f"j{i}", "root" if i == 0 else f"l{i - 1}", f"l{i}", axes[i % 6])
              for i in range(n)]
    return _ARM.format(joints="\n  ".join(joints)).replace("branchy", "serial")


def _branching_urdf() -> str:
    joints = [_joint("a1", "root", "a_link"), _joint("a2", "a_link", "tip"),
              _joint("b1", "root", "b_link")]  # a second chain from the root
    return _ARM.format(joints="\n  ".join(joints))


def symse3(*args, cwd, env=None):
    environment = {k: v for k, v in os.environ.items() if k != "SYMSE3_DEBUG"}
    environment.update({"PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg", **(env or {})})
    return subprocess.run([sys.executable, "-m", "symse3.cli", *args], cwd=cwd,
                          env=environment, capture_output=True, text=True, timeout=300)


def assert_one_line_error(proc, *fragments):
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("symse3: error: "), proc.stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])


# --- help -------------------------------------------------------------------------------------

@pytest.mark.parametrize("command", [[], ["reproduce"], ["bench"], ["codegen"]],
                         ids=["symse3", "reproduce", "bench", "codegen"])
def test_help_is_complete_with_examples(command, tmp_path):
    proc = symse3(*command, "--help", cwd=tmp_path)
    assert proc.returncode == 0 and not proc.stderr
    text = proc.stdout
    assert "examples:" in text and text.count("symse3 ") >= 3
    expected = {"": ["reproduce", "bench", "codegen", "SYMSE3_DEBUG"],
                "reproduce": ["--out", "--only", "--quick", "--quiet", "report", "fig02_aligned",
                              "C compiler"],
                "bench": ["--only", "se3", "docs/benchmarks.md"],
                "codegen": ["--urdf", "--tip", "--out", "_symse3.c", "--lock", "--base planar",
                            "--armature", "--gravity", "locked"]}
    for word in expected[command[0] if command else ""]:
        assert word in text, word


def test_version_is_the_package_version(tmp_path):
    import symse3 as package

    proc = symse3("--version", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout.strip() == f"symse3 {package.__version__}"
    pyproject = (ROOT / "pyproject.toml").read_text()
    assert 'version = { attr = "symse3.__version__" }' in pyproject  # one source of the version


def test_no_command_is_a_usage_error(tmp_path):
    proc = symse3(cwd=tmp_path)
    assert proc.returncode == 2 and "usage: symse3" in proc.stderr
    assert "Traceback" not in proc.stderr


# --- reproduce ---------------------------------------------------------------------------------

def test_unknown_step(tmp_path):
    proc = symse3("reproduce", "--only", "fig99", "--out", "r", cwd=tmp_path)
    assert_one_line_error(proc, "unknown step", "fig99", "fig02_aligned")


@pytest.mark.parametrize("how", ["CC", "PATH"])
def test_no_c_compiler(how, tmp_path):
    env = {"CC": "/nonexistent/cc"} if how == "CC" else {"CC": "", "PATH": str(tmp_path)}
    proc = symse3("reproduce", "--only", "fig02", "--out", "r", cwd=tmp_path, env=env)
    assert_one_line_error(proc, "C compiler", "install")
    proc = symse3("bench", "--only", "se3", cwd=tmp_path, env=env)
    assert_one_line_error(proc, "C compiler")


def test_output_folder_that_cannot_be_written(tmp_path):
    # Tests run as root, for whom chmod does not stop writing: a folder under a regular FILE
    # cannot be created by anyone.
    (tmp_path / "a_file").write_text("not a folder")
    proc = symse3("reproduce", "--only", "fig02", "--out", "a_file/sub", cwd=tmp_path)
    assert_one_line_error(proc, "cannot write to the output folder", "a_file/sub")
    proc = symse3("codegen", "--out", "a_file/sub", cwd=tmp_path)
    assert_one_line_error(proc, "cannot write to the output folder")


def test_quiet_reproduce_prints_nothing_and_writes_the_report(tmp_path):
    proc = symse3("reproduce", "--only", "fig02", "study_ocp", "--quick", "--quiet", "--out",
                  "r", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "", proc.stdout
    assert "ocp study" not in proc.stderr and "it/s" not in proc.stderr, proc.stderr
    assert "%|" not in proc.stderr, proc.stderr  # no tqdm bar, neither ours nor a step's
    report = (tmp_path / "r" / "report.md").read_text()
    assert "fig02_aligned" in report and "study_ocp" in report
    assert (tmp_path / "r" / "report.html").is_file()
    assert (tmp_path / "r" / "study_ocp.csv").is_file()


# --- bench ---------------------------------------------------------------------------------------

def test_unknown_benchmark(tmp_path):
    proc = symse3("bench", "--only", "nosuchbench", cwd=tmp_path)
    assert_one_line_error(proc, "unknown benchmark", "se3")


# --- codegen -------------------------------------------------------------------------------------

def test_codegen_for_a_users_serial_urdf(tmp_path):
    (tmp_path / "arm.urdf").write_text(_serial_urdf())
    proc = symse3("codegen", "--urdf", "arm.urdf", "--tip", "l5", "--out", "gen", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["gen/serial_symse3.c", "gen/serial_symse3.h"]
    header = (tmp_path / "gen" / "serial_symse3.h").read_text()
    for name in ("serial_ws_dynamic_inertia_diagonal(", "serial_joint_ctrl(",
                 "serial_forward_dynamics(", "serial_ws_dynamic_inertia_diagonal_work("):
        assert name in header, name


def test_codegen_for_an_mjcf_arm(tmp_path):
    """``--mjcf``: an MJCF file's chain (here six hinges, on a planar base), and clear errors."""
    links = "".join(f'<body name="b{k}" pos="0.2 0 0"><joint name="h{k}" axis="{axis}"/>'
                    '<geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="1"/>'
                    for k, axis in enumerate(("0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0",
                                              "1 0 0")))
    xml = f'<mujoco><worldbody>{links}<site name="tool"/>{"</body>" * 6}</worldbody></mujoco>'
    (tmp_path / "arm.xml").write_text(xml)
    proc = symse3("codegen", "--mjcf", "arm.xml", "--tip", "tool", "--base", "planar", "--out",
                  "gen", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["gen/arm_symse3.c", "gen/arm_symse3.h"]
    assert "arm_ws_dynamic_inertia_diagonal(" in (tmp_path / "gen" / "arm_symse3.h").read_text()
    proc = symse3("codegen", "--mjcf", "arm.xml", "--out", "gen", cwd=tmp_path)
    assert_one_line_error(proc, "--tip FRAME is required")
    proc = symse3("codegen", "--mjcf", "arm.xml", "--urdf", "x.urdf", "--tip", "tool",
                  cwd=tmp_path)
    assert_one_line_error(proc, "not both")


def test_codegen_for_a_tree_on_a_planar_base_with_locks_armature_gravity(tmp_path):
    """The tree's chain to 'tip' (2 joints, 'b1' locked) on a planar base: 5 joints, too few for
    the workspace controller; with the 6-joint chain of a serial arm on the base it works."""
    (tmp_path / "branchy.urdf").write_text(_branching_urdf())
    proc = symse3("codegen", "--urdf", "branchy.urdf", "--tip", "tip", "--lock", "b1=0.5",
                  "--base", "planar", "--out", "gen", cwd=tmp_path)
    assert_one_line_error(proc, "at least 6 joints", "base_x, base_y, base_yaw, a1, a2")
    (tmp_path / "arm.urdf").write_text(_serial_urdf())
    proc = symse3("codegen", "--urdf", "arm.urdf", "--tip", "l5", "--lock", "j5=0.1",
                  "--base", "planar", "--armature", "0,0,0,0.1,0.1,0.1,0.05,0.05",
                  "--gravity", "0,0,-9.8", "--out", "gen", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    header = (tmp_path / "gen" / "serial_symse3.h").read_text()
    assert "serial_ws_dynamic_inertia_diagonal(" in header
    for bad, fragment in ((["--lock", "j5"], "JOINT=VALUE"), (["--lock", "j5=x"], "--lock j5"),
                          (["--gravity", "0,0"], "--gravity: expected 3"),
                          (["--armature", "1,2"], "armature: expected 9"),
                          (["--lock", "j9=0"], "'j9' is not a joint of the URDF")):
        proc = symse3("codegen", "--urdf", "arm.urdf", "--tip", "l5", "--base", "planar", *bad,
                      "--out", "gen", cwd=tmp_path)
        assert_one_line_error(proc, fragment)


def test_urdf_that_cannot_be_modelled(tmp_path):
    loop = _serial_urdf().replace("</robot>", _joint("loop", "l3", "l1") + "</robot>")
    (tmp_path / "loop.urdf").write_text(loop)
    proc = symse3("codegen", "--urdf", "loop.urdf", "--tip", "l5", "--out", "gen", cwd=tmp_path)
    assert_one_line_error(proc, "closed kinematic loop at link 'l1'")


def test_unknown_frame_name(tmp_path):
    (tmp_path / "arm.urdf").write_text(_serial_urdf())
    proc = symse3("codegen", "--urdf", "arm.urdf", "--tip", "gripper", "--out", "gen",
                  cwd=tmp_path)
    assert_one_line_error(proc, "gripper")
    proc = symse3("codegen", "--tip", "gripper", "--out", "gen", cwd=tmp_path)  # shipped robot
    assert_one_line_error(proc, "gripper")


def test_missing_urdf_and_missing_tip(tmp_path):
    proc = symse3("codegen", "--urdf", "nowhere.urdf", "--tip", "tool0", cwd=tmp_path)
    assert_one_line_error(proc, "nowhere.urdf")
    (tmp_path / "arm.urdf").write_text(_serial_urdf())
    proc = symse3("codegen", "--urdf", "arm.urdf", cwd=tmp_path)
    assert_one_line_error(proc, "--tip")


def test_too_few_joints_for_the_workspace_controller(tmp_path):
    (tmp_path / "arm.urdf").write_text(_serial_urdf(3))
    proc = symse3("codegen", "--urdf", "arm.urdf", "--tip", "l2", "--out", "gen", cwd=tmp_path)
    assert_one_line_error(proc, "6 joints")


def test_debug_variable_shows_the_traceback(tmp_path):
    proc = symse3("codegen", "--urdf", "nowhere.urdf", "--tip", "t", cwd=tmp_path,
                  env={"SYMSE3_DEBUG": "1"})
    assert proc.returncode != 0 and "Traceback" in proc.stderr
