"""The workspace controller of the paper and its pull-back to a robot's joints.

* :mod:`symse3.control.workspace`: the controller of Proposition 3 (Section 4.1) on
  (SE(3), M = I): the group error (eqs. 15-16), the error function (eq. 17), the feedforward
  and feedback wrenches (eqs. 18-19) and the Lyapunov function;
* :mod:`symse3.control.pullback`: the weighted pseudoinverse, the pull-backs of a wrench to
  joint accelerations (eqs. 20-21, and the dynamically consistent one), the null-space term;
* :mod:`symse3.control.robot`: the controllers on a robot as one ``casadi.Function`` each (the
  workspace controller with the limit handling of :mod:`symse3.limits`; the joint-space
  controller of eq. 22 plus PD), and their numeric front doors.

Everything is importable from ``symse3.control`` itself. docs/control.md has the derivations and
the places where the printed paper differs.
"""

from symse3.control.pullback import (
    PULLBACKS,
    WEIGHTINGS,
    null_space_projector,
    null_space_term,
    pullback_dynamic,
    pullback_pseudoinverse,
    weighted_pseudoinverse,
)
from symse3.control.robot import (
    JOINT_INPUTS,
    WORKSPACE_INPUTS,
    WORKSPACE_OUTPUTS,
    joint_controller,
    joint_torque,
    joint_torque_expression,
    joint_weights,
    workspace_controller,
    workspace_torque,
    workspace_torque_expressions,
)
from symse3.control.robot import _vector as _vector  # used by symse3.sim
from symse3.control.workspace import _error_function as _error_function  # used by symse3.sim
from symse3.control.workspace import (
    check_gains,
    error_function,
    group_error,
    lyapunov_function,
    phi_gradient,
    transported_reference,
    velocity_error,
    workspace_feedback,
    workspace_feedforward,
    workspace_wrench,
)
from symse3.limits import Limits

__all__ = ["check_gains", "group_error", "transported_reference", "velocity_error",
           "error_function", "phi_gradient", "workspace_feedforward", "workspace_feedback",
           "workspace_wrench", "lyapunov_function", "WEIGHTINGS", "PULLBACKS",
           "weighted_pseudoinverse", "null_space_projector", "pullback_pseudoinverse",
           "pullback_dynamic", "null_space_term", "joint_weights", "workspace_torque_expressions",
           "workspace_controller", "workspace_torque", "joint_torque_expression",
           "joint_controller", "joint_torque", "Limits", "WORKSPACE_INPUTS", "WORKSPACE_OUTPUTS",
           "JOINT_INPUTS"]
