"""Optimal control problems on SE(3) and for the robot: the acceleration-cost spline (paper
Section 3.1, Theorem 1), the acceleration-cost motion of the robot within its limits, their
fast re-solves, and the studies that compare them with the closed-form De Casteljau curves
(Section 3.2).

* :func:`solve_spline`, :func:`solve_spline_through`: the minimiser of
  ``J = int <nabla_gammadot gammadot, nabla_gammadot gammadot>_M dt`` between two poses, or through
  waypoints (a C^2 spline), by CasADi + IPOPT on a Lie-group discretisation of order 6;
* :func:`acceleration_cost`: J of any curve (e.g. a De Casteljau curve) by quadrature;
* :func:`solve_robot_motion`: the joint trajectory whose end-effector curve minimises J, within
  the joint position, velocity and torque limits (IPOPT);
* :class:`Planner`, :class:`RobotPlanner`: the same problems re-solved in milliseconds from the
  previous solution (Riccati recursions in generated C);
* :mod:`symse3.ocp.study`, :mod:`symse3.ocp.robot_study`: the comparison studies;
  :mod:`symse3.ocp.receding`: the receding-horizon loop (plan, workspace controller, generated
  plant).

Theory, accuracy and timings: docs/ocp.md.
"""

from symse3.ocp import riccati, study
from symse3.ocp.cost import acceleration_cost
from symse3.ocp.planner import Planner
from symse3.ocp.robot import RobotMotion, solve_robot_motion
from symse3.ocp.robot_planner import RobotPlanner
from symse3.ocp.spline import SolveError, SplineResult, solve_spline, solve_spline_through
from symse3.ocp.trajectory import JointTrajectory, SplineCurve

__all__ = ["solve_spline", "solve_spline_through", "acceleration_cost", "SplineResult",
           "SolveError", "study", "solve_robot_motion", "RobotMotion", "Planner", "RobotPlanner",
           "JointTrajectory", "SplineCurve", "riccati"]
