"""The paper's pipeline against the robot's optimal control, on random reachable tasks.

The paper plans the end effector by a De Casteljau cubic (Section 3.2) and maps it to the
joints by the differential IK of eqs. (21), (26) (Section 6.2.3): nothing keeps the joints
within their limits. :func:`symse3.ocp.solve_robot_motion` optimises the robot's motion for the same
J with the limits. For each task (fixed seed): a start configuration and a goal pose reachable
by the robot (the end effector of a second random configuration), rest to rest in T seconds.
Per task and pipeline -- De Casteljau (both structures) + IK (:func:`symse3.ik.track`, sampled at
T / 300), and the robot OCP (from De Casteljau + IK clipped to the limits, or if IPOPT fails from
there, from the joint-space cubic to the task's goal configuration) -- we record the largest excess
over the position, velocity and torque limits (0 if none), J of the end-effector curve (the same
metric) and the excess of the De Casteljau pipelines over the OCP, the peak torque as a fraction of
the limit, and the time to compute. Cases run on any ``concurrent.futures`` executor
(:func:`symse3.ocp.study.run_all`); the rows do not depend on how they were run, except the times.

>>> tasks = sample_tasks(2, seed=1)
>>> sorted(tasks[0])
['T', 'angle', 'case', 'distance', 'gf', 'q0', 'qf']
"""

from __future__ import annotations

import time

import numpy as np

from symse3 import casteljau, ik, se3, so3
from symse3 import metric as _metric
from symse3.ocp.cost import acceleration_cost
from symse3.ocp.robot import solve_robot_motion
from symse3.ocp.spline import SolveError
from symse3.ocp.study import run_all

__all__ = ["sample_tasks", "run_task", "run", "summary", "PIPELINES", "COLUMNS", "IK_STEPS"]

#: The De Casteljau pipelines, then the optimal control.
PIPELINES = ("double_geodesic", "screw", "ocp")
#: Samples of the IK pass per task (fixed, so that its generated C is built once).
IK_STEPS = 300
_LIMITS = ("position", "velocity", "torque")

COLUMNS = ["case", "T", "distance", "angle", "J_ocp", "ocp_status", "ocp_iterations", "ocp_start",
           *[f"{p}_{k}" for p in PIPELINES for k in
             ("position_excess", "velocity_excess", "torque_excess", "peak_torque", "seconds")],
           "J_double_geodesic", "J_screw", "excess_double_geodesic", "excess_screw"]


def _robot():
    from symse3.robot import mobile_manipulator

    return mobile_manipulator()


def sample_tasks(n_tasks: int, seed: int = 0, margin: float = 0.15) -> list[dict]:
    """Random reachable rest-to-rest tasks, reproducible from ``seed``.

    Start and goal configurations uniform within the joint limits shrunk by ``margin`` (a
    fraction of each range; the base within 1 m of the origin, its yaw within +-pi / 2); the
    goal pose is the end effector of the goal configuration; T uniform in [3, 8] s. Tasks whose
    end-effector rotation reaches 3 rad (De Casteljau's polygon leg near pi) are redrawn.
    """
    if not isinstance(n_tasks, (int, np.integer)) or n_tasks < 1:
        raise ValueError(f"n_tasks: expected a positive integer, got {n_tasks!r}")
    robot, rng = _robot(), np.random.default_rng(seed)
    tasks = []
    while len(tasks) < n_tasks:
        q0, qf = robot.random_configurations(2, rng, margin)
        for q in (q0, qf):
            q[:2], q[2] = rng.uniform(-1.0, 1.0, 2), rng.uniform(-np.pi / 2, np.pi / 2)
        g0, gf = robot.fk(q0), robot.fk(qf)
        rel = se3.inv(g0) @ gf
        angle = so3.angle(rel[:3, :3])
        if angle > 3.0:
            continue
        tasks.append({"case": len(tasks), "q0": q0, "qf": qf, "gf": gf,
                      "T": float(rng.uniform(3, 8)),
                      "distance": float(np.linalg.norm(rel[:3, 3])), "angle": float(angle)})
    return tasks


def _excess(robot, q, dq, tau) -> dict:
    """Largest excess over each limit (0 if within) and the peak torque / limit."""
    return {"position_excess": float(max(0.0, np.max(q - robot.upper),
                                         np.max(robot.lower - q))),
            "velocity_excess": float(max(0.0, np.max(np.abs(dq) - robot.velocity_limit))),
            "torque_excess": float(max(0.0, np.max(np.abs(tau) - robot.effort_limit))),
            "peak_torque": float(np.max(np.abs(tau) / robot.effort_limit))}


