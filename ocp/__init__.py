"""Optimal control problems on SE(3): the acceleration-cost spline (paper Section 3.1, Theorem 1)
and the study that compares it with the closed-form De Casteljau curves (Section 3.2).

* :func:`solve_spline`, :func:`solve_spline_through`: the minimiser of
  ``J = int <nabla_gammadot gammadot, nabla_gammadot gammadot>_M dt`` between two poses, or through
  waypoints (a C^2 spline), by CasADi + IPOPT on a Lie-group discretisation of order 6;
* :func:`acceleration_cost`: J of any curve (e.g. a De Casteljau curve) by quadrature;
* :mod:`symse3.ocp.study`: the comparison study (``symse3.ocp.study.run``).

Theory, accuracy and timings: docs/ocp.md.
"""

from symse3.ocp import study
from symse3.ocp.cost import acceleration_cost
from symse3.ocp.spline import SolveError, SplineResult, solve_spline, solve_spline_through

__all__ = ["solve_spline", "solve_spline_through", "acceleration_cost", "SplineResult",
           "SolveError", "study"]
