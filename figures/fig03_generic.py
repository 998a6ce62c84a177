"""Figure 3: the two De Casteljau curves in a generic case with a small rotation.

Data: figures/_cases.py (GENERIC_SMALL).
"""

from __future__ import annotations

from pathlib import Path

from symse3.figures._cases import COMPARE_NUMBERS, GENERIC_SMALL, boundary_claim, compare
from symse3.report import Claim

CAPTION = """
Paper: the two De Casteljau curves in a generic case. Ours: generic positions and velocities
with a small rotation (18 deg) and small angular velocities; the double-geodesic and the screw
curves are close, since the rotation component is weak compared with the translation. Compare
with Figure 4 (same positions and position velocities, larger rotation).
"""

FIGURES = {
    "fig03_generic.png": (
        "The two cubics for generic data with a small rotation (18 deg). Look for: the double- "
        "geodesic (a) and screw (b) position paths nearly coincide; (c) their distance stays a "
        "few centimetres, about 2 % of the 1.9 m travelled. Compare with Figure 4."),
}


NUMBERS = COMPARE_NUMBERS
CLAIMS = [
    Claim("small rotation: the two position paths stay close", "the curves differ the more, "
          "the larger the rotation (Figures 3, 4)", key="fig03_generic_max_position_gap",
          per="fig03_generic_translation", at_most=0.05),
    boundary_claim("fig03_generic"),
]


def make(out: Path, quick: bool = False) -> list[Path]:
    return compare(GENERIC_SMALL, out, "fig03_generic",
                   "Figure 3 - generic case, small rotation", quick)
