"""Figure 4: the two De Casteljau curves in a generic case with a large rotation.

Data: figures/_cases.py (GENERIC_LARGE).
"""

from __future__ import annotations

from pathlib import Path

from symse3.figures._cases import GENERIC_LARGE, compare

CAPTION = """
Paper: "the more consistent is the rotation component of the desired motion (with respect to
the translational part), the more the two curves will look different (compare Figures 3 and
4)". Ours: the positions and position velocities of Figure 3 with a large rotation and large
angular velocities: the double-geodesic position path is the same Bezier curve as in Figure 3
(it ignores the rotation), the screw path is pulled far away from it.
"""


def make(out: Path, quick: bool = False) -> list[Path]:
    return compare(GENERIC_LARGE, out, "fig04_generic",
                   "Figure 4 - generic case, large rotation", quick)
