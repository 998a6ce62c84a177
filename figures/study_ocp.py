"""Study: how far from optimal are the De Casteljau curves? (acceleration cost, Section 3.1)

Runs ``symse3.ocp.study`` on random boundary conditions (seed 2003) with the double-geodesic metric
M_dg(1, 1), and writes the table (CSV), its key numbers (JSON) and two figures: the distribution
of the relative excess cost of each De Casteljau structure over the optimum, and one case drawn
with the three curves overlaid.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from symse3 import casteljau
from symse3.figures._style import equal_3d, save, triad
from symse3.ocp import solve_spline, study
from symse3.report import Claim

#: why this step runs with the machine to itself (symse3.figures.runs_alone)
ALONE = "its cases run on every core"

CAPTION = """
Not in the paper (it states the variational problem and Theorem 1 only). For random boundary
conditions (rotations 0.05-3 rad, translations 0-2 m, boundary speeds from rest to fast, T = 1 s)
we solve the acceleration-cost problem with M_dg (order-6 discretisation, N = 64) and measure the
cost of both De Casteljau cubics with the same metric. Left: distribution of the excess cost
J_dc / J_opt - 1 (values below 1e-10, i.e. optimal to solver accuracy, are drawn at 1e-10).
Right: excess against the rotation angle. With M_dg the double-geodesic cubic is within a
fraction of a percent of the optimum (exactly optimal for rest-to-rest data; its translation is
always the optimal cubic), the screw cubic is typically several percent and up to tens of percent
above it. The second figure overlays the three curves of the case with the largest excess of the
double-geodesic cubic: the rotation parts of both cubics are the same SO(3) curve, so they
deviate from the optimum's rotation alike; only the translations differ.
"""

FIGURES = {
    "study_ocp_excess.png": (
        "Excess cost J_dc / J_opt - 1 of the two De Casteljau cubics over the optimal "
        "acceleration-cost spline (M_dg) on random boundary data. Look for: left, the double- "
        "geodesic curve lies left of the screw curve (median excess orders of magnitude lower); "
        "right, how the excess grows with the rotation angle and the boundary speed (markers)."),
    "study_ocp_overlay.png": (
        "The case where the double-geodesic cubic is furthest from the optimum: the three curves "
        "overlaid, and each cubic's deviation from the optimum. Look for: the rotation parts of "
        "both cubics deviate alike (the same SO(3) curve); only the translations differ."),
}


SEED = 2003
N_CASES, N_QUICK = 200, 6
FLOOR = 1e-10  # excess values below this are optimal to solver accuracy
COLORS = {"optimum": "black", "double_geodesic": "tab:purple", "screw": "tab:orange"}
MARKERS = {"rest": "o", "slow": "s", "fast": "^"}
#: the entries of ``study.summary`` reported as key numbers (the CSV has every case)
KEY_NUMBERS = ["cases", "double_geodesic: median excess", "double_geodesic: max excess",
               "double_geodesic: share of cases within 1% of optimum",
               "double_geodesic: max rotation deviation [rad]", "screw: median excess",
               "screw: max excess", "screw: max position deviation [m]",
               "median seconds per case"]

NUMBERS = {"cases": ("random boundary conditions", ""),
           "double_geodesic: median excess": ("double geodesic: median excess J_dc / J_opt - 1",
                                              ""),
           "double_geodesic: max excess": ("double geodesic: largest excess", ""),
           "double_geodesic: share of cases within 1% of optimum": (
               "double geodesic: share of cases within 1 % of the optimum", ""),
           "screw: median excess": ("screw: median excess J_dc / J_opt - 1", ""),
           "screw: max excess": ("screw: largest excess", ""),
           "median seconds per case": ("median wall time per case", "s")}
_NOT_IN_PAPER = "not in the paper (it states the variational problem and Theorem 1 only)"
CLAIMS = [
    Claim("with M_dg the double-geodesic cubic is within 1 % of the optimum", _NOT_IN_PAPER,
          key="double_geodesic: share of cases within 1% of optimum", at_least=0.95),
    Claim("the screw cubic costs more than the optimum", _NOT_IN_PAPER,
          key="screw: median excess", at_least=0.005),
]


def _excess_figure(rows, out: Path) -> list[Path]:
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for s in study.STRUCTURES:
        ex = np.maximum([r[f"excess_{s}"] for r in rows], FLOOR)
        xs = np.sort(ex)
        ax1.step(xs, np.arange(1, xs.size + 1) / xs.size, where="post", color=COLORS[s],
                 label=f"{s.replace('_', ' ')} (median {np.median(ex):.2g})")
        for cls, m in MARKERS.items():
            sel = [r for r in rows if r["speed_class"] == cls]
            ax2.scatter([r["angle"] for r in sel],
                        np.maximum([r[f"excess_{s}"] for r in sel], FLOOR), marker=m, s=14,
                        color=COLORS[s], alpha=0.7,
                        label=f"{s.replace('_', ' ')}, {cls}")
    ax1.set_xscale("log")
    ax1.set_xlabel("excess cost  J_dc / J_opt - 1")
    ax1.set_ylabel("fraction of cases")
    ax1.set_title(f"De Casteljau vs optimum, M_dg, {len(rows)} cases")
    ax1.legend(loc="upper left", fontsize=8)  # the curves start low on the left
    ax1.grid(alpha=0.3)
    ax2.set_yscale("log")
    ax2.set_xlabel("rotation angle of g0^-1 gf [rad]")
    ax2.set_ylabel("excess cost  J_dc / J_opt - 1")
    ax2.set_title("excess vs rotation (marker: boundary speed)")
    # below the panel: the points spread over its whole area
    ax2.legend(fontsize=8, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.15))
    ax2.grid(alpha=0.3)
    return save(fig, out, "study_ocp_excess")


def _overlay_figure(case, out: Path) -> list[Path]:
    opt = solve_spline(case["g0"], case["X0"], case["gf"], case["Xf"], T=case["T"], N=64)
    curves = {s: casteljau.cubic(case["g0"], case["X0"], case["gf"], case["Xf"], s, case["T"])
              for s in study.STRUCTURES}
    poses = {"optimum": opt.poses, **{s: c.pose(opt.times) for s, c in curves.items()}}
    fig = plt.figure(figsize=(11, 4.6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for name, g in poses.items():
        ax.plot(*g[:, :3, 3].T, color=COLORS[name], lw=2.5 if name == "optimum" else 1.5,
                ls="-" if name != "double_geodesic" else "--", label=name.replace("_", " "))
        for k in range(0, len(g), 21):
            triad(ax, g[k], length=0.06, alpha=0.8 if name == "optimum" else 0.45)
    equal_3d(ax, np.concatenate([g[:, :3, 3] for g in poses.values()]))
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(f"case {case['case']}: rotation {case['angle']:.2f} rad, "
                 f"translation {case['distance']:.2f} m", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    # the rotation part of both De Casteljau constructions is the same SO(3) curve
    rel = np.einsum("nji,njk->nik", opt.poses[:, :3, :3], poses["screw"][:, :3, :3])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)
    ax2.plot(opt.times, np.degrees(np.arccos(cos)), color="tab:gray", lw=2,
             label="rotation [deg] (both structures: same SO(3) curve)")
    for s in study.STRUCTURES:
        dp = np.linalg.norm(opt.poses[:, :3, 3] - poses[s][:, :3, 3], axis=1)
        ax2.plot(opt.times, 100 * dp, color=COLORS[s], ls="--",
                 label=f"{s.replace('_', ' ')}: position [cm]")
    ax2.set_xlabel("t [s]")
    ax2.set_title("deviation from the optimum", fontsize=9)
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    return save(fig, out, "study_ocp_overlay")


def make(out: Path, quick: bool = False) -> list[Path]:
    rows = study.run(N_QUICK if quick else N_CASES, seed=SEED, progress=True)
    paths = [study.write_csv(rows, out / "study_ocp.csv")]
    full = study.summary(rows)
    keys = {k: full[k] for k in KEY_NUMBERS}
    (out / "study_ocp.json").write_text(json.dumps(keys, indent=1))
    paths.append(out / "study_ocp.json")
    # the whole summary, for the documentation's table (symse3 reproduce --record)
    (out / "study_ocp_cells.json").write_text(json.dumps(full, indent=1))
    paths += _excess_figure(rows, out)
    worst = max(rows, key=lambda r: r["excess_double_geodesic"])
    case = study.sample_cases(worst["case"] + 1, SEED)[worst["case"]]
    paths += _overlay_figure(case, out)
    return paths
