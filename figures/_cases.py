"""Boundary data of Figures 2-5 (De Casteljau curves, paper Section 6.2), kept in one place,
and the drawing shared by Figures 2-4 (the two structures side by side).

Data convention (as ``symse3.casteljau.cubic``): poses g0, gf at t = 0 and t = T; X0, Xf body
twists (omega, v). Position velocities are spatial, ``pdot = R v``; the cases are written with
the spatial velocity and converted to the body v here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from symse3 import casteljau, se3, so3
from symse3.figures._style import equal_3d, save, triad
from symse3.report import Claim


@dataclass(frozen=True)
class Case:
    """Boundary data of one figure: rotations as rotation vectors, spatial position velocity."""

    name: str
    p0: tuple
    rot0: tuple     # R0 = exp(rot0^)
    pf: tuple
    rotf: tuple
    omega0: tuple   # body angular velocity at t = 0
    pdot0: tuple    # spatial position velocity R0 v0 at t = 0
    omegaf: tuple
    pdotf: tuple
    T: float = 1.0
    view: tuple = (22.0, -62.0)  # (elevation, azimuth) of the 3D plots

    @property
    def g0(self):
        return se3.pose(so3.exp(self.rot0), self.p0)

    @property
    def gf(self):
        return se3.pose(so3.exp(self.rotf), self.pf)

    @property
    def X0(self):
        return np.concatenate([self.omega0, so3.exp(self.rot0).T @ np.asarray(self.pdot0)])

    @property
    def Xf(self):
        return np.concatenate([self.omegaf, so3.exp(self.rotf).T @ np.asarray(self.pdotf)])

    def curve(self, structure: str):
        return casteljau.cubic(self.g0, self.X0, self.gf, self.Xf, structure, self.T)

    def describe(self) -> str:
        def f(v):
            return "(" + ", ".join(f"{x:g}" for x in v) + ")"
        rf = np.degrees(np.linalg.norm(self.rotf))
        return (f"p0 = {f(self.p0)}, R0 = I; pf = {f(self.pf)}, Rf = exp({f(self.rotf)}^) "
                f"({rf:.0f} deg); T = {self.T:g}\n"
                f"omega0 = {f(self.omega0)}, R0 v0 = {f(self.pdot0)}; "
                f"omegaf = {f(self.omegaf)}, Rf vf = {f(self.pdotf)}")


# Figure 2: pf - p0, R0 v0 and Rf vf all along x, with a large rotation (150 deg).
ALIGNED = Case("aligned", p0=(0.0, 0.0, 0.0), rot0=(0.0, 0.0, 0.0), pf=(2.0, 0.0, 0.0),
               rotf=tuple(np.radians(150) * np.array([0.0, 1.0, 1.0]) / np.sqrt(2)),
               omega0=(0.0, -2.0, 0.0), pdot0=(2.0, 0.0, 0.0),
               omegaf=(0.0, 0.0, -2.0), pdotf=(1.5, 0.0, 0.0), view=(42.0, 105.0))

# Figure 3: generic data with a small rotation (18 deg): the two curves nearly agree.
GENERIC_SMALL = Case("generic_small", p0=(0.0, 0.0, 0.0), rot0=(0.0, 0.0, 0.0),
                     pf=(1.5, 1.0, 0.5), rotf=(0.0, 0.1, 0.3),
                     omega0=(0.0, 0.0, 0.2), pdot0=(1.5, -0.5, 0.5),
                     omegaf=(0.1, 0.0, 0.0), pdotf=(0.5, 1.5, 0.0), view=(28.0, -68.0))

# Figure 4: the same positions and position velocities, a large rotation (137 deg) and
# larger angular velocities: the curves differ much more.
GENERIC_LARGE = Case("generic_large", p0=(0.0, 0.0, 0.0), rot0=(0.0, 0.0, 0.0),
                     pf=(1.5, 1.0, 0.5), rotf=(1.2, -0.8, 1.9),
                     omega0=(1.5, 0.0, 2.5), pdot0=(1.5, -0.5, 0.5),
                     omegaf=(0.0, 2.0, 1.5), pdotf=(0.5, 1.5, 0.0), view=(28.0, -68.0))

# Figure 5: the double-geodesic curve of Figure 2 (a straight line with a 150 deg rotation),
# sampled coarsely: the screw arcs between the samples visibly leave the line.
SAMPLED = ALIGNED
SAMPLE_DT = 0.25

GAP_YMAX = 0.5  # common scale of panel (c) in Figures 2-4

COLORS = {"double_geodesic": "tab:purple", "screw": "tab:orange"}
LABELS = {"double_geodesic": "double geodesic (SO(3) x R^3)",
          "screw": "screw (Ad-invariant)"}


#: how the report shows the numbers of :func:`compare` (Figures 2-4)
COMPARE_NUMBERS = {
    "straightness_double_geodesic": ("largest distance of the double-geodesic position path "
                                     "from the line p0-pf", "m"),
    "straightness_screw": ("largest distance of the screw position path from the line p0-pf",
                           "m"),
    "translation": ("distance |pf - p0| of the boundary positions", "m"),
    "max_position_gap": ("largest distance between the two position paths (same t)", "m"),
    "max_boundary_twist_error": ("largest error of the boundary twists X0, Xf of both curves",
                                 "rad/s, m/s"),
}


def boundary_claim(stem: str) -> Claim:
    """Both cubics interpolate the boundary data: the De Casteljau construction (Section 3.2)."""
    return Claim("both curves take the boundary twists X0, Xf", "the De Casteljau cubic "
                 "interpolates g0, gf with the boundary velocities (Section 3.2)",
                 key=f"{stem}_max_boundary_twist_error", at_most=1e-9, kind="consistency")


def _control_positions(case: Case, structure: str) -> np.ndarray:
    """Positions of the control points g0, g1, g2, gf of the curve."""
    g0, gf, T = case.g0, case.gf, case.T
    if structure == "double_geodesic":
        p1 = g0[:3, 3] + T * np.asarray(case.pdot0) / 3
        p2 = gf[:3, 3] - T * np.asarray(case.pdotf) / 3
    else:
        p1 = (g0 @ se3.exp(case.X0 * T / 3))[:3, 3]
        p2 = (gf @ se3.exp(-case.Xf * T / 3))[:3, 3]
    return np.array([g0[:3, 3], p1, p2, gf[:3, 3]])


def straightness(points: np.ndarray) -> float:
    """Largest distance of a path from the segment joining its endpoints."""
    d = points[-1] - points[0]
    d = d / np.linalg.norm(d)
    rel = points - points[0]
    return float(np.linalg.norm(rel - np.outer(rel @ d, d), axis=1).max())


def compare(case: Case, out: Path, stem: str, title: str, quick: bool = False) -> list[Path]:
    """Figures 2-4: position paths with body frames of both structures, side by side; each panel
    shows the other curve's path dashed, and the control polygon dotted."""
    n = 101 if quick else 301
    ts = np.linspace(0.0, case.T, n)
    frames = np.linspace(0.0, case.T, 9)
    curves = {s: case.curve(s) for s in casteljau.STRUCTURES}
    poses = {s: c.pose(ts) for s, c in curves.items()}
    all_pts = np.vstack([p[:, :3, 3] for p in poses.values()]
                        + [_control_positions(case, s) for s in casteljau.STRUCTURES])
    scale = np.ptp(all_pts, axis=0).max()
    fig = plt.figure(figsize=(15.0, 6.0))
    grid = fig.add_gridspec(1, 3, width_ratios=[1.0, 1.0, 0.62])
    for i, s in enumerate(("double_geodesic", "screw")):
        other = "screw" if s == "double_geodesic" else "double_geodesic"
        ax = fig.add_subplot(grid[0, i], projection="3d")
        p = poses[s][:, :3, 3]
        ax.plot(*p.T, color=COLORS[s], lw=2.2, label=LABELS[s])
        ax.plot(*poses[other][:, :3, 3].T, color=COLORS[other], lw=1.2, ls="--", alpha=0.7,
                label=LABELS[other])
        ctrl = _control_positions(case, s)
        ax.plot(*ctrl.T, color="0.45", ls=":", lw=1.0, marker="o", ms=3.5,
                label="control points g0, g1, g2, gf")
        for g in curves[s].pose(frames):
            triad(ax, g, length=0.12 * scale)
        equal_3d(ax, all_pts)
        ax.set_title(f"({'ab'[i]}) {LABELS[s]}\nlargest distance from the line p0-pf: "
                     f"{straightness(p):.3g} m", fontsize=10)
        ax.legend(loc="upper left", fontsize=8)
        ax.view_init(*case.view)
        ax.set_box_aspect((1, 1, 1), zoom=1.05)
        ax.locator_params(nbins=5)
    ax = fig.add_subplot(grid[0, 2])
    gap = np.linalg.norm(poses["screw"][:, :3, 3] - poses["double_geodesic"][:, :3, 3], axis=1)
    ax.plot(ts, gap, color="k", lw=1.6)
    ax.set_ylim(0, GAP_YMAX)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|p_screw(t) - p_double_geodesic(t)| [m]")
    ax.set_title(f"(c) distance between the two position paths\n(max {gap.max():.3g} m; same "
                 "rotation R(t) in both)", fontsize=10)
    ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=12, y=0.995)
    fig.text(0.5, 0.95, case.describe() + "\nbody frames (x red, y green, z blue) at "
             "t = 0, T/8, ..., T", ha="center", va="top", fontsize=8.5, family="monospace")
    fig.subplots_adjust(left=0.0, right=0.98, top=0.8, bottom=0.1, wspace=0.05)
    numbers = {f"{stem}_straightness_{s}": straightness(poses[s][:, :3, 3])
               for s in casteljau.STRUCTURES}
    numbers[f"{stem}_translation"] = float(np.linalg.norm(np.subtract(case.pf, case.p0)))
    numbers[f"{stem}_max_position_gap"] = float(
        np.linalg.norm(poses["screw"][:, :3, 3] - poses["double_geodesic"][:, :3, 3],
                       axis=1).max())
    numbers[f"{stem}_max_boundary_twist_error"] = max(
        float(np.abs(c.twist(np.array([0.0, case.T])) - np.array([case.X0, case.Xf])).max())
        for c in curves.values())
    json_path = out / f"{stem}.json"
    json_path.write_text(json.dumps(numbers, indent=1))
    return save(fig, out, stem) + [json_path]
