"""Figure 5: first-order sample and hold on SE(3), a piecewise screw motion (eqs. 24-25)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from symse3 import casteljau
from symse3.figures._cases import SAMPLE_DT, SAMPLED
from symse3.figures._style import equal_3d, save, triad
from symse3.report import Claim

CAPTION = f"""
Paper: the first-order sample and hold of a reference curve on the Lie group: at each sample
the constant twist V_k = log(g_k^-1 g_(k+1)) (eq. 24) generates the screw motion
g_k exp(s V_k) to the next sample (eq. 25). Ours: the double-geodesic curve of Figure 2 (a
straight line carrying a 150 deg rotation) sampled with dt = {SAMPLE_DT} (T = {SAMPLED.T}; coarse,
so the difference is visible). (a) The samples (with their body frames), the screw arcs between
them and the smooth curve: the arcs are pieces of helices that leave the line between samples
and meet the curve exactly at the samples. (b) The body twist of the smooth
curve and the held twists V_k (here divided by dt, a velocity): a zero-order hold of the
velocity, i.e. a first-order hold of the pose. (c) The position error of the piecewise screw
curve against the smooth one for a range of dt: it decreases as dt^2.
"""

FIGURES = {
    "fig05_sample_and_hold.png": (
        "First-order sample and hold (eqs. 24-25) of the Figure 2 curve at dt = 0.25. Look for: "
        "(a) the screw arcs leave the straight line between samples and meet the smooth curve at "
        "each sample; (b) the held twists V_k/dt (dashed, constant per interval) against the "
        "smooth body twist; (c) the largest position error against dt on log axes, parallel to "
        "the dt^2 reference (slope about 2)."),
}


NUMBERS = {
    "dt": ("sampling interval of panel (a)", "s"),
    "max_position_error": ("largest position error of the piecewise screw motion, panel (a)",
                           "m"),
    "sample_error": ("largest pose-entry error at the samples", ""),
    "error_order": ("slope of log(error) against log(dt), panel (c)", ""),
}
CLAIMS = [
    Claim("the piecewise screw motion passes through the samples", "g_k exp(s V_k) with "
          "V_k = log(g_k^-1 g_(k+1)) joins the samples (eqs. 24-25)", key="fig05_sample_error",
          at_most=1e-12, kind="consistency"),
    Claim("the sample-and-hold error falls as dt^2", "a first-order hold of the pose "
          "(eqs. 24-25; the order is ours)", key="fig05_error_order", at_least=1.8,
          at_most=2.2),
]


def make(out: Path, quick: bool = False) -> list[Path]:
    curve = SAMPLED.curve("double_geodesic")
    sampled = casteljau.sample_and_hold(curve, SAMPLE_DT)
    ts = np.linspace(0.0, curve.T, 201 if quick else 601)
    smooth, held = curve.pose(ts), sampled.pose(ts)

    fig = plt.figure(figsize=(16.0, 5.6))
    grid = fig.add_gridspec(1, 3, width_ratios=[1.35, 1.0, 0.85])
    ax = fig.add_subplot(grid[0, 0], projection="3d")
    ax.plot(*smooth[:, :3, 3].T, color="0.35", ls="--", lw=1.4, label="smooth curve gamma(t)")
    colors = ("tab:blue", "tab:orange")
    for k in range(len(sampled.twists)):
        seg = ts[(ts >= sampled.times[k]) & (ts <= sampled.times[k + 1])]
        seg = np.unique(np.concatenate([[sampled.times[k]], seg, [sampled.times[k + 1]]]))
        arc = sampled.pose(seg)[:, :3, 3]
        ax.plot(*arc.T, color=colors[k % 2], lw=2.2,
                label="screw arcs g_k exp(s V_k)" if k == 0 else None)
    ax.scatter(*sampled.poses[:, :3, 3].T, color="k", s=18, zorder=5, label="samples g_k")
    pts = np.vstack([smooth[:, :3, 3], held[:, :3, 3]])
    for g in sampled.poses:
        triad(ax, g, length=0.1 * np.ptp(pts, axis=0).max())
    equal_3d(ax, pts)
    ax.view_init(*SAMPLED.view)
    ax.set_box_aspect((1, 1, 1), zoom=1.1)
    ax.locator_params(nbins=5)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"(a) piecewise screw motion, dt = {SAMPLE_DT}", fontsize=10)

    ax = fig.add_subplot(grid[0, 1])
    X = curve.twist(ts)
    names = ("omega_x", "omega_y", "omega_z", "v_x", "v_y", "v_z")
    cmap = plt.get_cmap("tab10")
    for i in range(6):
        ax.plot(ts, X[:, i], color=cmap(i), lw=1.2, label=names[i])
        ax.step(sampled.times, np.append(sampled.twists[:, i], sampled.twists[-1, i]),
                where="post", color=cmap(i), lw=1.0, ls="--")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("body twist (rad/s, m/s)")
    ax.set_title("(b) body twist (solid) and held V_k (dashed)", fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)

    ax = fig.add_subplot(grid[0, 2])
    dts = curve.T / np.array([5, 10, 20, 40, 80] if quick else [5, 10, 20, 40, 80, 160, 320])
    errs = np.array([np.linalg.norm(casteljau.sample_and_hold(curve, dt).pose(ts)[:, :3, 3]
                                    - smooth[:, :3, 3], axis=1).max() for dt in dts])
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    ax.loglog(dts, errs, "o-", color="tab:blue", label=f"max position error (slope {order:.2f})")
    ax.loglog(dts, 0.4 * errs[0] * (dts / dts[0]) ** 2, ":", color="0.3", lw=1.5,
              label="reference slope dt^2 (shifted down)")
    ax.set_xlabel("dt [s]")
    ax.set_ylabel("max |p_held(t) - p(t)| [m]")
    ax.set_title("(c) sample-and-hold error", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")

    fig.suptitle("Figure 5 - first-order sample and hold on SE(3): a piecewise screw motion "
                 "(eqs. 24-25)", fontsize=12, y=0.995)
    fig.text(0.5, 0.945, "curve: double geodesic, boundary data of Figure 2: "
             + SAMPLED.describe(), ha="center", va="top", fontsize=8.5, family="monospace")
    fig.subplots_adjust(left=0.0, right=0.98, top=0.8, bottom=0.1, wspace=0.22)
    numbers = {"fig05_dt": SAMPLE_DT,
               "fig05_max_position_error": float(np.linalg.norm(
                   held[:, :3, 3] - smooth[:, :3, 3], axis=1).max()),
               "fig05_sample_error": float(np.abs(sampled.pose(sampled.times)
                                                  - curve.pose(sampled.times)).max()),
               "fig05_error_order": float(order)}
    json_path = out / "fig05_sample_and_hold.json"
    json_path.write_text(json.dumps(numbers, indent=1))
    return save(fig, out, "fig05_sample_and_hold") + [json_path]
