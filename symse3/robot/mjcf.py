"""MJCF export: the same robot as a MuJoCo model, to check our closed loop against another plant.

:func:`to_mjcf` writes, for any :class:`~symse3.robot.Robot`, one MuJoCo body per moving joint
with the chain's placements, joint axes, masses, centres of mass and rotational inertias (about
the centre of mass, ``fullinertia``), the armature, the joint limits (``range``), and one motor
per joint with the effort limits as its force range; gravity, the RK4 integrator and the time
step in ``<option>``; the tip frame as a site named after it. Nothing is rounded (floats are
written with ``repr``), no geometry is added (contacts are off) and MuJoCo's inertia balancing is
off, so MuJoCo refuses a non-physical inertia instead of changing it.

Two MuJoCo rules shape the model:

* A moving body needs a positive mass and inertia. A joint whose body has none (the base's x and
  y carriages of the mobile manipulator) is folded into the next body as one more joint of it:
  MuJoCo applies the joints of a body in order, each about an axis and anchor fixed in the body,
  so the composition ``P1 J1(q1) P2 J2(q2)`` is written as ``B (Q1^-1 J1 Q1) J2`` with
  ``B = P1 P2`` and ``Q1 = P2``: the same kinematics exactly.
* An inertia must be a rigid body's (positive, triangle inequality): a body with mass but no
  inertia, or inertia but no mass, is refused with a ValueError (docs/robot.md, the Puma's link
  inertias).

``simulate(..., plant="mujoco")`` (symse3.sim.mujoco_plant) builds its model here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from symse3 import limits as limit_models

__all__ = ["to_mjcf"]


def _f(x) -> str:
    return " ".join(repr(float(v)) if v != 0 else "0" for v in np.ravel(x))


def _frame(g: np.ndarray) -> str:
    """pos and xyaxes (the first two columns of the rotation) of a 4x4 placement."""
    out = f'pos="{_f(g[:3, 3])}"'
    if not np.array_equal(g[:3, :3], np.eye(3)):
        out += f' xyaxes="{_f(g[:3, 0])} {_f(g[:3, 1])}"'
    return out




#: MuJoCo's mjMINVAL: the smallest mass and principal moment it accepts on a moving body
MJ_MINVAL = 1e-15


def _defect(m, eig) -> str:
    if m <= MJ_MINVAL:
        return "no mass"
    return (f"a principal moment below MuJoCo's {MJ_MINVAL:g}" if eig.min() <= MJ_MINVAL
            else "violates the triangle inequality")


def _inertial(joint) -> str:
    """The body's mass, COM and rotational inertia about the COM (joint frame), checked."""
    m, c = joint.mass, np.asarray(joint.com, dtype=float)
    I_com = joint.inertia[:3, :3] - m * (c @ c * np.eye(3) - np.outer(c, c))
    I_com = 0.5 * (I_com + I_com.T)
    eig = np.linalg.eigvalsh(I_com)
    tol = 1e-12 * max(1.0, eig.max())
    tri = eig.sum() - 2 * eig.max()  # a + b - c for the largest principal moment c
    if m <= MJ_MINVAL or eig.min() <= MJ_MINVAL or tri < -tol:
        raise ValueError(
            f"{joint.name}: MuJoCo needs a rigid body's mass and inertia on every moving body; "
            f"this one has mass {m} and principal moments {eig.round(12).tolist()} "
            f"({_defect(m, eig)}); correct the model (docs/robot.md)")
    full = (I_com[0, 0], I_com[1, 1], I_com[2, 2], I_com[0, 1], I_com[0, 2], I_com[1, 2])
    return f'<inertial pos="{_f(c)}" mass="{_f(m)}" fullinertia="{_f(full)}"/>'


def _massless(joint) -> bool:
    return joint.mass == 0 and not np.any(joint.inertia)


def _groups(chain) -> list[list[int]]:
    """Joint indices per MuJoCo body: each massless joint body joins the next one."""
    groups, pending = [], []
    for i, joint in enumerate(chain.joints):
        pending.append(i)
        if not _massless(joint):
            groups.append(pending)
            pending = []
    if pending:
        raise ValueError(f"{chain.joints[pending[-1]].name}: the last moving body has no mass "
                         "or inertia; MuJoCo cannot simulate it")
    return groups


def _joint(robot, i, Q, limited, tc) -> str:
    j = robot.chain.joints[i]
    R, t = Q[:3, :3], Q[:3, 3]
    attrs = [f'name="{j.name}"', f'type="{"hinge" if j.kind == "revolute" else "slide"}"',
             f'axis="{_f(R.T @ j.axis)}"', f'armature="{_f(j.armature)}"']
    if j.damping:
        attrs.append(f'damping="{_f(j.damping)}"')
    if j.friction:
        attrs.append(f'frictionloss="{_f(j.friction)}"')
    if np.any(t != 0):
        attrs.append(f'pos="{_f(-R.T @ t)}"')
    lo, hi = robot.lower[i], robot.upper[i]
    if limited and np.isfinite(lo) and np.isfinite(hi):
        attrs += ['limited="true"', f'range="{_f([lo, hi])}"', f'solreflimit="{_f([tc, 1.0])}"']
    else:
        attrs.append('limited="false"')
    return f"<joint {' '.join(attrs)}/>"


