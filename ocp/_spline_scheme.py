"""The building blocks of the acceleration-cost spline's discretisation (paper Section 3.1) on one
interval: the three-point Gauss-Legendre rule, the cubic Hermite basis of the body twist, the
sixth-order Magnus step of ``gdot = g X`` and the pose of a 12-vector.

Shared by the NLP (:mod:`symse3.ocp._spline_nlp`), its stage form (:mod:`symse3.ocp.planner`) and
the evaluation of a solved spline between its nodes (:mod:`symse3.ocp.trajectory`); the public
:func:`magnus6` is documented, and imported, as :func:`symse3.ocp.spline.magnus6`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3 import se3

# Gauss-Legendre nodes and weights on [0, 1] (three points: exact to degree 5).
_C = 0.5 + np.array([-1.0, 0.0, 1.0]) * np.sqrt(15.0) / 10.0
_W = np.array([5.0, 8.0, 5.0]) / 18.0


def _hermite(c):
    """Cubic Hermite basis (h00, h10, h01, h11) and its derivative at tau = c in [0, 1]."""
    c = np.asarray(c, dtype=float)
    H = np.stack([2 * c**3 - 3 * c**2 + 1, c**3 - 2 * c**2 + c, -2 * c**3 + 3 * c**2, c**3 - c**2])
    dH = np.stack([6 * c**2 - 6 * c, 3 * c**2 - 4 * c + 1, -6 * c**2 + 6 * c, 3 * c**2 - 2 * c])
    return H, dH


def _bracket(x, y):
    return se3.ad(x) @ y


def magnus6(h, X1, X2, X3):
    """Sixth-order Magnus step Omega for the body-frame equation ``gdot = g X(t)``.

    X1..X3 are the twists at the Gauss nodes of [t, t + h]; ``g(t + h) = g(t) exp(Omega)`` up to
    O(h^7). The Blanes-Casas-Ros formula is written for ``Ydot = A Y``; for ``gdot = g X`` the
    inverse obeys ``d/dt g^-1 = -X g^-1``, hence ``Omega = -Omega_left(-X)``.
    """
    A1, A2, A3 = -X1, -X2, -X3
    a1 = h * A2
    a2 = np.sqrt(15.0) * h / 3 * (A3 - A1)
    a3 = 10.0 * h / 3 * (A3 - 2 * A2 + A1)
    c1 = _bracket(a1, a2)
    c2 = -_bracket(a1, 2 * a3 + c1) / 60
    return -(a1 + a3 / 12 + _bracket(-20 * a1 - a3 + c1, a2 + c2) / 240)


def _pose12(d):
    """The pose of a 12-vector (column-major rotation, then translation)."""
    return ca.vertcat(ca.horzcat(ca.reshape(d[:9], 3, 3), d[9:12]), ca.DM([[0, 0, 0, 1]]))
