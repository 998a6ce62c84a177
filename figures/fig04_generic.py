"""Figure 4: the two De Casteljau curves in a generic case with a large rotation.

Data: figures/_cases.py (GENERIC_LARGE).
"""

from __future__ import annotations

from pathlib import Path

from symse3.figures._cases import COMPARE_NUMBERS, GENERIC_LARGE, boundary_claim, compare
from symse3.report import Claim

CAPTION = """
Paper: "the more consistent is the rotation component of the desired motion (with respect to
the translational part), the more the two curves will look different (compare Figures 3 and
4)". Ours: the positions and position velocities of Figure 3 with a large rotation and large
angular velocities: the double-geodesic position path is the same Bezier curve as in Figure 3
(it ignores the rotation), the screw path is pulled far away from it.
"""

FIGURES = {
    "fig04_generic.png": (
        "The positions and position velocities of Figure 3 with a large rotation and large "
        "angular velocities. Look for: the double-geodesic position path (a) is the same curve as "
        "in Figure 3 (it ignores the rotation); the screw path (b) is pulled far from it; (c) "
        "their distance is several times Figure 3's."),
}


NUMBERS = COMPARE_NUMBERS
CLAIMS = [
    Claim("large rotation: the two position paths differ much more than in Figure 3",
          '"the more consistent is the rotation component ..., the more the two curves will '
          'look different" (Figures 3, 4)', key="fig04_generic_max_position_gap",
          per="fig03_generic_max_position_gap", at_least=3.0),
    Claim("the double-geodesic position path ignores the rotation (the same as Figure 3's)",
          "the double-geodesic translation is the Bezier curve of the positions (Section 3.2)",
          key="fig04_generic_straightness_double_geodesic",
          per="fig03_generic_straightness_double_geodesic", at_least=1 - 1e-5, at_most=1 + 1e-5,
          kind="consistency"),
    boundary_claim("fig04_generic"),
]


def make(out: Path, quick: bool = False) -> list[Path]:
    return compare(GENERIC_LARGE, out, "fig04_generic",
                   "Figure 4 - generic case, large rotation", quick)
