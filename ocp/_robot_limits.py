"""The limits of the robot motion problem along the continuous trajectory
(:func:`symse3.ocp.solve_robot_motion`): the exact extremes of q and dq, the torque peaks
between the check points, and the tightening of the torque bounds around an excess."""

from __future__ import annotations

import numpy as np

from symse3.ocp._robot_model import CHECKS, point_functions
from symse3.ocp.trajectory import JointTrajectory

__all__ = ["torque_peaks", "tighten"]

# Samples per half interval when locating the torque peaks between check points.
_SAMPLES = 6
# Refinement stops when no torque exceeds its limit by more than this (N m); at most _ROUNDS.
_REFINE_TOL, _ROUNDS = 1e-7, 8


def _torque_along(along, x, jerk, joint, t):
    """(tau_j, d tau_j / dt, d2 tau_j / dt2) of joint ``joint[i]`` of item i at local time t[i]."""
    n = jerk.shape[1]
    items = np.arange(t.size)
    return [a[items, joint] for a in along.evaluate(t.size, [x, jerk, t], [3 * n, n, 1])]


def torque_peaks(traj: JointTrajectory, checks=CHECKS, samples: int = _SAMPLES,
                 band: float = 1e-2):
    """The largest and smallest torque of every joint between consecutive check points.

    Returns ``(top, bottom)``, each (len(checks) N, n): the maximum / minimum of ``tau_i``
    between check point c and c + 1 (the checks of all intervals in time order, then the last
    node), from samples of each span; where a sample comes within ``band`` (a fraction of the
    limit) of the effort limit, the best sample is polished by three Newton steps on
    ``d tau_i / dt = 0`` kept inside the span (elsewhere the sampled extreme is returned: the
    margin there is large).
    """
    robot, n = traj.robot, traj.robot.nq
    N, h = len(traj.times) - 1, np.diff(traj.times)
    points = point_functions(robot)
    along = points["torque_along_batch"]
    edges = np.append(np.asarray(checks, dtype=float), 1.0)
    frac = (edges[:-1, None] + np.diff(edges)[:, None] * np.linspace(0, 1, samples + 1))
    spans = len(checks) * N
    k = np.repeat(np.arange(N), frac.size)                     # interval of every sample
    s = (frac.ravel()[None, :] * h[:, None]).ravel()
    x = np.hstack([traj.q, traj.dq, traj.ddq])
    tau = points["torque_value_batch"].evaluate(k.size, [x[k], traj.jerk[k], s], [3 * n, n, 1])[0]
    tau, s = tau.reshape(spans, samples + 1, n), s.reshape(spans, samples + 1)
    k = k.reshape(spans, samples + 1)[:, 0]
    limit = robot.effort_limit
    out = []
    for sign in (1.0, -1.0):
        best = np.argmax(sign * tau, axis=1)                   # (spans, n)
        peak = np.take_along_axis(tau, best[:, None, :], axis=1)[:, 0, :]
        span, joint = np.nonzero(sign * peak > limit * (1 - band))
        if span.size:
            t = s[span, best[span, joint]]
            args = (along, x[k[span]], traj.jerk[k[span]], joint)
            for _ in range(3):
                _, d1, d2 = _torque_along(*args, t)
                step = np.where(sign * d2 < 0, -d1 / np.where(d2 == 0, 1.0, d2), 0.0)
                t = np.clip(t + step, s[span, 0], s[span, -1])
            polished = _torque_along(*args, t)[0]
            peak[span, joint] = sign * np.maximum(sign * polished, sign * peak[span, joint])
        out.append(peak)
    return out[0], out[1]


def _extremes(traj: JointTrajectory):
    """Exact (max, min) of q and of dq over the trajectory (per joint): q is cubic and dq
    quadratic on each interval, so the candidates are the nodes and the stationary points."""
    h = np.diff(traj.times)[:, None]
    q, dq, ddq, j = traj.q[:-1], traj.dq[:-1], traj.ddq[:-1], traj.jerk
    with np.errstate(divide="ignore", invalid="ignore"):
        s_v = np.where(j != 0, -ddq / j, -1.0)                        # d(dq)/ds = 0
        disc = np.sqrt(np.maximum(ddq**2 - 2 * j * dq, 0.0))
        s_q = [np.where(j != 0, (-ddq + sign * disc) / j,             # dq(s) = 0
                        np.where(ddq != 0, -dq / ddq, -1.0)) for sign in (1.0, -1.0)]

    def inside(s):
        return np.where((s > 0) & (s < h), s, 0.0)

    qs = [traj.q] + [q + dq * t + ddq * t**2 / 2 + j * t**3 / 6 for t in map(inside, s_q)]
    t = inside(s_v)
    dqs = [traj.dq, dq + ddq * t + j * t**2 / 2]
    q_all, dq_all = np.vstack(qs), np.vstack(dqs)
    return (q_all.max(axis=0), q_all.min(axis=0)), (dq_all.max(axis=0), dq_all.min(axis=0))


def _margins(robot, traj: JointTrajectory, top, bottom) -> dict:
    """Smallest distances to the limits along the continuous trajectory (module docstring):
    exact for q and dq, from :func:`torque_peaks` for the torque."""
    (q_hi, q_lo), (v_hi, v_lo) = _extremes(traj)
    return {"position": np.minimum(robot.upper - q_hi, q_lo - robot.lower),
            "velocity": robot.velocity_limit - np.maximum(v_hi, -v_lo),
            "torque": np.minimum(robot.effort_limit - top.max(axis=0),
                                 bottom.min(axis=0) + robot.effort_limit)}


def tighten(traj: JointTrajectory, hi: np.ndarray, lo: np.ndarray, peaks=None,
            gain: float = 1.0) -> bool:
    """Tighten the torque bounds ``hi``, ``lo`` (2N + 1, n) at the check points around every
    excess of the continuous torque over its limit (``peaks``: :func:`torque_peaks` of traj)
    by ``gain`` times the excess; False if there is none above 1e-7 N m (nothing changed)."""
    limit = traj.robot.effort_limit
    top, bottom = torque_peaks(traj) if peaks is None else peaks
    over_hi, over_lo = top - limit, -limit - bottom
    if max(over_hi.max(), over_lo.max()) <= _REFINE_TOL:
        return False
    for margin, over in ((hi, over_hi), (lo, over_lo)):
        bump = gain * np.maximum(over, 0.0) + np.where(over > 0, _REFINE_TOL, 0.0)
        margin[:-1] += bump          # the check points that bracket each span
        margin[1:] += bump
    return True
