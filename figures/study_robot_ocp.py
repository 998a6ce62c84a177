"""Study: De Casteljau + IK against the robot's optimal control, within the joint limits.

Runs ``ocp.robot_study`` on random reachable rest-to-rest tasks of the mobile manipulator (seed
2003): the paper's pipeline (a De Casteljau cubic, double geodesic or screw, inverted by the
differential IK of eqs. 21, 26) against ``ocp.solve_robot_motion`` (the same J of the end
effector, eq. 8, with M_dg, and the joint position, velocity and torque limits). Writes the
table (CSV), its key numbers (JSON) and one figure.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from symse3.figures._style import save
from symse3.ocp import robot_study, study
from symse3.report import Claim

#: why this step runs with the machine to itself (symse3.figures.runs_alone)
ALONE = "its tasks run on every core"

CAPTION = """
Not in the paper. On random reachable rest-to-rest tasks of the Puma 560 on its holonomic base
(start and goal configurations within the joint limits, the goal pose the end effector of the
goal configuration, T = 3-8 s), the paper's pipeline -- a De Casteljau cubic of the end effector
(double geodesic or screw) inverted by the differential IK of eqs. (21), (26) -- against the
robot's optimal control (ocp.solve_robot_motion: J of the end-effector curve with M_dg plus a
small joint regularisation, N = 40, the joint limits enforced along the continuous trajectory).
Left: the largest excess of each pipeline over the position, velocity and torque limits
(tasks within the limits at the bottom). Middle: J of the De Casteljau pipelines over J of the
optimal motion, minus one (negative where De Casteljau is cheaper because it leaves the
limits). Right: time to compute per task. The IK follows the cubic exactly, so the De
Casteljau pipelines pay nothing in J where the limits do not bind, but nothing keeps the joints
within their ranges.
"""

FIGURES = {
    "study_robot_ocp.png": (
        "De Casteljau + IK against the robot-level optimal control on random tasks. Look for: "
        "left, the largest excess over the position, velocity and torque limits per task (points "
        "at the bottom are within the limits: every OCP point, not every De Casteljau one); "
        "middle, the cost of the De Casteljau pipelines relative to the OCP (negative only where "
        "they leave the limits); right, the time to compute per task. The first task where De "
        "Casteljau + IK leaves a limit, in 3D: study_robot_ocp_ik_replay.html (the IK's motion) "
        "and study_robot_ocp_ocp_replay.html (the OCP's)."),
}


SEED = 2003
N_TASKS, N_QUICK, N_GRID = 50, 4, 40
COLORS = {"double_geodesic": "tab:purple", "screw": "tab:orange", "ocp": "black"}
FLOOR = 1e-8
KEY_NUMBERS = ["tasks", "ocp solved",
               *[f"{p}: share beyond the {k} limit" for p in ("double_geodesic", "screw")
                 for k in ("position", "velocity", "torque")],
               "double_geodesic: largest position excess", "ocp: largest position excess",
               "ocp: largest velocity excess", "ocp: largest torque excess",
               "double_geodesic: median excess cost over the ocp",
               "screw: median excess cost over the ocp",
               "double_geodesic: median peak torque / limit", "ocp: median peak torque / limit",
               "double_geodesic: median seconds", "ocp: median seconds"]


STEM = "study_robot_ocp"
_UNITS = {"position": "rad, m", "velocity": "rad/s, m/s", "torque": "N m, N"}
NUMBERS = {
    "tasks": ("random reachable tasks", ""),
    "ocp solved": ("tasks the robot OCP solved", ""),
    **{f"{p}: share beyond the {k} limit": (f"{p.replace('_', ' ')} + IK: share of tasks beyond "
                                            f"the {k} limit", "")
       for p in ("double_geodesic", "screw") for k in ("position", "velocity", "torque")},
    "double_geodesic: largest position excess": (
        "double geodesic + IK: largest excess over a position limit", "rad, m"),
    **{f"ocp: largest {k} excess": (f"robot OCP: largest excess over a {k} limit", u)
       for k, u in _UNITS.items()},
    "double_geodesic: median excess cost over the ocp": (
        "double geodesic + IK: median J / J_ocp - 1", ""),
    "screw: median excess cost over the ocp": ("screw + IK: median J / J_ocp - 1", ""),
    "double_geodesic: median peak torque / limit": (
        "double geodesic + IK: median peak torque over its limit", ""),
    "ocp: median peak torque / limit": ("robot OCP: median peak torque over its limit", ""),
    "double_geodesic: median seconds": ("double geodesic + IK: median time per task", "s"),
    "ocp: median seconds": ("robot OCP: median time per task (IPOPT)", "s"),
}
CLAIMS = [
    *[Claim(f"the robot OCP holds the {k} limits along the continuous trajectory",
            "ours (the paper's pipeline has no limits, Section 1)",
            key=f"{STEM}: ocp: largest {k} excess", at_most=1e-6) for k in _UNITS],
    Claim("the De Casteljau + IK pipeline leaves the joint ranges on some tasks",
          "ours: nothing in the paper's IK keeps the joints in range (on the paper's own "
          "motion it happens to stay inside)",
          key=f"{STEM}: double_geodesic: share beyond the position limit", at_least=0.05,
          quick=False),
    Claim("the robot OCP solves (nearly) every task", "ours",
          key=f"{STEM}: ocp solved", per=f"{STEM}: tasks", at_least=0.9, quick=False),
]


def _figure(rows, out: Path) -> list[Path]:
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    ax = axes[0]
    kinds = ("position", "velocity", "torque")
    for j, p in enumerate(robot_study.PIPELINES):
        for i, k in enumerate(kinds):
            ex = np.maximum([r[f"{p}_{k}_excess"] for r in rows], FLOOR)
            x = i + (j - 1) * 0.25 + np.random.default_rng(i).uniform(-0.06, 0.06, len(ex))
            ax.scatter(x, ex, s=10, color=COLORS[p], alpha=0.7,
                       label=p.replace("_", " ") if i == 0 else None)
    ax.set_yscale("log")
    ax.set_xticks(range(3), ["position\n[rad, m]", "velocity\n[rad/s, m/s]", "torque\n[N m, N]"])
    ax.set_ylabel(f"largest excess over the limit ({FLOOR:g}: within)")
    ax.set_title(f"limits, {len(rows)} tasks", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[1]
    for s in robot_study.PIPELINES[:2]:
        ex = np.sort([r[f"excess_{s}"] for r in rows if np.isfinite(r[f"excess_{s}"])])
        ax.step(ex, np.arange(1, ex.size + 1) / max(ex.size, 1), where="post", color=COLORS[s],
                label=s.replace("_", " "))
    ax.set_xscale("symlog", linthresh=1e-4)
    ticks = [-1.0, -1e-2, -1e-4, 0.0, 1e-4, 1e-2, 1.0]
    ax.set_xticks(ticks, ["-1", "-1e-2", "-1e-4", "0", "1e-4", "1e-2", "1"])
    ax.set_xlabel("J_dc / J_ocp - 1")
    ax.set_ylabel("fraction of tasks")
    ax.set_title("cost of the end-effector curve", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[2]
    data = [[r[f"{p}_seconds"] for r in rows] for p in robot_study.PIPELINES]
    ax.boxplot(data, tick_labels=["dg cubic\n+ IK", "screw cubic\n+ IK", "robot OCP\n(IPOPT)"])
    ax.set_yscale("log")
    ax.set_ylabel("seconds per task")
    ax.set_title("time to compute", fontsize=10)
    ax.grid(alpha=0.3)
    return save(fig, out, "study_robot_ocp")


def make(out: Path, quick: bool = False) -> list[Path]:
    rows = robot_study.run(N_QUICK if quick else N_TASKS, seed=SEED, N=N_GRID, progress=True)
    paths = [study.write_csv(rows, out / "study_robot_ocp.csv", robot_study.COLUMNS)]
    full = robot_study.summary(rows)
    numbers = {f"{STEM}: {k}": full[k] for k in KEY_NUMBERS}
    (out / "study_robot_ocp.json").write_text(json.dumps(numbers, indent=1))
    paths.append(out / "study_robot_ocp.json")
    return paths + _figure(rows, out) + _replays(rows, out, quick)


def _replays(rows, out: Path, quick: bool) -> list[Path]:
    """The first task where De Casteljau + IK (double geodesic) leaves a limit and the OCP does
    not, as two 3D replays (:func:`replays_of_task`; none if no task is such)."""
    tasks = robot_study.sample_tasks(N_QUICK if quick else N_TASKS, seed=SEED)
    leaving = [r["case"] for r in rows
               if max(r[f"double_geodesic_{k}_excess"] for k in ("position", "velocity",
                                                                  "torque")) > 0
               and r["ocp_status"] == "Solve_Succeeded"]
    return replays_of_task(tasks[leaving[0]], out) if leaving else []


def replays_of_task(task: dict, out: Path) -> list[Path]:
    """One task of the study as two 3D replays: De Casteljau + IK's motion (double geodesic)
    and the robot OCP's, each with the other's end-effector path."""
    from symse3 import casteljau, ik, replay
    from symse3 import metric as _metric

    robot = robot_study._robot()
    q0, gf, T = task["q0"], task["gf"], task["T"]
    curve = casteljau.cubic(robot.fk(q0), np.zeros(6), gf, np.zeros(6), "double_geodesic", T)
    res = ik.track(robot, curve, q0, T / robot_study.IK_STEPS, compiled=True)
    motion, _ = robot_study._ocp(robot, task, N_GRID, _metric.double_geodesic())
    t = np.linspace(0.0, T, int(round(30 * T)) + 1)
    ocp_ee = motion.trajectory.evaluate(t)[0]
    case = task["case"]
    return [replay.replay(robot, res.times, res.q, out / f"{STEM}_ik_replay.html",
                          reference=ocp_ee, executed=res.ee, goal=gf,
                          title=f"Task {case}: De Casteljau + IK (blue; the OCP's path orange), "
                          "leaving a joint limit"),
            motion.replay(out / f"{STEM}_ocp_replay.html", executed=res.ee,
                          title=f"Task {case}: the robot OCP (orange; De Casteljau + IK's path "
                          "blue), within the limits")]
