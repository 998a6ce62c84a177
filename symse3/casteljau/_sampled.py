"""Sample and hold (Section 6.2.2, eqs. 24-25): a :class:`~symse3.casteljau.Curve` sampled
with a period dt and held as a continuous piecewise screw motion, :class:`SampledCurve`, the
reference the discrete-time IK and simulator follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from symse3 import se3
from symse3.casteljau._curve import Curve, _checked_times


@dataclass
class SampledCurve:
    """A continuous piecewise screw motion: ``g(t_k + s) = poses[k] exp(s twists[k])``.

    ``times`` (K+1,), ``poses`` (K+1, 4, 4) = the sampled curve, ``twists`` (K, 6) the constant
    body twists held on ``[times[k], times[k+1]]`` (rad/s, m/s). Made by
    :func:`sample_and_hold`.

    Examples
    --------
    >>> from symse3.casteljau import cubic
    >>> c = cubic(np.eye(4), np.zeros(6), se3.exp([0, 0, 1, 1, 0, 0]), np.zeros(6), "screw")
    >>> sh = sample_and_hold(c, 0.5)
    >>> sh.times, sh.poses.shape, sh.twists.shape
    (array([0. , 0.5, 1. ]), (3, 4, 4), (2, 6))
    """

    times: np.ndarray
    poses: np.ndarray
    twists: np.ndarray

    def _index(self, t):
        ts = _checked_times(t, self.times[0], self.times[-1], "sampled curve")
        k = np.clip(np.searchsorted(self.times, ts, side="right") - 1, 0, len(self.twists) - 1)
        return ts, k

    def pose(self, t):
        """The piecewise screw motion at t (eq. 25): (4, 4) or (n, 4, 4).

        Parameters
        ----------
        t : float or (n,) array_like
            Times in ``[times[0], times[-1]]`` (s).

        Returns
        -------
        (4, 4) or (n, 4, 4) ndarray

        Raises
        ------
        ValueError
            Times that are not finite or outside the domain.
        """
        ts, k = self._index(t)
        # g_k exp(s V_k), one batch of the compiled exp and product for all times
        return se3.compose(self.poses[k], se3.exp((ts - self.times[k])[..., None]
                                                  * self.twists[k]))

    def twist(self, t):
        """The held body twist V_k at t (right-continuous; the last one at the end time).

        Parameters
        ----------
        t : float or (n,) array_like
            Times in ``[times[0], times[-1]]`` (s).

        Returns
        -------
        (6,) or (n, 6) ndarray
            ``(omega, v)`` (rad/s, m/s).

        Raises
        ------
        ValueError
            Times that are not finite or outside the domain.
        """
        ts, k = self._index(t)
        return self.twists[k]


def sample_and_hold(curve: Curve, dt: float) -> SampledCurve:
    """First-order sample and hold of a curve as a piecewise screw motion (eqs. 24-25).

    Samples ``g_k = curve(t0 + k dt)`` (the last interval is shorter if T/dt is not an integer)
    and the constant body twists ``V_k = log(g_k^-1 g_{k+1}) / dt_k``, so that
    ``g(t_k + s) = g_k exp(s V_k)`` for s in [0, dt_k] and the samples are reproduced exactly.
    The paper's eq. (24) writes ``V_k = log(...)`` for the increment over one sampling period and
    eq. (25) ``g_k e^{V_k theta T}`` with theta in [0, 1]; here V_k is the increment divided by
    the period, i.e. a velocity, so that eq. (25) reads ``g_k exp(s V_k)`` with s = theta T.

    Parameters
    ----------
    curve : Curve
        A numeric curve (:func:`cubic`, :func:`spline`).
    dt : float
        Sampling period > 0 (s).

    Returns
    -------
    SampledCurve
        K = ceil(T / dt) intervals: times (K+1,), poses (K+1, 4, 4), twists (K, 6).

    Raises
    ------
    ValueError
        A curve that is not a numeric Curve, or dt not a positive finite number.

    Examples
    --------
    >>> import numpy as np
    >>> from symse3.casteljau import cubic
    >>> c = cubic(np.eye(4), np.zeros(6), se3.exp([0, 0, 1, 1, 0, 0]), np.zeros(6), "screw")
    >>> sh = sample_and_hold(c, 0.25)
    >>> sh.twists.shape, bool(np.allclose(sh.pose(0.6), c.pose(0.6), atol=0.02))
    ((4, 6), True)
    """
    if not isinstance(curve, Curve):
        raise ValueError(f"curve: expected a Curve, got {type(curve).__name__}")
    if curve.params:
        raise ValueError("curve: sample_and_hold needs numeric boundary data")
    try:
        dt = float(dt)
    except (TypeError, ValueError) as err:
        raise ValueError(f"dt: expected a positive float, got {dt!r}") from err
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a positive float, got {dt}")
    steps = max(int(math.ceil(curve.T / dt - 1e-9)), 1)
    times = curve.t0 + np.minimum(np.arange(steps + 1) * dt, curve.T)
    times[-1] = curve.t0 + curve.T
    poses = curve.pose(times)
    # V_k = log(g_k^-1 g_(k+1)) / dt_k (eq. 24), one batch for all intervals
    twists = se3.log(se3.compose(se3.inv(poses[:-1]), poses[1:])) / np.diff(times)[:, None]
    return SampledCurve(times, poses, twists)
