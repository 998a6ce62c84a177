"""Study: receding-horizon control of the mobile manipulator toward a goal moving on a circle.

``ocp.receding.run``: every 20 ms (50 Hz) a plan from the measured end-effector state to the
goal at the end of the horizon (arrival at t = 3 s, then 1 s ahead), tracked by the workspace
controller (dynamic pull-back) in the code-generated simulation at 1 kHz. Plans by the fast
optimal planner (``ocp.Planner``, warm-started) and by De Casteljau cubics from the current
state, for the metric M_dg and a rigid-body metric. Writes the figure, the key numbers (JSON)
and one row per closed loop (CSV): distances to the goal, executed J, re-solve times inside the
loop.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from symse3 import codegen, metric
from symse3.figures._style import save
from symse3.ocp import receding
from symse3.report import Claim

#: why this step runs with the machine to itself (symse3.figures.runs_alone)
ALONE = "it times each re-solve against the control period"

CAPTION = """
Not in the paper. The end effector of the mobile manipulator (from rest at the configuration of
Figure 6) chases a goal carried on a horizontal circle (radius 0.25 m, 0.2 m/s, orientation
turned by 60 degrees): every 20 ms the planner is called from the measured end-effector pose and
twist to the goal's pose and twist at the end of the horizon (arrival at t = 3 s, then 1 s
ahead), and its plan is the reference of the workspace controller (dynamic pull-back, 1 kHz)
in the code-generated plant until the next plan. Planners: ocp.Planner (the acceleration-cost
spline, N = 64, warm-started from its previous solution: chord steps of a Riccati recursion in
generated C) and the double-geodesic De Casteljau cubic of the same boundary data. Left: the
paths seen from above (rigid-body metric). Middle: distance to the goal. Right: the wall time of
every re-solve inside the loop against the 20 ms period. With M_dg the two planners give the same
motion (the double-geodesic cubic is the optimum up to 1e-7 for these data, as in the De
Casteljau vs optimum study); with the rigid-body metric the optimal plans lower the executed J.
"""

FIGURES = {
    "study_receding.png": (
        "Receding-horizon control toward a goal moving on a circle, re-planned every 20 ms. Look "
        "for: left, the end effector's path (optimal planner solid, De Casteljau dashed) closing "
        "on the goal's circle; middle, the distance to the goal falling to millimetres; right, "
        "the distribution of re-solve times inside the loop against the 20 ms period (red line): "
        "the curve should reach 1 before the line. The optimal planner's run in 3D (the goal's "
        "circle orange, the end effector blue): study_receding_replay.html."),
}


RATE, DURATION, QUICK_DURATION = 50.0, 6.0, 1.0
RIGID = metric.rigid_body(2.0, np.diag([0.1, 0.2, 0.3]), [0.1, 0.05, -0.02])
METRICS = {"M_dg": None, "rigid": RIGID}
STEM = "study_receding"
NUMBERS = {
    "rate [Hz]": ("re-planning rate", "Hz"),
    **{f"{m}, {p}: {k}": (f"{m}, {p}: {label}", unit)
       for m in METRICS for p in receding.PLANNERS
       for k, label, unit in (("final distance [m]", "final distance to the goal", "m"),
                              ("final angle [rad]", "final angle to the goal", "rad"),
                              ("executed J", "J of the executed end-effector motion", ""),
                              ("re-solve median [ms]", "re-solve inside the loop, median",
                               "ms"),
                              ("re-solve worst [ms]", "re-solve inside the loop, worst", "ms"),
                              ("re-solves over the period", "share of re-solves longer than the "
                               "period", ""))},
}
CLAIMS = [
    *[Claim(f"the optimal planner re-solves within the 20 ms period (50 Hz), {m}",
            "ours: no more than 1 % of the re-solves miss the period (a miss keeps the previous "
            "plan for one more period)", key=f"{STEM}: {m}, ocp: re-solves over the period",
            at_most=0.01, kind="speed",
            also=(f"{STEM}: {m}, ocp: re-solve median [ms]",
                  f"{STEM}: {m}, ocp: re-solve worst [ms]")) for m in METRICS],
    Claim("re-planned by the optimal planner, the end effector reaches the moving goal",
          "ours (within 2 mm of a goal moving at 0.2 m/s)",
          key=f"{STEM}: M_dg, ocp: final distance [m]", at_most=2e-3,
          quick=False),
    Claim("with a rigid-body metric the optimal plans lower the executed J",
          "ours: De Casteljau is the optimum only for M_dg (Section 3.2)",
          key=f"{STEM}: rigid, ocp: executed J", per=f"{STEM}: rigid, casteljau: executed J",
          at_most=1.0, quick=False),
]
STYLE = {"ocp": ("black", "-"), "casteljau": ("tab:purple", "--")}


def runs(quick: bool = False) -> dict:
    """The closed loops, {(metric name, planner): result}."""
    duration = QUICK_DURATION if quick else DURATION
    metrics = {"M_dg": None} if quick else METRICS
    return {(m, p): receding.run(p, duration=duration, rate=RATE, metric=M)
            for m, M in metrics.items() for p in receding.PLANNERS}


def _numbers(results) -> dict:
    out = {"rate [Hz]": RATE}
    for (m, p), r in results.items():
        key = f"{m}, {p}"
        out[f"{key}: final distance [m]"] = float(r["distance"][-1])
        out[f"{key}: final angle [rad]"] = float(r["angle"][-1])
        out[f"{key}: executed J"] = r["J"]
        warm = r["plan_seconds"][1:] if len(r["plan_seconds"]) > 1 else r["plan_seconds"]
        out[f"{key}: re-solve median [ms]"] = float(1e3 * np.median(warm))
        out[f"{key}: re-solve worst [ms]"] = float(1e3 * warm.max())
        out[f"{key}: re-solves over the period"] = float(np.mean(warm > 1.0 / RATE))
        out[f"{key}: first solve [ms]"] = float(1e3 * r["plan_seconds"][0])
        if p == "ocp":
            out[f"{key}: IPOPT fallbacks"] = r["fallbacks"]
            out[f"{key}: median iterations"] = float(np.median(r["iterations"]))
    return out


def _figure(results, out: Path) -> list[Path]:
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    name = "rigid" if ("rigid", "ocp") in results else "M_dg"
    ax = axes[0]
    goal = results[(name, "ocp")]["goal"]
    ax.plot(goal[:, 0, 3], goal[:, 1, 3], color="tab:green", lw=1, label="goal")
    for p in receding.PLANNERS:
        ee = results[(name, p)]["ee"]
        color, ls = STYLE[p]
        ax.plot(ee[:, 0, 3], ee[:, 1, 3], color=color, ls=ls, label=f"end effector, {p}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"paths from above ({name} metric)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[1]
    for (m, p), r in results.items():
        color, ls = STYLE[p]
        ax.semilogy(r["times"], r["distance"], color=color, ls=ls, alpha=1.0 if m == name else 0.4,
                    label=f"{p}, {m}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance to the goal [m]")
    ax.set_title("the end effector reaches the moving goal", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[2]
    for (m, p), r in results.items():
        ms = np.sort(1e3 * r["plan_seconds"][1:])
        color, ls = STYLE[p]
        ax.step(ms, np.arange(1, ms.size + 1) / ms.size, where="post", color=color, ls=ls,
                alpha=1.0 if m == name else 0.5,
                label=f"{p}, {m}: median {np.median(ms):.1f} ms")
    ax.axvline(1e3 / RATE, color="tab:red", lw=1, label=f"period ({RATE:.0f} Hz)")
    ax.set_xscale("log")
    ax.set_xlabel("re-solve wall time inside the loop [ms]")
    ax.set_ylabel("fraction of re-solves")
    ax.set_title("planning time", fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return save(fig, out, "study_receding")


def make(out: Path, quick: bool = False) -> list[Path]:
    with codegen.optimised():    # the re-solves are timed: no quick (-O0) first build
        results = runs(quick)
    numbers = {f"{STEM}: {k}": v for k, v in _numbers(results).items()}
    (out / "study_receding.json").write_text(json.dumps(numbers, indent=1))
    table = out / "study_receding.csv"
    with table.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["metric", "planner", "distance at 3 s [mm]", "final distance [mm]",
                    "final angle [deg]", "executed J", "re-solve median [ms]",
                    "re-solve worst [ms]", "first solve [ms]"])
        for (m, p), r in results.items():
            warm = 1e3 * r["plan_seconds"][1:]
            k3 = min(len(r["times"]) - 1, int(round(3.0 / (r["times"][1] - r["times"][0]))))
            w.writerow([m, p, f"{1e3 * r['distance'][k3]:.4g}", f"{1e3 * r['distance'][-1]:.4g}",
                        f"{np.degrees(r['angle'][-1]):.4g}", f"{r['J']:.6g}",
                        f"{np.median(warm):.4g}", f"{warm.max():.4g}",
                        f"{1e3 * r['plan_seconds'][0]:.4g}"])
    return [out / "study_receding.json", table, *_figure(results, out), _replay(results, out)]


def _replay(results, out: Path) -> Path:
    """The optimal planner's run (M_dg) in 3D: the robot, its end-effector path, the goal's
    circle and its last pose."""
    return receding.replay(results[("M_dg", "ocp")], out / f"{STEM}_replay.html",
                           title="Receding horizon: the end effector chasing a goal on a circle "
                           "(optimal planner, M_dg), an interactive replay")
