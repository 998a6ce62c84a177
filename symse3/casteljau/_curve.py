"""The :class:`Curve` of :func:`symse3.casteljau.cubic` and :func:`symse3.casteljau.spline`.

A curve is one CasADi expression in t: symbolic times give expressions, numeric times one batch
of the generated C of the per-structure segment evaluator (``symse3.casteljau._expr``).
``_checked_times`` is the check of numeric times shared with the sampled curves
(``symse3.casteljau._sampled``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from symse3 import _numeric
from symse3._checks import is_symbolic
from symse3.casteljau._expr import _numeric_evaluator

# Relative tolerance on the time domain for numeric evaluation.
_DOMAIN_TOL = 1e-12


def _checked_times(t, lo: float, hi: float, what: str) -> np.ndarray:
    """t as a float array within [lo, hi] (up to a relative rounding tolerance); ValueError
    for non-numbers, non-finite times or times outside."""
    try:
        ts = np.asarray(t, dtype=float)
    except (TypeError, ValueError) as err:
        raise ValueError(f"t: expected a float or an array of times, got {t!r}") from err
    if not np.all(np.isfinite(ts)):
        raise ValueError(f"t: expected finite times, got {t!r}")
    tol = _DOMAIN_TOL * max(1.0, abs(lo), abs(hi))
    if ts.size and (ts.min() < lo - tol or ts.max() > hi + tol):
        raise ValueError(f"t: the {what} is defined on [{lo}, {hi}], got times in "
                         f"[{ts.min()}, {ts.max()}]")
    return ts


_OUTPUTS = ("pose", "twist", "acceleration")


class Curve:
    """A curve t -> g(t) in SE(3) on [t0, t0 + T], given by one CasADi expression in t.

    ``pose(t)``, ``twist(t)`` (body twist ``g^-1 dg/dt``) and ``acceleration(t)`` (its time
    derivative) accept a float (-> (4, 4) / (6,)), an array of times of any shape (-> that shape
    followed by (4, 4) / (6,), one call of generated C) or a CasADi symbol (-> expression).
    ``function`` is ``Function('curve', [t, *params], [pose, twist, acceleration])``;
    ``params`` are the free symbols of symbolic boundary data (empty for numeric data).

    For numeric data the curve keeps its segments (start times, durations, control vectors) and
    evaluates the cached per-structure segment Function on them (no symbolic work per curve).
    The result at a time depends on nothing else: not on the other times of the call, not on
    earlier calls, not on the thread.
    Made by :func:`cubic` and :func:`spline`, not by hand.

    Attributes
    ----------
    structure : str
        ``"screw"`` or ``"double_geodesic"``.
    t0, T : float
        Start time and duration (s): the curve is defined on ``[t0, t0 + T]``.
    params : list of casadi symbols
        The free symbols of symbolic boundary data.

    Examples
    --------
    >>> from symse3.casteljau import cubic
    >>> c = cubic(np.eye(4), np.zeros(6), np.eye(4), np.zeros(6), "double_geodesic")
    >>> c, c.pose(0.5).shape, c.twist([0.0, 0.5]).shape
    (Curve('double_geodesic', t in [0.0, 1.0]), (4, 4), (2, 6))
    """

    def __init__(self, structure: str, t0: float, T: float, build, params=(), segments=None):
        self.structure = structure
        self.t0 = t0
        self.T = T
        self._build = build  # t (SX or MX symbol/expression) -> (pose, twist, acceleration)
        self.params = list(params)
        self._segments = segments  # (starts (m,), durations (m,), ctrl (nctrl, m)) or None
        self._function = None

    @property
    def function(self) -> ca.Function:
        """``Function('curve', [t, *params], [pose, twist, acceleration])``, built once.

        Returns
        -------
        casadi.Function
            ``t`` (1x1) and the params in; ``pose`` (4x4), ``twist``, ``acceleration`` (6x1,
            (omega, v)) out: for ``map``, derivatives or code generation.
        """
        if self._function is None:
            sym = ca.MX if any(isinstance(p, ca.MX) for p in self.params) else ca.SX
            t = sym.sym("t")
            self._function = ca.Function(
                "curve", [t, *self.params], list(self._build(t)),
                ["t"] + [f"p{i}" for i in range(len(self.params))], list(_OUTPUTS))
        return self._function

    def __repr__(self) -> str:
        return f"Curve({self.structure!r}, t in [{self.t0}, {self.t0 + self.T}])"

    def evaluate(self, t):
        """``(pose, twist, acceleration)`` at numeric times t from one evaluation:
        ``(4, 4), (6,), (6,)`` for a float, ``(..., 4, 4), (..., 6), (..., 6)`` for an array of
        times of shape ``(...)``: one call of generated C for all of them (symse3._numeric).

        Parameters
        ----------
        t : float or array_like of any shape
            Times in ``[t0, t0 + T]`` (s).

        Returns
        -------
        tuple of ndarray
            Pose, body twist (omega, v) (rad/s, m/s) and its time derivative.

        Raises
        ------
        ValueError
            Symbolic boundary data, times that are not finite or outside the domain, or a
            non-finite value.

        Examples
        --------
        >>> from symse3 import se3
        >>> from symse3.casteljau import cubic
        >>> c = cubic(np.eye(4), np.zeros(6), se3.exp([0, 0, 1, 1, 0, 0]), np.zeros(6), "screw")
        >>> g, X, A = c.evaluate([0.0, 0.5, 1.0])
        >>> g.shape, X.shape, A.shape
        ((3, 4, 4), (3, 6), (3, 6))
        """
        if self.params:
            raise ValueError("the boundary data of this curve are symbolic: evaluate it at a "
                             "symbol t, or call curve.function with values for curve.params")
        ts = _checked_times(t, self.t0, self.t0 + self.T, "curve")
        tt = ts.reshape(-1)
        n = tt.size
        starts, durations, ctrl = self._segments
        k = np.clip(np.searchsorted(starts, tt, side="right") - 1, 0, starts.size - 1)
        # one batch of generated C (the per-structure segment evaluator), any number of times
        pose, twist, acc = _numeric.batch_backend(_numeric_evaluator(self.structure)).evaluate(
            n, [tt, starts[k], durations[k], np.ascontiguousarray(ctrl[:, k].T)],
            [1, 1, 1, ctrl.shape[0]])
        if not (np.isfinite(pose.sum()) and np.isfinite(twist.sum()) and np.isfinite(acc.sum())):
            raise ValueError("non-finite value (a leg of the control polygon reached a rotation "
                             "of pi)")
        return (pose.reshape(*ts.shape, 4, 4), twist.reshape(*ts.shape, 6),
                acc.reshape(*ts.shape, 6))

    def _evaluate(self, t, which: int):
        if is_symbolic(t):
            return self._build(t)[which]
        return self.evaluate(t)[which]

    def pose(self, t):
        """The pose g(t), 4x4.

        Parameters
        ----------
        t : float, (n,) array_like or casadi.SX/MX
            Time(s) in ``[t0, t0 + T]`` (s), or a symbol.

        Returns
        -------
        (4, 4) or (n, 4, 4) ndarray, or a casadi expression for a symbolic t
            The pose.

        Raises
        ------
        ValueError
            As :meth:`evaluate`.
        """
        return self._evaluate(t, 0)

    def twist(self, t):
        """The body twist ``vee(g(t)^-1 dg/dt)`` = (omega, v), exact (CasADi AD).

        Parameters
        ----------
        t : float, (n,) array_like or casadi.SX/MX
            Time(s) in ``[t0, t0 + T]`` (s), or a symbol.

        Returns
        -------
        (6,) or (n, 6) ndarray, or a casadi expression for a symbolic t
            The twist, (omega, v) in rad/s, m/s.

        Raises
        ------
        ValueError
            As :meth:`evaluate`.
        """
        return self._evaluate(t, 1)

    def acceleration(self, t):
        """The time derivative of the body twist, exact (CasADi AD).

        Parameters
        ----------
        t : float, (n,) array_like or casadi.SX/MX
            Time(s) in ``[t0, t0 + T]`` (s), or a symbol.

        Returns
        -------
        (6,) or (n, 6) ndarray, or a casadi expression for a symbolic t
            The acceleration, (omega, v) in rad/s^2, m/s^2.

        Raises
        ------
        ValueError
            As :meth:`evaluate`.
        """
        return self._evaluate(t, 2)
