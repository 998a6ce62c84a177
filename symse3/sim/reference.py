"""The paper's setting and the reference tables the simulator reads (Sections 6.1-6.3).

:data:`PAPER_Q0` and :func:`paper_reference` are the start and the De Casteljau reference of the
paper's runs; :func:`reference_table` turns any curve into the per-step columns (g_r, X_r, dX_r
and optionally the joint reference) that one generated run reads.
"""

from __future__ import annotations

import numpy as np

from symse3 import casteljau, se3, so3
from symse3.casteljau import Curve, SampledCurve
from symse3.sim.step import _size, reference_layout

__all__ = ["REFERENCE_MODES", "PAPER_Q0", "PAPER_INITIAL_ERROR", "paper_reference",
           "reference_table"]

#: "exact": g_r, X_r, dX_r of the curve at the step times (exact AD); "sampled": the paper's
#: sample and hold (eqs. 24-25): g_r(t_k), the held twist V_k and dX_r = (V_k - V_{k-1}) / dt.
REFERENCE_MODES = ("exact", "sampled")

#: The initial configuration of Figure 6 (symse3 figures): base at the origin, arm bent, clear of
#: singularities and joint limits.
PAPER_Q0 = np.array([0.0, 0.0, 0.0, 0.0, 0.6, -3.0, 0.3, 1.0, 0.2])
#: The default initial error of the paper setting, on the arm joints (rad): the end effector
#: starts 17.2 deg and 5.7 cm away from the reference.
PAPER_INITIAL_ERROR = np.array([0.0, 0.0, 0.0, 0.05, -0.1, 0.1, 0.15, -0.15, 0.15])
# Boundary data of the paper setting (as Figures 7-8, "a similar example to Figure 2"): 1.2 m
# along world x with both translational boundary velocities along x, 150 deg about
# (1, -1, 1)/sqrt 3, T = 6 s, double-geodesic structure (the spline of Figures 7 and 10).
_PAPER_TRANSLATION = np.array([1.2, 0.0, 0.0])
_PAPER_ROTATION = np.radians(150.0) * np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)
_PAPER_PDOT = (np.array([0.25, 0.0, 0.0]), np.array([0.2, 0.0, 0.0]))
_PAPER_OMEGA = (np.array([0.0, 0.0, 0.15]), np.array([0.15, 0.0, 0.0]))
_PAPER_T = 6.0


def paper_reference(robot, structure: str = "double_geodesic", q0=PAPER_Q0) -> Curve:
    """The reference of the paper setting: a De Casteljau cubic "like that of Figure 2" from
    fk(q0) (1.2 m along x, 150 deg rotation, T = 6 s; the boundary data of Figures 7-8)."""
    g0 = robot.fk(q0)
    Rf = so3.exp(_PAPER_ROTATION) @ g0[:3, :3]
    gf = se3.pose(Rf, g0[:3, 3] + _PAPER_TRANSLATION)
    X0 = np.concatenate([_PAPER_OMEGA[0], g0[:3, :3].T @ _PAPER_PDOT[0]])
    Xf = np.concatenate([_PAPER_OMEGA[1], Rf.T @ _PAPER_PDOT[1]])
    return casteljau.cubic(g0, X0, gf, Xf, structure, _PAPER_T)


# ---------------------------------------------------------------------------------------------
# reference tables
# ---------------------------------------------------------------------------------------------

def _curve_values(curve: Curve, times: np.ndarray):
    """(poses, twists, accelerations) at times; beyond the curve's end the final pose is held
    (allowed only when the curve ends at rest)."""
    end = curve.t0 + curve.T
    inside = np.minimum(times, end)
    poses, twists, accs = curve.evaluate(inside)  # one evaluation gives all three
    beyond = times > end + 1e-12
    if np.any(beyond):
        if np.abs(curve.twist(end)).max() > 1e-9:
            raise ValueError(f"duration: the reference ends at t = {end} with a nonzero twist; "
                             "it can only be extended (held) if it ends at rest")
        twists[beyond], accs[beyond] = 0.0, 0.0
    return poses, twists, accs


