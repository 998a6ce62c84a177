"""C code for a robot's controllers, dynamics and simulator step (``symse3 codegen``).

:func:`generate` writes ONE .c/.h pair (CasADi's code generator, plain C99 with no dependency
but libm) with, for the shipped mobile manipulator or any URDF (the chain from its root to the tip
frame, other joints locked, optionally on a holonomic planar base: ``Robot.from_urdf``):

========================================  =====================================================
``<robot>_ws_dynamic_<weighting>``        workspace controller, dynamic pull-back (Prop. 3,
                                          eqs. 18-21): (q, dq, g_r, X_r, dX_r, K1, K2, KD, w,
                                          k_null, d_null, q_nominal, tau_max, k_limit,
                                          limit_margin, sr_damping, sr_mu0, sr_length) -> (tau,
                                          f_ff, f_pd, phi, tau_unclipped, mu)
``<robot>_ws_pinv_<weighting>``           the same with the pseudoinverse pull-back (eqs. 20-21)
``<robot>_joint_ctrl``                    joint-space controller (eq. 22 + PD):
                                          (q, dq, q_r, dq_r, ddq_r, Kp, Kd, tau_max) -> (tau,
                                          tau_unclipped)
``<robot>_forward_dynamics``              ABA: (q, dq, tau) -> ddq
``<robot>_inverse_dynamics``              RNEA: (q, dq, ddq) -> tau
``<robot>_fk``, ``_jacobian``,            forward kinematics (4x4, column-major), body
``_mass_matrix``, ``_bias``               Jacobian (omega, v), M(q), C(q, dq) dq + g(q)
``<robot>_sim_<controller>_<w>_zoh``      one simulator step (symse3.sim.step_function) for each
                                          controller: (x, ref, p) -> (x_next, y)
``<robot>_sim_parameters``, ``_state``,   assemble the packed p, x, ref of the step from named
``_reference``, ``_limits``               parts, and the default limit parts of p
                                          (symse3.sim.packing_functions)
``se3_exp``                               the SE(3) exponential (6-vector -> 4x4), for building
                                          references
========================================  =====================================================

Every function has CasADi's calling convention ``int f(const double** arg, double** res,
long long* iw, double* w, int mem)`` with ``f_work`` giving the work sizes, ``f_name_in(i)``
the input names; matrices are dense and column-major. ``examples/c`` is a complete closed loop.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import casadi as ca

from symse3 import codegen, control, se3, sim

__all__ = ["generate", "functions_for"]

#: The pseudoinverse weighting of the generated controllers and simulator steps.
WEIGHTING = "inertia_diagonal"


def _robot(urdf, tip, locked=None, base=None, armature=None, gravity=None, mjcf=None):
    from symse3.robot import URDF_PATH, Robot, mobile_manipulator, parameters

    options = {"locked": locked, "armature": armature}
    if gravity is not None:
        options["gravity"] = gravity
    if urdf is not None and mjcf is not None:
        raise ValueError("give a URDF or an MJCF file, not both")
    if urdf is None and mjcf is None:
        if base is not None:
            raise ValueError("base: the shipped mobile manipulator has its holonomic base "
                             "already (base_x, base_y, base_yaw); use base with --urdf")
        if tip in (None, parameters.TIP_FRAME) and locked is None and armature is None:
            return mobile_manipulator(**({} if gravity is None else {"gravity": gravity}))
        if armature is None:
            options["armature"] = dict(zip(parameters.JOINT_NAMES, parameters.ARMATURE,
                                           strict=True))
        return Robot.from_urdf(URDF_PATH, tip or parameters.TIP_FRAME, **options)
    kind = "--urdf" if mjcf is None else "--mjcf"
    if tip is None:
        raise ValueError(f"--tip: the end-effector frame is required with {kind}")
    if urdf is not None and not Path(urdf).is_file():
        raise FileNotFoundError(f"URDF file not found: {Path(urdf)}")
    load = Robot.from_urdf if mjcf is None else Robot.from_mjcf
    try:
        return load(Path(urdf if mjcf is None else mjcf), tip, base=base, **options)
    except ValueError as err:  # keep the CLI's message on one line
        raise ValueError(" ".join(str(err).split())) from None


def functions_for(robot) -> list[ca.Function]:
    """The casadi.Functions that :func:`generate` writes for ``robot`` (module docstring)."""
    if robot.nq < 6:
        raise ValueError(f"{robot.name}: the workspace controller needs at least 6 joints (a "
                         f"6 x n Jacobian of full row rank); this chain has {robot.nq} free "
                         f"joints ({', '.join(robot.joint_names)}): choose a tip further out, "
                         "unlock joints, or add a planar base")
    fns = [control.workspace_controller(robot, "dynamic", WEIGHTING),
           control.workspace_controller(robot, "pinv", WEIGHTING),
           control.joint_controller(robot)]
    fns += [robot.function(name) for name in ("forward_dynamics", "inverse_dynamics", "fk",
                                              "jacobian", "mass_matrix", "bias")]
    fns += [sim.step_function(robot, c, WEIGHTING, "zoh") for c in sim.CONTROLLERS]
    fns += list(sim.packing_functions(robot).values())
    fns.append(se3.exp.function())
    return fns


def _writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".symse3-write-test")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ValueError(f"cannot write to the output folder {out}: "
                         f"{err.strerror or err}") from None


def generate(urdf=None, tip=None, out=Path("generated"), *, locked=None, base=None,
             armature=None, gravity=None, mjcf=None) -> list[Path]:
    """Write the C code of the controllers, dynamics and simulator step of a robot.

    ``urdf=None`` and ``mjcf=None``: the shipped mobile manipulator (``tip`` optional: another
    frame of it as the end effector); else a URDF (or an MJCF file or MuJoCo Menagerie folder,
    ``mjcf``) and its end-effector frame ``tip``. ``locked`` (dict joint -> value), ``base``
    (None or "planar"), ``armature`` (per free joint) and ``gravity`` are those of
    :meth:`symse3.robot.Robot.from_urdf` (:meth:`~symse3.robot.Robot.from_mjcf`). Writes
    ``<robot>_symse3.c`` and ``<robot>_symse3.h`` into ``out`` (created if needed) and returns
    their paths. Raises
    FileNotFoundError for a missing URDF and ValueError (one line) for a URDF that cannot be
    modelled, an unknown frame, fewer than 6 free joints, or an output folder that cannot be
    written.

    >>> import tempfile
    >>> paths = generate(out=Path(tempfile.mkdtemp()))
    >>> [p.name for p in paths]
    ['mobile_manipulator_symse3.c', 'mobile_manipulator_symse3.h']
    """
    out = Path(out)
    robot = _robot(urdf, tip, locked, base, armature, gravity, mjcf)
    functions = functions_for(robot)
    _writable(out)
    name = f"{robot.name}_symse3"
    try:
        return list(codegen.generate(functions, name, out))
    except RuntimeError as err:
        raise ValueError(f"cannot write the C files into {out}: "
                         f"{' '.join(str(err).split())[:200]}") from None
