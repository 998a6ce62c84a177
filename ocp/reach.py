"""Where a robot's tip can be at all, to refuse an unreachable goal before solving.

A goal farther from every place the tip can be than the chain is long is unreachable within the
joint limits, whatever the time allowed: :func:`check_reach` raises the robot OCP's
:class:`~symse3.ocp.SolveError` at once (about 2 ms) instead of letting IPOPT discover the
infeasibility over hundreds of iterations.
"""

from __future__ import annotations

import numpy as np

from symse3.ocp.spline import SolveError

__all__ = ["reach", "distance_to_zonotope", "check_reach"]


def reach(robot):
    """Where the tip can be at all: ``(c, U, lo, hi, r)`` such that every tip position within
    the joint limits is within ``r`` of the zonotope ``{c + U s : lo <= s <= hi}``.

    The leading prismatic joints (a holonomic base's x and y, before its first revolute joint)
    translate the rest of the chain along the constant directions U (columns) from c; the rest,
    from there to the tip, is at most ``r`` long: the distances between its consecutive joint
    frames plus the travel of its prismatic joints (triangle inequality: rotations keep
    lengths). Examples: the paper robot's base square, and 2.3 m of Puma and deck.
    """
    chain = robot.chain
    joints = chain.joints[:chain.tip_joint + 1]
    frame, lead = np.eye(4), 0
    axes = []
    for j in joints:
        if j.kind != "prismatic":
            break
        frame = frame @ j.placement
        axes.append(frame[:3, :3] @ j.axis)
        lead += 1
    rest = joints[lead:]
    r = sum(float(np.linalg.norm(j.placement[:3, 3])) for j in rest)
    r += sum(max(abs(j.lower), abs(j.upper)) for j in rest if j.kind == "prismatic")
    r += float(np.linalg.norm(chain.tip_placement[:3, 3]))
    U = np.array(axes).T.reshape(3, lead)
    lo = np.array([j.lower for j in joints[:lead]])
    hi = np.array([j.upper for j in joints[:lead]])
    return frame[:3, 3], U, lo, hi, r


def distance_to_zonotope(p, c, U, lo, hi) -> float:
    """min |p - c - U s| over lo <= s <= hi: each of the (free, at lo, at hi) patterns of the
    few variables, the free ones by least squares (exact for any U)."""
    best = np.inf
    for pattern in np.ndindex(*(3,) * U.shape[1]):
        s = np.where(np.array(pattern) == 1, lo, hi).astype(float)
        free = np.array(pattern) == 0
        if free.any():
            s[free] = np.linalg.lstsq(U[:, free], p - c - U[:, ~free] @ s[~free], rcond=None)[0]
            if np.any(s < lo - 1e-12) or np.any(s > hi + 1e-12):
                continue
        best = min(best, float(np.linalg.norm(p - c - U @ s)))
    return best


def check_reach(robot, gf, limits: bool) -> None:
    """:class:`SolveError` (status ``"Unreachable_Goal"``, no iterate), before any solve, when
    the limits are on and the goal position is farther from every place the tip can be
    (:func:`reach`) than its chain is long: no motion within the limits reaches it."""
    if not limits:
        return
    c, U, lo, hi, r = reach(robot)
    gap = distance_to_zonotope(np.asarray(gf, dtype=float)[:3, 3], c, U, lo, hi)
    if gap > r:
        where = ("every place its base's prismatic joints can carry the chain within their "
                 "limits" if U.shape[1] else "its root")
        raise SolveError(f"the goal is {gap:.3g} m from {where}, beyond the {r:.3g} m of chain "
                         "from there to the tip: no motion within the limits reaches it",
                         "Unreachable_Goal", 0, None)