def _ocp(robot, task, N, metric):
    """The robot OCP from its default start (De Casteljau + IK, clipped) or, if IPOPT fails
    from there, from the joint-space cubic to the goal configuration of the task."""
    q0, gf, T = task["q0"], task["gf"], task["T"]
    try:
        return solve_robot_motion(robot, q0, gf, T, N=N, metric=metric), "ik"
    except SolveError:
        s = np.linspace(0.0, 1.0, N + 1)[:, None]
        joints = q0 + (3 * s**2 - 2 * s**3) * (task["qf"] - q0)
        return solve_robot_motion(robot, q0, gf, T, N=N, metric=metric,
                                  warm_start=joints), "joint"


def run_task(task: dict, N: int = 40, M=None) -> dict:
    """One row of the study (:data:`COLUMNS`); ``M`` the metric matrix (default M_dg(1, 1)).
    A plain function of picklable data, for any executor."""
    robot = _robot()
    metric = _metric.double_geodesic() if M is None else _metric.Metric(M)
    q0, gf, T = task["q0"], task["gf"], task["T"]
    g0 = robot.fk(q0)
    row = {k: task[k] for k in ("case", "T", "distance", "angle")}
    t0 = time.perf_counter()
    try:
        motion, start = _ocp(robot, task, N, metric)
        status, iterations, J_ocp = motion.stats["status"], motion.stats["iterations"], motion.J
        t = np.linspace(0.0, T, 8 * N + 1)
        q, dq, _ = motion.trajectory.joints(t)
        ocp = _excess(robot, q, dq, motion.trajectory.torques(t))
    except SolveError as err:
        status, iterations, J_ocp, start = err.status, err.iterations, float("nan"), "none"
        ocp = dict.fromkeys(("position_excess", "velocity_excess", "torque_excess",
                             "peak_torque"), float("nan"))
    row.update(J_ocp=J_ocp, ocp_status=status, ocp_iterations=iterations, ocp_start=start,
               **{f"ocp_{k}": v for k, v in ocp.items()}, ocp_seconds=time.perf_counter() - t0)
    for s in PIPELINES[:2]:
        t0 = time.perf_counter()
        curve = casteljau.cubic(g0, np.zeros(6), gf, np.zeros(6), s, T)
        res = ik.track(robot, curve, q0, T / IK_STEPS, compiled=True)
        row.update({f"{s}_{k}": v for k, v in _excess(robot, res.q, res.dq, res.tau).items()})
        row[f"{s}_seconds"] = time.perf_counter() - t0
        row[f"J_{s}"] = acceleration_cost(curve, metric)
        row[f"excess_{s}"] = row[f"J_{s}"] / J_ocp - 1.0
    return row


def run(n_tasks: int, seed: int = 0, workers: int | None = None, executor=None, N: int = 40,
        M=None, progress: bool = True) -> list[dict]:
    """The study on ``sample_tasks(n_tasks, seed)``; rows in case order (``workers``,
    ``executor``: as :func:`symse3.ocp.study.run`)."""
    return run_all(run_task, sample_tasks(n_tasks, seed), (N, M), workers, executor, progress,
                   "robot ocp study")


def summary(rows: list[dict]) -> dict:
    """Key numbers: share of tasks beyond each limit per De Casteljau pipeline, the largest
    excesses, the OCP's worst excess (0 when it holds the limits) and failures, the median
    excess cost of the De Casteljau pipelines, peak torques and median times."""
    solved = [r for r in rows
              if r["ocp_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")]
    out = {"tasks": len(rows), "ocp solved": len(solved)}
    for p in PIPELINES:
        sel = solved if p == "ocp" else rows
        for k in _LIMITS:
            ex = np.array([r[f"{p}_{k}_excess"] for r in sel])
            out[f"{p}: share beyond the {k} limit"] = float(np.mean(ex > 1e-6))
            out[f"{p}: largest {k} excess"] = float(ex.max()) if ex.size else 0.0
        out[f"{p}: median peak torque / limit"] = float(np.median([r[f"{p}_peak_torque"]
                                                                    for r in sel]))
        out[f"{p}: median seconds"] = float(np.median([r[f"{p}_seconds"] for r in sel]))
    for s in PIPELINES[:2]:
        ex = np.array([r[f"excess_{s}"] for r in solved])
        out[f"{s}: median excess cost over the ocp"] = float(np.median(ex))
        out[f"{s}: share of tasks cheaper than the ocp"] = float(np.mean(ex < 0))
    return out