def reference_table(robot, curve, times, mode: str = "exact", joint=None) -> np.ndarray:
    """The reference columns (:func:`reference_layout`) at ``times`` (1-D, uniform for
    "sampled").

    ``mode="exact"``: g_r, X_r, dX_r of the curve (exact, CasADi AD). ``"sampled"``: the
    paper's discretisation (Sections 6.2.2, 6.3): g_r(t_k), the held twist
    ``V_k = log(g_k^-1 g_{k+1}) / dt`` of eq. (24), and the "naive discretisation"
    ``dX_r = (V_k - V_{k-1}) / dt`` (a central difference at t_k, as V_k is the mean twist over
    [t_k, t_k+1]; forward at k = 0; the last column repeats V_{K-1}). ``joint``: optional
    (q_r, dq_r, ddq_r) arrays (len(times), n) for the joint controller.

    Parameters
    ----------
    robot : symse3.robot.Robot
    curve
        The reference curve (a casteljau Curve, or a SampledCurve for "sampled").
    times : (K,) array
        The sample times (uniform for "sampled").
    mode : {"exact", "sampled"}
    joint : tuple of three (K, n) arrays, optional
        The joint reference (q_r, dq_r, ddq_r).

    Returns
    -------
    (16 + 12 + 3 n, K) array
        One column per time: g_r (column-major), X_r, dX_r, then q_r, dq_r, ddq_r (zeros
        without ``joint``).

    Raises
    ------
    ValueError
        An unknown mode, or times that are not uniform for "sampled".

    Examples
    --------
    >>> import numpy as np
    >>> from symse3.robot import mobile_manipulator
    >>> robot = mobile_manipulator()
    >>> ref = paper_reference(robot)
    >>> table = reference_table(robot, ref, np.linspace(0.0, ref.T, 7))
    >>> table.shape, bool(np.allclose(table[:16, 0].reshape(4, 4, order="F"), ref.pose(0.0)))
    ((55, 7), True)
    """
    if mode not in REFERENCE_MODES:
        raise ValueError(f"reference_mode: expected one of {REFERENCE_MODES}, got {mode!r}")
    times = np.asarray(times, dtype=float)
    n = robot.nq
    if isinstance(curve, SampledCurve):
        if mode != "sampled":
            raise ValueError("reference: a SampledCurve has no exact derivatives; use "
                             "reference_mode='sampled' (or pass the Curve)")
        m = len(times)
        i0 = int(np.searchsorted(curve.times, times[0] - 1e-9))  # a window of a long run
        if len(curve.times) < i0 + m or not np.allclose(curve.times[i0:i0 + m], times):
            raise ValueError("reference: the SampledCurve's times must start with the "
                             "simulation's step times (same dt, long enough)")
        poses = curve.poses[i0:i0 + m]
        V = np.vstack([curve.twists, curve.twists[-1:]])[i0:i0 + m]
    elif mode == "exact":
        poses, V, A = _curve_values(curve, times)
    else:
        poses, _, _ = _curve_values(curve, times)
        # V_k = log(g_k^-1 g_(k+1)) / dt (eq. 24), one batch for all steps
        V = se3.log(se3.compose(se3.inv(poses[:-1]), poses[1:])) / np.diff(times)[:, None]
        V = np.vstack([V, V[-1:]])
    if isinstance(curve, SampledCurve) or mode == "sampled":
        A = np.zeros_like(V)
        if len(V) > 2:
            A[1:-1] = (V[1:-1] - V[:-2]) / np.diff(times)[:-1, None]
            A[0], A[-1] = A[1], A[-2]
    table = np.zeros((_size(reference_layout(n)), len(times)))
    lay = reference_layout(n)
    table[lay["g_r"][0]] = poses.transpose(0, 2, 1).reshape(len(times), 16).T
    table[lay["X_r"][0]], table[lay["dX_r"][0]] = V.T, A.T
    if joint is not None:
        for key, arr in zip(("q_r", "dq_r", "ddq_r"), joint, strict=True):
            table[lay[key][0]] = np.asarray(arr).T
    return table
