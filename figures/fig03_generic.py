"""Figure 3: the two De Casteljau curves in a generic case with a small rotation.

Data: figures/_cases.py (GENERIC_SMALL).
"""

from __future__ import annotations

from pathlib import Path

from symse3.figures._cases import GENERIC_SMALL, compare

CAPTION = """
Paper: the two De Casteljau curves in a generic case. Ours: generic positions and velocities
with a small rotation (18 deg) and small angular velocities; the double-geodesic and the screw
curves are close, since the rotation component is weak compared with the translation. Compare
with Figure 4 (same positions and position velocities, larger rotation).
"""


def make(out: Path, quick: bool = False) -> list[Path]:
    return compare(GENERIC_SMALL, out, "fig03_generic",
                   "Figure 3 - generic case, small rotation", quick)
