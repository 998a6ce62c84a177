"""Figure 7: nominal motion along the double-geodesic De Casteljau curve (mobile robot)."""

from __future__ import annotations

from pathlib import Path

from symse3.figures._robot_draw import (
    NOMINAL_NUMBERS,
    animate,
    nominal_claims,
    nominal_figure,
    replay_nominal,
)
from symse3.report import Claim

CAPTION = """
Paper: the nominal motion of the whole robot (Puma 560 on the Nomad XR4000) along a De Casteljau
curve of the double-geodesic metric, "a similar example to Figure 2", from the configuration of
Figure 6; the inverse kinematics is the least-squares version of eq. (26) with the condition
number as secondary objective; the base trajectory differs from that of Figure 8. Ours: the same
pipeline (symse3.casteljau.cubic -> sample_and_hold, dt = 0.01 s -> symse3.ik.track with
W = diag(M(q)), null-space descent of the Frobenius condition number, k0 = 2/s, feedback K = 1,
RK4 on each screw interval). Boundary data: the end effector translates 1.2 m along world x with
both translational boundary velocities along x (0.25 and 0.2 m/s) and rotates by 150 deg about
(1, -1, 1)/sqrt(3), T = 6 s. (a) Robot snapshots, the end-effector path (a straight line for this
structure) and the base path; (b) top view with the base and end-effector paths of both
structures (this one solid, Figure 8's dashed); (c) base y and yaw along time for both;
(d) the condition number with and without the secondary objective. An animation of this motion
is saved next to the figure (fig07_nominal_dg.gif).
"""

FIGURES = {
    "fig07_nominal_dg.png": (
        "The whole robot along the double-geodesic cubic (the IK of eq. 26, condition number as "
        "secondary objective). Look for: (a) the end-effector reference is a straight line while "
        "base and arm share the motion; (b) top view: this base path (solid) against Figure 8's "
        "(dashed); (c) base y and yaw for both metrics; (d) the condition number with the "
        "objective (solid) stays below its value without it (dotted), which peaks mid-motion."),
    "fig07_nominal_dg.gif": (
        "The same motion as an animation: the robot, the end-effector reference and the base "
        "path so far, 40 frames over the 6 s played at 8 per second. Look for the base and the "
        "arm sharing the motion while the end effector stays on the straight reference. The "
        "same motion in 3D, to turn, zoom and scrub through: fig07_nominal_dg_replay.html."),
}


NUMBERS = NOMINAL_NUMBERS
CLAIMS = [
    Claim("the base paths of the two metrics differ", "the base trajectory differs from that "
          "of Figure 8 (Figures 7, 8)", key="fig07_nominal_dg_max_base_gap_between_structures",
          at_least=0.01),
    *nominal_claims("fig07_nominal_dg", "Figure 7"),
]


def make(out: Path, quick: bool = False) -> list[Path]:
    paths = nominal_figure("double_geodesic", out, "fig07_nominal_dg",
                           "Figure 7 - nominal motion, double-geodesic metric", quick)
    gif = animate("double_geodesic", out, "fig07_nominal_dg", frames=16 if quick else 40,
                  quick=quick)
    return paths + [gif, replay_nominal("double_geodesic", out, "fig07_nominal_dg", quick)]
