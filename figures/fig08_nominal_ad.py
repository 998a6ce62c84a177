"""Figure 8: nominal motion along the Ad-invariant (screw) De Casteljau curve (mobile robot)."""

from __future__ import annotations

from pathlib import Path

from symse3.figures._robot_draw import (
    NOMINAL_NUMBERS,
    nominal_claims,
    nominal_figure,
    replay_nominal,
)

CAPTION = """
Paper: the nominal motion of the robot for the same boundary data as Figure 7 but with the
Ad-invariant metric (screw-motion geodesics), condition number as secondary objective; the base
trajectory differs from Figure 7's. Ours: the same pipeline and data as Figure 7 with the
"screw" structure. (a) Snapshots, the end-effector path (now curved: the screw geodesics couple
the 150 deg rotation into the translation) and the base path; (b) top view with both structures'
base and end-effector paths (this one solid, Figure 7's dashed) and the largest distance between
the two base paths; (c) base y and yaw for both; (d) the condition number with and without the
secondary objective.
"""

FIGURES = {
    "fig08_nominal_ad.png": (
        "The same boundary data as Figure 7 with the Ad-invariant (screw) metric. Look for: (a) "
        "the end-effector path is now curved (the screw geodesics couple the rotation into the "
        "translation); (b) the two structures' base paths (this one solid, Figure 7's dashed) and "
        "their largest distance; (d) the condition number, lower with the objective. The motion "
        "in 3D, to turn, zoom and scrub through: fig08_nominal_ad_replay.html."),
}


NUMBERS = NOMINAL_NUMBERS
CLAIMS = nominal_claims("fig08_nominal_ad", "Figure 8")


def make(out: Path, quick: bool = False) -> list[Path]:
    return [*nominal_figure("screw", out, "fig08_nominal_ad",
                            "Figure 8 - nominal motion, Ad-invariant metric", quick),
            replay_nominal("screw", out, "fig08_nominal_ad", quick)]