def _actuators(robot, saturation, lag) -> list[str]:
    effort = limit_models.effort_limits(robot)
    lines = []
    for i, j in enumerate(robot.chain.joints):
        attrs = [f'name="{j.name}_motor"', f'joint="{j.name}"', 'gainprm="1"',
                 'biastype="none"', 'ctrllimited="false"']
        if saturation and np.isfinite(effort[i]):
            attrs += ['forcelimited="true"', f'forcerange="{_f([-effort[i], effort[i]])}"']
        else:
            attrs.append('forcelimited="false"')
        if lag is not None and lag[i] > 0:
            attrs += ['dyntype="filter"', f'dynprm="{_f(lag[i])}"']
        else:
            attrs.append('dyntype="none"')
        lines.append(f"    <general {' '.join(attrs)}/>")
    return lines


def to_mjcf(robot, path=None, *, limits: bool = True, saturation: bool | None = None,
            actuator_lag=None, timestep: float = 1e-3,
            stop_time_constant: float = limit_models.STOP_TIME_CONSTANT):
    """The MJCF model of ``robot`` (module docstring). Contacts are off and no geometry is
    written; joint damping and Coulomb friction are written as ``damping`` and
    ``frictionloss``.

    Parameters
    ----------
    robot : symse3.robot.Robot
    path : str or Path, optional
        Where to write the model; None: return it as a string.
    limits : bool
        The joints' ranges as MuJoCo joint limits (soft constraints of time constant
        ``stop_time_constant``, critically damped).
    saturation : bool, optional
        The effort limits as the motors' force ranges; default ``limits``.
    actuator_lag : (n,) array, optional
        Per joint, the time constant of a first-order lag of the actuator (MuJoCo's ``filter``
        dynamics, 0: none; the base lag of symse3.sim.Disturbances).
    timestep : float
        The step of the RK4 integrator (s).
    stop_time_constant : float
        The joint limits' time constant (s).

    Returns
    -------
    str or Path
        The MJCF text, or ``path``.

    Raises
    ------
    ValueError
        A body MuJoCo cannot accept (a massless last link, a mass without inertia, a
        principal moment at or below MuJoCo's 1e-15, a non-physical inertia), named by its
        joint, or a tip frame on a folded joint; bad arguments.

    Examples
    --------

    >>> from symse3.robot import mobile_manipulator
    >>> text = to_mjcf(mobile_manipulator())
    >>> text.count("<joint "), text.count("<general ")
    (9, 9)
    """
    chain = robot.chain
    saturation = limits if saturation is None else saturation
    if not (np.isfinite(timestep) and timestep > 0):
        raise ValueError(f"timestep: expected a positive step in s, got {timestep!r}")
    lag = None if actuator_lag is None else np.asarray(actuator_lag, dtype=float).reshape(-1)
    if lag is not None and (lag.shape != (robot.nq,) or np.any(~np.isfinite(lag)) or
                            np.any(lag < 0)):
        raise ValueError(f"actuator_lag: expected {robot.nq} time constants >= 0, got "
                         f"{actuator_lag!r}")
    groups = _groups(chain)
    body_of_tip = next((g for g in groups if chain.tip_joint in g), None)
    if chain.tip_joint >= 0 and body_of_tip[-1] != chain.tip_joint:
        raise ValueError(f"{robot.tip_frame}: the tip frame hangs on a massless joint body that "
                         "is folded into its child; MuJoCo cannot place it")
    lines = [f'<mujoco model="{robot.name}">',
             '  <compiler angle="radian" autolimits="false" inertiafromgeom="false" '
             'balanceinertia="false" boundmass="0" boundinertia="0"/>',
             f'  <option timestep="{_f(timestep)}" integrator="RK4" '
             f'gravity="{_f(robot.gravity_vector)}">',
             '    <flag contact="disable"/>', "  </option>", "  <worldbody>"]
    site = f'<site name="{robot.tip_frame}" {_frame(chain.tip_placement)}/>'
    if chain.tip_joint < 0:
        lines.append(f"    {site}")
    depth = 2
    for group in groups:
        B = np.eye(4)
        for i in group:
            B = B @ chain.joints[i].placement
        ind = "  " * depth
        lines.append(f'{ind}<body name="{chain.joints[group[-1]].name}_body" {_frame(B)}>')
        Q = np.eye(4)
        joints = []
        for i in reversed(group):  # Q_i = P_{i+1} ... P_last
            joints.append(f"{ind}  {_joint(robot, i, Q, limits, stop_time_constant)}")
            Q = chain.joints[i].placement @ Q
        lines += list(reversed(joints))
        lines.append(f"{ind}  {_inertial(chain.joints[group[-1]])}")
        if chain.tip_joint == group[-1]:
            lines.append(f"{ind}  {site}")
        depth += 1
    for d in range(depth - 1, 1, -1):
        lines.append("  " * d + "</body>")
    lines += ["  </worldbody>", "  <actuator>", *_actuators(robot, saturation, lag),
              "  </actuator>", "</mujoco>"]
    text = "\n".join(lines) + "\n"
    if path is None:
        return text
    path = Path(path)
    path.write_text(text)
    return path
