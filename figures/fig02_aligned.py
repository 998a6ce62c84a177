"""Figure 2: the two De Casteljau curves when the translation is aligned with the velocities.

Screw (Ad-invariant) vs double-geodesic curve for boundary data whose translation pf - p0 lies
along both translational boundary velocities (paper Section 6.2.1). Data: figures/_cases.py.
"""

from __future__ import annotations

from pathlib import Path

from symse3.figures._cases import ALIGNED, COMPARE_NUMBERS, boundary_claim, compare
from symse3.report import Claim

CAPTION = """
Paper: the two De Casteljau curves in the special situation where the translation pf - p0 lies
along both translational boundary velocities; the double-geodesic curve keeps a straight line
"independent of the amount of the rotation" (Section 6.2.1). Ours: the same construction
(symse3.casteljau.cubic) for a 150 deg rotation with pf - p0, R0 v0 and Rf vf all along x.
(a) The double-geodesic position path is the straight segment (distance from the line at
rounding level); (b) the screw curve, built from the same data, bends away from it because each
screw geodesic couples the rotation into the translation. The dashed path is the other curve,
the dotted polygon the control points.
"""

FIGURES = {
    "fig02_aligned.png": (
        "The two De Casteljau cubics for aligned data (translation along both boundary "
        "velocities, 150 deg rotation), with body frames at t = 0, T/8, ..., T. Look for: in (a) "
        "the double-geodesic position path on the segment p0-pf (its distance from the line is at "
        "rounding level); in (b) the screw path from the same data bending away from it; in (c) "
        "how far apart the two position paths are along t (same rotation in both)."),
}


NUMBERS = COMPARE_NUMBERS
CLAIMS = [
    Claim("the double-geodesic position path is a straight line", "a straight line "
          '"independent of the amount of the rotation" (Section 6.2.1, Figure 2)',
          key="fig02_aligned_straightness_double_geodesic", at_most=1e-9),
    Claim("the screw curve, from the same data, is not", "the Ad-invariant curve differs "
          "(Figure 2)", key="fig02_aligned_straightness_screw", at_least=0.01),
    boundary_claim("fig02_aligned"),
]


def make(out: Path, quick: bool = False) -> list[Path]:
    return compare(ALIGNED, out, "fig02_aligned",
                   "Figure 2 - aligned data: translation along both translational boundary "
                   "velocities", quick)
